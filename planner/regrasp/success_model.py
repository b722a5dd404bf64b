"""A learned prior on which regrasps plan: per arm state, how likely a regrasp is to succeed
when its gripper holds the board, leaves its grasp or enters it.

The outer loop's layered search breaks ties among the fewest-move stable sequences by
regrasp-aware costs per arm state (:mod:`forceplan.planner.regrasp.outer`). By hand they
are a release penalty for a holder that cannot hold the board alone at x (half of it when
its arm can turn the board to a pose where it does) and one for a blocked corridor. For a
board that no grip holds alone at x (the heavy board at the default pose) every release
needs an intermediate pose, and those hand-set costs do not tell the regrasps that plan
from those that fail. This model is fitted to the outcomes of past regrasps
(``training/regrasp_success.py``): a logistic model of a one-gripper regrasp's success,

    logit P(plans) = b + w_hold · z(holder) + w_leave · z(mover at q_s) + w_enter · z(mover at q_t),

with z the standardised arm-state features of :data:`FEATURES`. Because the logit is a sum
over the three roles, the search's separable costs carry it exactly: each role's cost is
``weight`` × (its best score − the state's score), in gripper moves per unit of log-odds.
The model only reorders the sequences the planner tries; every regrasp is still planned
and verified in full.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from forceplan.planner.errors import ForceplanError
from forceplan.planner.model.robot import ARMS

#: Arm-state features, in order (each at the object pose x, for the task's board):
#: ``holdable`` its grip alone holds the board at x (0 / 1); ``swing`` its arm can turn the
#: board to a pose where it does (0 / 1); ``corridor`` its straight retreat at x is free
#: (0 / 1); ``release_angle`` the least rotation of the board [rad] after which the grip
#: holds it alone; ``log_share`` log of the share of gravity directions under which it does;
#: ``dx``, ``dy``, ``dist`` the grasp's offset from the centre of mass in the board's frame
#: [m]; ``margin`` the least distance of a joint to its limit, as a share of its range;
#: ``manip`` the Jacobian's manipulability sqrt(det(J Jᵀ)); ``travel`` the slowest joint's
#: time to the side posture at the velocity limits [s].
FEATURES: tuple[str, ...] = (
    "holdable",
    "swing",
    "corridor",
    "release_angle",
    "log_share",
    "dx",
    "dy",
    "dist",
    "margin",
    "manip",
    "travel",
)

#: The model shipped with the package (fitted on heavy-board tasks of training seeds).
DEFAULT_MODEL = Path(__file__).with_name("regrasp_success.json")

ROLES = ("hold", "leave", "enter")


@dataclass(frozen=True)
class RegraspSuccessModel:
    """Logistic model of a one-gripper regrasp's success (module doc).

    Attributes:
        mean: Feature means used to standardise. Shape (F,).
        scale: Feature standard deviations. Shape (F,).
        weights: role -> weights of the standardised features. Shape (F,) each.
        holder_right: Log-odds added when the right gripper holds.
        bias: Intercept [log-odds].
        description: What it was fitted on.
    """

    mean: np.ndarray
    scale: np.ndarray
    weights: dict[str, np.ndarray]
    holder_right: float
    bias: float
    description: str = ""

    def scores(self, features: np.ndarray, role: str) -> np.ndarray:
        """One role's log-odds contribution of each arm state. features: (n, F); returns (n,)."""
        z = (np.asarray(features, dtype=float) - self.mean) / self.scale
        return z @ self.weights[role]

    def logit(
        self, holder: np.ndarray, leave: np.ndarray, enter: np.ndarray, holder_is_right: bool
    ) -> float:
        """Log-odds that a one-gripper regrasp plans, from its three arm states' features (F,)."""
        s = self.bias + self.holder_right * float(holder_is_right)
        for role, f in zip(ROLES, (holder, leave, enter), strict=True):
            s += float(self.scores(np.asarray(f)[None], role)[0])
        return s

    def to_dict(self) -> dict:
        return {
            "features": list(FEATURES),
            "mean": self.mean.tolist(),
            "scale": self.scale.tolist(),
            "weights": {r: self.weights[r].tolist() for r in ROLES},
            "holder_right": self.holder_right,
            "bias": self.bias,
            "description": self.description,
        }

    @classmethod
    def from_dict(cls, d: dict, where: str = "model") -> RegraspSuccessModel:
        """Raises ForceplanError naming the field when ``d`` is not such a model."""
        if not isinstance(d, dict) or tuple(d.get("features", ())) != FEATURES:
            raise ForceplanError(f"{where}: features: expected {list(FEATURES)}")
        n = len(FEATURES)

        def vec(key: str, v) -> np.ndarray:
            try:
                a = np.asarray(v, dtype=float) if isinstance(v, list) else np.zeros(0)
            except (TypeError, ValueError):
                a = np.zeros(0)
            if a.shape != (n,) or not np.all(np.isfinite(a)):
                raise ForceplanError(f"{where}: {key}: {n} finite numbers expected")
            return a

        w = d.get("weights")
        if not isinstance(w, dict) or set(w) != set(ROLES):
            raise ForceplanError(f"{where}: weights: one list per role {list(ROLES)}")
        scale = vec("scale", d.get("scale"))
        if np.any(scale <= 0):
            raise ForceplanError(f"{where}: scale: positive numbers expected")
        for key in ("holder_right", "bias"):
            if not isinstance(d.get(key), (int, float)) or not np.isfinite(d[key]):
                raise ForceplanError(f"{where}: {key}: a finite number expected")
        return cls(
            vec("mean", d.get("mean")),
            scale,
            {r: vec(f"weights.{r}", w[r]) for r in ROLES},
            float(d["holder_right"]),
            float(d["bias"]),
            str(d.get("description", "")),
        )

    @classmethod
    def load(cls, path: Path = DEFAULT_MODEL) -> RegraspSuccessModel:
        """Read a model written by :meth:`save` (ForceplanError naming the file when bad)."""
        try:
            d = json.loads(Path(path).read_text())
        except (OSError, ValueError) as e:
            raise ForceplanError(f"{path}: cannot read a regrasp success model: {e}") from None
        return cls.from_dict(d, str(path))

    def save(self, path: Path) -> None:
        from forceplan.planner.io import write_atomic

        write_atomic(Path(path), json.dumps(self.to_dict(), indent=1) + "\n")


