"""forceplan: manipulation planning under changing external forces on a bimanual Baxter.

Subpackages, one per layer of dependencies:

* :mod:`forceplan.planner`: the robot model, Eq. 1, the four layers of Alg. 1, plans and
  their verification (numpy, scipy, HiGHS, pinocchio, OMPL);
* :mod:`forceplan.envs`: the Gymnasium environment and the MuJoCo scene;
* :mod:`forceplan.policies`: the learned grasp proposer (torch);
* :mod:`forceplan.training`: training and evaluating it (stable-baselines3);
* :mod:`forceplan.cli`: the ``forceplan`` command.

Importing :mod:`forceplan` registers the environments with Gymnasium (Gymnasium 1.x loads
no plugins), so ``gymnasium.make("forceplan/BaxterForceSequence-v0")`` works after it.
"""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("forceplan")
except PackageNotFoundError:  # pragma: no cover - running from a bare checkout
    __version__ = "0+unknown"


def _register_envs() -> None:
    try:
        import gymnasium  # noqa: F401
    except ImportError:  # pragma: no cover - the planner alone
        return
    from forceplan.envs.registration import register_envs

    register_envs()


_register_envs()

__all__ = ["__version__"]
