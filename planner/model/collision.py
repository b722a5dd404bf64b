"""Scene obstacles (configs/scene.yaml) and the collision checker of the regrasp planner.

The checker holds one pinocchio/coal collision model of the Baxter (URDF
collision geometry, the SRDF's disabled pairs removed), the board and the
scene obstacles. Checked pairs:

* robot vs robot (self-collision) except the SRDF's disabled pairs;
* robot vs board, except the finger links (fingers and fingertips) of an arm
  whose gripper grips the board or is in the approach corridor of a grasp (see
  :func:`in_approach_corridor`);
* robot vs every scene obstacle (the fixed pedestal and torso excepted when they
  touch an obstacle already at load time: they never move);
* board vs every scene obstacle.
"""

from __future__ import annotations

import functools
import logging
import math
from dataclasses import dataclass
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin
import yaml

from forceplan.planner.config import configs_dir
from forceplan.planner.model.board import Board
from forceplan.planner.model.robot import ARM_JOINTS, Baxter

log = logging.getLogger(__name__)

#: Prefix of the finger geometry names of each arm in the Baxter URDF.
FINGER_PREFIX: dict[str, str] = {"left": "l_gripper_", "right": "r_gripper_"}


@dataclass(frozen=True)
class Obstacle:
    """An axis-aligned box obstacle in ``base``.

    Attributes:
        name: Label.
        center: Box centre. Shape (3,) [m].
        size: Full edge lengths. Shape (3,) [m].
    """

    name: str
    center: tuple[float, float, float]
    size: tuple[float, float, float]


@dataclass(frozen=True)
class Scene:
    """The obstacles the robot works among.

    Attributes:
        obstacles: Boxes in ``base``.
    """

    obstacles: tuple[Obstacle, ...]


@functools.lru_cache(maxsize=4)
def load_scene(path: str | None = None) -> Scene:
    """Parse configs/scene.yaml (an empty scene when the file does not exist)."""
    p = Path(path) if path else configs_dir() / "scene.yaml"
    if not p.exists():
        log.warning("no scene file at %s: planning without obstacles", p)
        return Scene(())
    d = yaml.safe_load(p.read_text()) or {}
    obs = []
    for i, o in enumerate(d.get("obstacles", []) or []):
        if o.get("kind", "box") != "box":
            raise ValueError(f"{p}: obstacles[{i}].kind: only 'box' is supported")
        c = tuple(float(x) for x in o["center"])
        s = tuple(float(x) for x in o["size"])
        if len(c) != 3 or len(s) != 3 or min(s) <= 0:
            raise ValueError(f"{p}: obstacles[{i}]: center and size need 3 numbers, sizes positive")
        obs.append(Obstacle(str(o.get("name", f"obstacle{i}")), c, s))  # type: ignore[arg-type]
    return Scene(tuple(obs))


def in_approach_corridor(
    gripper_in_object: pin.SE3,
    grasp: pin.SE3,
    depth: float,
    lateral_tol: float = 0.005,
    angle_tol: float = 0.05,
) -> bool:
    """Whether a gripper is on the straight approach line of a grasp.

    The approach corridor of a grasp is the segment from the grasp pose backwards
    along its approach axis (gripper -z) by ``depth``, with the grasp's
    orientation. A free gripper moving in or out of a grasp along it may touch
    the board with its fingers (it is closing on or opening from the edge).

    Args:
        gripper_in_object: object_T_gripper of the gripper now.
        grasp: object_T_gripper of the grasp.
        depth: Corridor length [m].
        lateral_tol: Allowed distance from the approach line [m].
        angle_tol: Allowed orientation error [rad].
    """
    # on the corridor the gripper is within this distance of the grasp: a far gripper (most
    # of them) is answered without composing the poses (with a margin: the same answers)
    d = gripper_in_object.translation - grasp.translation
    reach = math.hypot(lateral_tol, depth + lateral_tol)
    if float(d @ d) > (reach * (1 + 1e-9) + 1e-12) ** 2:
        return False
    rel = grasp.inverse() * gripper_in_object
    p = rel.translation
    if np.linalg.norm(pin.log3(rel.rotation)) > angle_tol:
        return False
    return bool(np.hypot(p[0], p[1]) <= lateral_tol and -depth - lateral_tol <= p[2] <= lateral_tol)