def arm_state_features(
    problem,
    rp,
    X: pin.SE3,
    holdable: dict[str, np.ndarray],
    swing: dict[str, np.ndarray],
    corridor: dict[str, np.ndarray],
) -> dict[str, np.ndarray]:
    """The :data:`FEATURES` of every arm state at pose X.

    Args:
        problem: The layer-1 problem (its arm states, robot and board).
        rp: The regrasp planner (holding directions of each grasp).
        X: The object pose x.
        holdable, swing, corridor: arm -> (n_states,) bool, the pose tables of
            :mod:`forceplan.planner.regrasp.pose_tables`.

    Returns:
        arm -> features, shape (n_states, F).
    """
    from forceplan.planner.regrasp.common import SIDE_POSTURE

    com = np.asarray(problem.task.board.com, dtype=float)
    out = {}
    for arm in ARMS:
        model = problem.robot.arms[arm].model
        lo = np.asarray(model.lowerPositionLimit, dtype=float)
        hi = np.asarray(model.upperPositionLimit, dtype=float)
        vmax = np.asarray(model.velocityLimit, dtype=float)
        side = np.asarray(SIDE_POSTURE[arm], dtype=float)
        rows = []
        for s, st in enumerate(problem.reach.states[arm]):
            G = rp.grasp_se3(st.grasp)
            d = G.translation - com
            J = st.jacobian
            rows.append(
                [
                    float(holdable[arm][s]),
                    float(swing[arm][s]),
                    float(corridor[arm][s]),
                    rp.release_angle(st.grasp, X * G),
                    float(np.log(rp.holding_share(st.grasp) + 1e-4)),
                    d[0],
                    d[1],
                    float(np.hypot(d[0], d[1])),
                    float(np.min(np.minimum(st.q - lo, hi - st.q) / (hi - lo))),
                    float(np.sqrt(max(np.linalg.det(J @ J.T), 0.0))),
                    float(np.max(np.abs(st.q - side) / vmax)),
                ]
            )
        out[arm] = np.array(rows, dtype=float).reshape(-1, len(FEATURES))
    return out


def role_costs(
    model: RegraspSuccessModel,
    features: dict[str, np.ndarray],
    pairs: np.ndarray,
    weight: float,
) -> dict[str, np.ndarray]:
    """The layered search's costs of each sampled pair from the model (module doc).

    Args:
        model: The fitted model.
        features: arm -> (n_states, F), from :func:`arm_state_features`.
        pairs: Sampled configurations as (left, right) arm-state indices. Shape (n, 2).
        weight: Gripper moves per unit of log-odds (> 0).

    Returns:
        role (``hold``, ``leave``, ``enter``) -> (n, 2) costs >= 0, in gripper moves: the
        cost of gripper k of each pair holding, leaving or entering.
    """
    out = {}
    for role in ROLES:
        c = np.zeros((len(pairs), 2))
        for k, arm in enumerate(ARMS):
            s = model.scores(features[arm], role)
            if role == "hold" and arm == "right":
                s = s + model.holder_right
            c[:, k] = (s.max() - s)[pairs[:, k]] if len(s) else 0.0
        out[role] = weight * c
    return out
