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


def __getattr__(name: str) -> str:
    """``__version__``, read from the installed metadata when first asked for
    (importlib.metadata costs the command line a tenth of a second at import)."""
    if name != "__version__":
        raise AttributeError(f"module 'forceplan' has no attribute {name!r}")
    from importlib.metadata import PackageNotFoundError, version

    try:
        v = version("forceplan")
    except PackageNotFoundError:  # pragma: no cover - running from a bare checkout
        v = "0+unknown"
    globals()["__version__"] = v
    return v


def _register_envs() -> None:
    from forceplan.envs.registration import register_envs

    register_envs()


class _RegisterOnImport:
    """A meta-path finder that registers the environments right after Gymnasium is first
    imported, so that ``import forceplan`` stays cheap (the command line never needs
    Gymnasium for most commands) and ``gymnasium.make`` still finds them."""

    def find_spec(self, name, path=None, target=None):  # noqa: ANN001, ANN201
        if name != "gymnasium":
            return None
        import importlib.util
        import sys

        sys.meta_path.remove(self)
        spec = importlib.util.find_spec(name)
        if spec is None or spec.loader is None:
            return spec
        exec_module = spec.loader.exec_module

        def exec_and_register(module) -> None:  # noqa: ANN001
            exec_module(module)
            _register_envs()

        spec.loader.exec_module = exec_and_register  # type: ignore[method-assign]
        return spec


def _register_lazily() -> None:
    import sys

    if "gymnasium" in sys.modules:
        _register_envs()
    elif not any(isinstance(f, _RegisterOnImport) for f in sys.meta_path):
        sys.meta_path.insert(0, _RegisterOnImport())


_register_lazily()

__all__ = ["__version__"]