class CollisionChecker:
    """Collision checks of (left arm, right arm, board pose) states.

    Args:
        robot: The Baxter.
        board: The object (its shape and size give the collision geometry).
        scene: Obstacles (default: configs/scene.yaml).
    """

    def __init__(self, robot: Baxter, board: Board, scene: Scene | None = None) -> None:
        self.robot = robot
        self.board = board
        self.scene = scene if scene is not None else load_scene()
        # the collision geometry only: buildModelsFromUrdf also loads the visual meshes,
        # which nothing here uses (8 of its 9 s on this machine, in every process)
        model = pin.buildModelFromUrdf(str(robot.urdf_path))
        gm = pin.buildGeomFromUrdf(
            model, str(robot.urdf_path), pin.GeometryType.COLLISION, package_dirs=[str(robot.share)]
        )
        self.model = model
        # the two collision meshes (torso, pedestal) are checked as their convex hulls:
        # a conservative superset, about a fifth faster per state than the triangle meshes
        for go in gm.geometryObjects:
            if isinstance(go.geometry, coal.BVHModelBase):
                go.geometry.buildConvexHull(True, "Qt")
                go.geometry = go.geometry.convex
        robot_ids = list(range(len(gm.geometryObjects)))
        gm.addAllCollisionPairs()
        pin.removeCollisionPairs(model, gm, str(robot.srdf_path))
        n_self = len(gm.collisionPairs)
        if board.shape == "box":
            shape = coal.Box(float(board.size[0]), float(board.size[1]), float(board.size[2]))
        else:
            shape = coal.Cylinder(float(board.size[0]), float(board.size[1]))
        self.board_id = gm.addGeometryObject(
            pin.GeometryObject("board", 0, 0, pin.SE3.Identity(), shape)
        )
        self.obstacle_ids: list[int] = []
        for o in self.scene.obstacles:
            go = pin.GeometryObject(
                f"obstacle:{o.name}",
                0,
                0,
                pin.SE3(np.eye(3), np.array(o.center)),
                coal.Box(*o.size),
            )
            self.obstacle_ids.append(gm.addGeometryObject(go))
        names = [g.name for g in gm.geometryObjects]
        self.finger_ids = {
            arm: [i for i in robot_ids if names[i].startswith(FINGER_PREFIX[arm])]
            for arm in ARM_JOINTS
        }
        for i in robot_ids:
            gm.addCollisionPair(pin.CollisionPair(i, self.board_id))
        for k in self.obstacle_ids:
            gm.addCollisionPair(pin.CollisionPair(self.board_id, k))
            for i in robot_ids:
                gm.addCollisionPair(pin.CollisionPair(i, k))
        self.gm = gm
        self.data = model.createData()
        self.gd = pin.GeometryData(gm)
        self._pair_index = {(p.first, p.second): j for j, p in enumerate(gm.collisionPairs)}
        self.finger_pairs = {
            arm: [self._pair_index[(i, self.board_id)] for i in ids]
            for arm, ids in self.finger_ids.items()
        }
        self._qidx = {
            arm: np.array([model.joints[model.getJointId(n)].idx_q for n in ARM_JOINTS[arm]])
            for arm in ARM_JOINTS
        }
        # two geometries fixed in `base` (robot body, obstacles; not the board, which is
        # placed per call) never move relative to each other: their pair is constant, so it
        # is dropped (a fixed robot part touching an obstacle at load time is reported)
        q0 = pin.neutral(model)
        pin.updateGeometryPlacements(model, self.data, gm, self.gd, q0)

        def fixed(i: int) -> bool:
            if i == self.board_id:
                return False
            return i in self.obstacle_ids or (
                model.frames[gm.geometryObjects[i].parentFrame].parentJoint == 0
                and gm.geometryObjects[i].parentJoint == 0
            )

        for j, p in enumerate(gm.collisionPairs):
            if fixed(p.first) and fixed(p.second):
                if pin.computeCollision(gm, self.gd, j):
                    log.info("fixed %s touches %s: pair ignored", names[p.first], names[p.second])
                self.gd.deactivateCollisionPair(j)
        npairs = len(gm.collisionPairs)
        #: pairs checked at all (not those of two fixed geometries)
        self._base = np.array([self.gd.activeCollisionPairs[j] for j in range(npairs)], dtype=bool)
        self._active = self._base.copy()
        # geometries that move with each arm (its links, wrist, gripper and fingers)
        arm_joints = {arm: {model.getJointId(n) for n in ARM_JOINTS[arm]} for arm in ARM_JOINTS}

        def on_arm(joint: int, arm: str) -> bool:
            while joint != 0:
                if joint in arm_joints[arm]:
                    return True
                joint = model.parents[joint]
            return False

        geo_arm = {
            arm: {
                i
                for i in robot_ids
                if on_arm(model.frames[gm.geometryObjects[i].parentFrame].parentJoint, arm)
                or on_arm(gm.geometryObjects[i].parentJoint, arm)
            }
            for arm in ARM_JOINTS
        }
        #: arm -> pairs with at least one geometry moving with that arm
        self._moving_pairs = {
            arm: np.array(
                [p.first in geo_arm[arm] or p.second in geo_arm[arm] for p in gm.collisionPairs],
                dtype=bool,
            )
            for arm in ARM_JOINTS
        }
        self._board_pairs = np.array(
            [self.board_id in (p.first, p.second) for p in gm.collisionPairs], dtype=bool
        )
        self._finger_mask = {
            arm: np.isin(np.arange(npairs), self.finger_pairs[arm]) for arm in ARM_JOINTS
        }
        self._mode: tuple = (frozenset(), None)
        self._broadphase = pin.BroadPhaseManager_DynamicAABBTreeCollisionManager(
            self.model, self.gm, self.gd
        )
        log.debug("collision model: %d self pairs, %d in all", n_self, npairs)

    def fixed_spheres(self, prefix: str) -> list[tuple[np.ndarray, float]]:
        """The robot's sphere geometries fixed in ``base`` whose names start with ``prefix``
        (Baxter's head: ``collision_head_link``).

        Returns:
            (centre (3,) in ``base`` [m], radius [m]) of each.
        """
        out = []
        for i, go in enumerate(self.gm.geometryObjects):
            if go.name.startswith(prefix) and isinstance(go.geometry, coal.Sphere):
                if go.geometry.radius > 0.01:
                    out.append((self.gd.oMg[i].translation.copy(), float(go.geometry.radius)))
        return out

    def _set_mode(self, exempt: frozenset[str], moving: str | None) -> None:
        """Activate the pairs to check: all but the exempt arms' finger-board pairs, and, when
        only ``moving`` moves (the rest already checked in this placement), only the pairs
        that involve it."""
        if (exempt, moving) == self._mode:
            return
        want = self._base.copy()
        for arm in exempt:
            want &= ~self._finger_mask[arm]
        if moving is not None:
            want &= self._moving_pairs[moving]
        for j in np.flatnonzero(want != self._active):
            if want[j]:
                self.gd.activateCollisionPair(int(j))
            else:
                self.gd.deactivateCollisionPair(int(j))
        self._active = want
        self._mode = (exempt, moving)

    def full_q(self, q_left: np.ndarray, q_right: np.ndarray) -> np.ndarray:
        """Full-model configuration from the two arms' joints (7,) each [rad] (fingers at 0)."""
        q = pin.neutral(self.model)
        q[self._qidx["left"]] = q_left
        q[self._qidx["right"]] = q_right
        return q

    def collision(
        self,
        q_left: np.ndarray,
        q_right: np.ndarray,
        object_pose: pin.SE3 | None,
        exempt: frozenset[str] = frozenset(),
        moving: str | None = None,
        explain: bool = True,
    ) -> str | None:
        """The first colliding pair as 'a vs b', or None when collision-free.

        Args:
            q_left: Left arm joints. Shape (7,) [rad].
            q_right: Right arm joints. Shape (7,) [rad].
            object_pose: Board pose in ``base`` (None: no board in the scene).
            exempt: Arms whose fingers may touch the board (gripping or approaching).
            moving: Check only the pairs involving this arm's geometry: for states where
                only that arm differs from a state already checked at the same board pose
                (the other pairs cannot have changed). None: every pair.
            explain: Name the colliding pair (else just ``"collision"``, cheaper).
        """
        q = self.full_q(q_left, q_right)
        pin.updateGeometryPlacements(self.model, self.data, self.gm, self.gd, q)
        if object_pose is None:
            self.gd.oMg[self.board_id] = pin.SE3(np.eye(3), np.array([0.0, 0.0, 1e3]))
        else:
            self.gd.oMg[self.board_id] = object_pose
        self._set_mode(frozenset(exempt), moving)
        # coal's dynamic AABB tree culls the pairs whose bounding boxes are apart (same
        # verdicts as the exhaustive loop over the active pairs, about 5x faster); only a
        # state in collision pays the exhaustive loop, which names the pair
        self._broadphase.update(False)
        if not pin.computeCollisions(self._broadphase, True):
            return None
        if not explain:
            return "collision"
        if not pin.computeCollisions(self.gm, self.gd, True):
            return None  # pragma: no cover - the broadphase found a pair the loop did not
        for j, r in enumerate(self.gd.collisionResults):
            if r.isCollision():
                p = self.gm.collisionPairs[j]
                return (
                    f"{self.gm.geometryObjects[p.first].name} vs "
                    f"{self.gm.geometryObjects[p.second].name}"
                )
        return "collision"  # pragma: no cover


@functools.lru_cache(maxsize=8)
def collision_checker(
    robot: Baxter, board_shape: str, board_size: tuple[float, ...]
) -> CollisionChecker:
    """A cached :class:`CollisionChecker` per board geometry (mass does not matter)."""
    return CollisionChecker(robot, Board(board_shape, tuple(board_size), 1.0))
