"""``robot="panda"``: a Franka Emika Panda arm with its own parallel-jaw hand.

The arm (``assets/robots/panda/panda.xml``, Apache-2.0, derived from the gymnasium-robotics
Franka model) stands on a stand at the table's near edge (``-y``), facing the table: its
base is placed from the table in ``scene.xml`` (:func:`mounted_mjcf`), never from copied
numbers. At capture it waits in a home pose turned along the table's edge, out of the
Kinect's view.

A grasp is planned before any simulation: the top-down TCP poses of the approach, the
descent and the lift are solved by damped-least-squares inverse kinematics on MuJoCo's
site Jacobian (:class:`PandaKinematics`), within the joint limits and seeded from the
arm's own planar solutions; a pose no joint configuration reaches within
:data:`IK_POSITION_TOLERANCE` and :data:`IK_ANGLE_TOLERANCE` is ``unreachable``. The
motion then runs the shared phases (approach, descend, close, lift, hold) in joint space
through the arm's position servos, each move slow enough to stay within Franka's joint
velocity limits. A link other than the fingers touching anything outside the robot ends
the attempt as an ``arm_collision``.
"""

from __future__ import annotations

import atexit
import functools
import os
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path

import mujoco
import numpy as np

from grasp_env.geometry.grasp_pose import GraspPose
from grasp_env.hand import HandGeometry
from grasp_env.paths import asset_path
from grasp_env.robots.base import Robot
from grasp_env.robots.motion import (
    APPROACH,
    CLOSE,
    DESCEND,
    GO_HOME_STEPS,
    HOLD,
    LIFT,
    LIFT_PHASE,
    PRE_GRASP_CLEARANCE,
    RAMP_UPDATE_STEPS,
    RELEASE,
    RISE,
    ExecutionResult,
    PhaseRunner,
)
from grasp_env.scene import Scene
from grasp_env.tasks.base import Failure

SOURCE_MJCF = asset_path("robots/panda/panda.xml")
ARM_JOINTS = tuple(f"joint{i}" for i in range(1, 8))
FINGER_JOINTS = ("left_finger", "right_finger")
ACTUATORS = (*ARM_JOINTS, "grip")
FINGER_BODIES = ("left_finger", "right_finger")

# The base's axis stands this far beyond the table's near edge, on a stand as tall as the
# table: the base (reaching 7 cm forward of its axis) then stays 3.5 degrees outside the
# Kinect's view, five standard deviations of the camera's tilt jitter.
BASE_SETBACK = 0.05
STAND_HALF_SIZE = (0.11, 0.12)  # the stand's top (along x, along y), under the whole base
STAND_RGBA = (0.25, 0.25, 0.27, 1.0)

# Franka's joint velocity limits (rad/s; frankaemika.github.io/docs/control_parameters):
# a move's smoothstep ramp peaks at 1.5 times its mean speed, and plans keep this fraction
# of the limit as margin for the servos' lag.
VELOCITY_LIMITS = np.array([2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61])
VELOCITY_FRACTION = 0.8
SMOOTHSTEP_PEAK = 1.5

# Home: the arm turned a quarter turn along the table's edge (towards -x), the hand open
# 0.95 m above the floor: every link stays outside the Kinect's view (tests check it on
# the rendered frame).
HOME_ARM = (np.pi / 2, -0.03, 0.0, -2.48, 0.0, 0.87, 0.0)

# Inverse kinematics: a pose counts as reached within these residuals (the 1 mm
# and 1 degree); the solver aims twenty times tighter and gives up after IK_ITERATIONS.
IK_POSITION_TOLERANCE = 1e-3
IK_ANGLE_TOLERANCE = np.radians(1.0)
IK_ITERATIONS = 40
IK_DAMPING = 1e-4  # Levenberg-Marquardt damping of the 6x6 normal equations (m^2)
IK_MAX_STEP = 0.4  # rad: the largest joint change per iteration
IK_POSTURE_GAIN = 0.1  # null-space pull towards the seed's posture, per iteration
# The seeds: the arm's planar solutions (joints 1, 3, 5 at zero but joint 1 turned to the
# target) on a grid of horizontal distance from the base axis and TCP height above it.
SEED_RADII = np.arange(0.20, 0.861, 0.05)
SEED_HEIGHTS = np.arange(-0.05, 0.551, 0.15)
SEED_REST = (0.0, -0.03, 0.0, -2.48, 0.0, 0.87, 0.0)  # top-down over the table centre

DESCENT_WAYPOINTS = 4  # IK solutions along the straight descent and the straight lift


class PandaRobot(Robot):
    """The Franka Panda (see the module docstring)."""

    name = "panda"

    @property
    def mjcf(self) -> Path:
        """The arm's MJCF mounted at the table's edge (:func:`mounted_mjcf`)."""
        return mounted_mjcf(str(asset_path("scene.xml")))

    @property
    def hand(self) -> HandGeometry:
        return panda_hand()

    def home(self):
        qpos = dict(zip(ARM_JOINTS, HOME_ARM, strict=True))
        ctrl = dict(qpos)
        max_half = panda_hand().max_opening / 2
        qpos.update({joint: max_half for joint in FINGER_JOINTS})
        ctrl["grip"] = max_half
        return qpos, ctrl

    def motion(self, scene: Scene, frame_callback=None, frame_every: int = 20) -> PandaMotion:
        return PandaMotion(scene, self, frame_callback, frame_every)


# -- the model -------------------------------------------------------------------------------
def table_edge(scene_xml: str) -> tuple[np.ndarray, float]:
    """The midpoint ``(x, y)`` of the table top's near (-y) edge and the top's height, read
    from the ``table_top`` geom of ``scene_xml``."""
    model = mujoco.MjSpec.from_file(scene_xml).compile()
    geom = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "table_top")
    if geom < 0:
        raise RuntimeError(f"{scene_xml} has no 'table_top' geom to mount the Panda at")
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    centre, rotation = data.geom_xpos[geom], data.geom_xmat[geom].reshape(3, 3)
    half = model.geom_size[geom]
    edge = centre - rotation[:, 1] * half[1]
    top = centre[2] + half[2]
    return edge[:2].copy(), float(top)


@functools.cache
def mounted_mjcf(scene_xml: str) -> Path:
    """The Panda's MJCF with its base at the near edge of ``scene_xml``'s table (the axis
    :data:`BASE_SETBACK` beyond it, facing +y) on a stand from the floor to the table top,
    written once per process to a temporary folder (the robot seam attaches an MJCF file,
    and the mount is computed from the scene, not copied into the file)."""
    edge, top = table_edge(scene_xml)
    spec = mujoco.MjSpec.from_file(str(SOURCE_MJCF))
    spec.meshdir = str(SOURCE_MJCF.parent / "meshes")
    base = spec.body("link0")
    base.pos = [edge[0], edge[1] - BASE_SETBACK, top]
    base.quat = [np.cos(np.pi / 4), 0.0, 0.0, np.sin(np.pi / 4)]  # its x axis along +y
    stand = spec.worldbody.add_body(name="stand", pos=[edge[0], edge[1] - BASE_SETBACK, 0.0])
    stand.add_geom(
        name="stand", type=mujoco.mjtGeom.mjGEOM_BOX, pos=[0.0, 0.0, top / 2],
        size=[STAND_HALF_SIZE[1], STAND_HALF_SIZE[0], top / 2], rgba=STAND_RGBA,
        contype=0, conaffinity=0,
    )  # fmt: skip
    folder = Path(tempfile.mkdtemp(prefix="pyramid_grasp_panda_"))
    # Removed when the process that wrote it exits (not a forked worker that inherited it).
    atexit.register(_remove_folder, folder, os.getpid())
    path = folder / "panda_mounted.xml"
    path.write_text(spec.to_xml())
    return path


def _remove_folder(folder: Path, owner: int) -> None:
    if os.getpid() == owner:
        shutil.rmtree(folder, ignore_errors=True)


@functools.cache
def panda_hand() -> HandGeometry:
    """The Panda hand's :class:`~grasp_env.hand.HandGeometry`, read from its MJCF:
    the pads ``left_pad``/``right_pad``, the finger travel and the palm (the hand's
    collision mesh, as its bounding box in the TCP's frame)."""
    model = mujoco.MjModel.from_xml_path(str(SOURCE_MJCF))
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)

    def ident(kind, name):
        i = mujoco.mj_name2id(model, kind, name)
        if i < 0:
            raise RuntimeError(f"{SOURCE_MJCF} has no {kind.name} named {name!r}")
        return i

    tcp = ident(mujoco.mjtObj.mjOBJ_SITE, "tcp")
    pad = ident(mujoco.mjtObj.mjOBJ_GEOM, "left_pad")
    hand_body = ident(mujoco.mjtObj.mjOBJ_BODY, "hand")
    fingers = [ident(mujoco.mjtObj.mjOBJ_JOINT, name) for name in FINGER_JOINTS]
    to_tcp = data.site_xmat[tcp].reshape(3, 3).T  # world -> TCP frame rotation
    origin = data.site_xpos[tcp]
    # The pad's half sizes in the TCP frame (x along the closing axis, z up).
    pad_rotation = to_tcp @ data.geom_xmat[pad].reshape(3, 3)
    pad_half = np.abs(pad_rotation) @ model.geom_size[pad]
    # The palm: every vertex of the hand's collision mesh in the TCP frame.
    palm_geoms = [g for g in np.flatnonzero(model.geom_bodyid == hand_body)
                  if model.geom_contype[g] and model.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH]
    if len(palm_geoms) != 1:
        raise RuntimeError(f"{SOURCE_MJCF}: the hand needs one collision mesh, found "
                           f"{len(palm_geoms)}")
    g = palm_geoms[0]
    mesh = model.geom_dataid[g]
    start, count = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
    local = model.mesh_vert[start:start + count]
    world = data.geom_xpos[g] + local @ data.geom_xmat[g].reshape(3, 3).T
    in_tcp = (world - origin) @ to_tcp.T
    low, high = in_tcp.min(axis=0), in_tcp.max(axis=0)
    return HandGeometry(
        max_opening=float(sum(model.jnt_range[j][1] for j in fingers)),
        pad_thickness=float(2 * pad_half[0]),
        pad_length=float(2 * pad_half[1]),
        pad_height=float(2 * pad_half[2]),
        palm_height=float((low[2] + high[2]) / 2),
        palm_half_size=tuple(float(v) for v in (high - low) / 2),
    )


# -- inverse kinematics ------------------------------------------------------------------------
def top_down_rotation(yaw: float) -> np.ndarray:
    """The TCP frame of a top-down grasp whose jaws close along ``yaw``: Rz(yaw)."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


@functools.cache
def _kinematic_model(path: str) -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(path)


class PandaKinematics:
    """Top-down inverse kinematics of the mounted Panda, on its own model (the arm alone:
    the scene's objects play no part in the kinematics).

    Args:
        mjcf: The mounted MJCF (:func:`mounted_mjcf`).
    """

    def __init__(self, mjcf: Path):
        self.model = _kinematic_model(str(mjcf))
        self.data = mujoco.MjData(self.model)
        model = self.model
        self._site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "tcp")
        joints = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in ARM_JOINTS]
        self._qadr = model.jnt_qposadr[joints]
        self._dadr = model.jnt_dofadr[joints]
        self.lower, self.upper = model.jnt_range[joints].T.copy()
        base = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "link0")
        mujoco.mj_kinematics(model, self.data)
        self.base = self.data.xpos[base].copy()
        forward = self.data.xmat[base].reshape(3, 3)[:, 0]
        self._base_bearing = float(np.arctan2(forward[1], forward[0]))
        self._jp = np.zeros((3, model.nv))
        self._jr = np.zeros((3, model.nv))
        self._seeds = _seed_table(str(mjcf))

    def forward(self, q) -> tuple[np.ndarray, np.ndarray]:
        """The TCP's world position and rotation at arm joints ``q``."""
        self.data.qpos[self._qadr] = q
        mujoco.mj_kinematics(self.model, self.data)
        return self.data.site_xpos[self._site].copy(), \
            self.data.site_xmat[self._site].reshape(3, 3).copy()

    def residual(self, q, position, yaw: float) -> tuple[float, float]:
        """Position (m) and angle (rad) between the TCP at ``q`` and the top-down pose
        at ``position`` with jaws along ``yaw`` (or ``yaw + pi``: the jaws are symmetric)."""
        p, rotation = self.forward(q)
        error = p - np.asarray(position, dtype=np.float64)
        # Angle between the rotations, the jaws' half-turn symmetry folded in.
        angles = []
        for turn in (0.0, np.pi):
            relative = top_down_rotation(yaw + turn).T @ rotation
            cos = np.clip((np.trace(relative) - 1) / 2, -1.0, 1.0)
            angles.append(float(np.arccos(cos)))
        return float(np.linalg.norm(error)), min(angles)

    def seed(self, position, yaw: float) -> np.ndarray:
        """A starting configuration for ``position``: the planar solution nearest in radius
        and height, turned to face it, its wrist turned to the jaws' ``yaw`` (of the two
        symmetric ones, the one nearer the wrist's mid-range)."""
        offset = np.asarray(position, dtype=np.float64) - self.base
        radius = float(np.hypot(offset[0], offset[1]))
        i = int(np.clip(np.rint((radius - SEED_RADII[0]) / (SEED_RADII[1] - SEED_RADII[0])),
                        0, len(SEED_RADII) - 1))
        k = int(np.clip(np.rint((offset[2] - SEED_HEIGHTS[0])
                                / (SEED_HEIGHTS[1] - SEED_HEIGHTS[0])), 0, len(SEED_HEIGHTS) - 1))
        q = self._seeds[i, k].copy()
        if not np.all(np.isfinite(q)):
            q = np.array(SEED_REST)
        q[0] = _wrap(np.arctan2(offset[1], offset[0]) - self._base_bearing)
        # The wrist: the yaw of the TCP's closing axis moves one for one with joint 7 (its
        # sign read off the model), so correct it by the difference.
        _, rotation = self.forward(q)
        current = np.arctan2(rotation[1, 0], rotation[0, 0])
        _, turned = self.forward(q + np.eye(7)[6] * 0.1)
        sign = np.sign(_wrap(np.arctan2(turned[1, 0], turned[0, 0]) - current))
        options = [q[6] + sign * _wrap(yaw + turn - current) for turn in (0.0, np.pi)]
        q[6] = min(options, key=lambda v: abs(v - 0.5 * (self.lower[6] + self.upper[6])))
        return np.clip(q, self.lower, self.upper)

    def solve(self, position, yaw: float, seed=None) -> tuple[np.ndarray, bool]:
        """Joint angles putting the TCP at ``position`` top-down with the jaws along ``yaw``
        (either way round), within the joint limits: ``(q, reached)`` where ``reached``
        says the residuals are within :data:`IK_POSITION_TOLERANCE` and
        :data:`IK_ANGLE_TOLERANCE`. ``seed`` (default :meth:`seed`) starts the search."""
        target = np.asarray(position, dtype=np.float64)
        q = self.seed(target, yaw) if seed is None else np.clip(seed, self.lower, self.upper)
        # Of the two symmetric jaw directions, aim for the one the seed's wrist is nearer.
        _, rotation = self.forward(q)
        current = np.arctan2(rotation[1, 0], rotation[0, 0])
        if abs(_wrap(yaw - current)) > np.pi / 2:
            yaw = yaw + np.pi
        goal = np.empty(4)
        mujoco.mju_mat2Quat(goal, top_down_rotation(yaw).ravel())
        posture = q.copy()
        now, rot_error = np.empty(4), np.empty(3)
        error = np.empty(6)
        model, data, site = self.model, self.data, self._site
        for _ in range(IK_ITERATIONS):
            data.qpos[self._qadr] = q
            mujoco.mj_kinematics(model, data)
            error[:3] = target - data.site_xpos[site]
            mujoco.mju_mat2Quat(now, data.site_xmat[site])
            mujoco.mju_subQuat(rot_error, goal, now)  # in the TCP's frame
            error[3:] = data.site_xmat[site].reshape(3, 3) @ rot_error
            if np.linalg.norm(error[:3]) < 0.05 * IK_POSITION_TOLERANCE and \
                    np.linalg.norm(error[3:]) < 0.05 * IK_ANGLE_TOLERANCE:
                break
            mujoco.mj_comPos(model, data)
            mujoco.mj_jacSite(model, data, self._jp, self._jr, site)
            jac = np.vstack([self._jp[:, self._dadr], self._jr[:, self._dadr]])
            inverse = jac.T @ np.linalg.inv(jac @ jac.T + IK_DAMPING * np.eye(6))
            step = inverse @ error + (np.eye(7) - inverse @ jac) @ (
                IK_POSTURE_GAIN * (posture - q))
            biggest = np.max(np.abs(step))
            if biggest > IK_MAX_STEP:
                step *= IK_MAX_STEP / biggest
            q = np.clip(q + step, self.lower, self.upper)
        position_error, angle_error = self.residual(q, target, yaw)
        return q, bool(position_error <= IK_POSITION_TOLERANCE
                       and angle_error <= IK_ANGLE_TOLERANCE)


@functools.cache
def _seed_table(mjcf: str) -> np.ndarray:
    """Planar top-down solutions (joints 1, 3, 5 and 7 at zero) on the grid of
    :data:`SEED_RADII` x :data:`SEED_HEIGHTS` in front of the base, NaN where none is
    found; each solved from its neighbour, so the table is one smooth family (elbow up)."""
    model = _kinematic_model(mjcf)
    data = mujoco.MjData(model)
    joints = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in ARM_JOINTS]
    qadr, dadr = model.jnt_qposadr[joints], model.jnt_dofadr[joints]
    lower, upper = model.jnt_range[joints].T
    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "tcp")
    base_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "link0")
    mujoco.mj_kinematics(model, data)
    base = data.xpos[base_id].copy()
    forward = data.xmat[base_id].reshape(3, 3)[:, 0]
    planar = [1, 3, 5]  # joints 2, 4 and 6 move the TCP in the arm's vertical plane
    jp, jr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    table = np.full((len(SEED_RADII), len(SEED_HEIGHTS), 7), np.nan)
    start = np.array(SEED_REST)
    _, rest_rotation = _fk(model, data, qadr, site, start)
    for k, height in enumerate(SEED_HEIGHTS):
        q = start.copy()
        for i, radius in enumerate(SEED_RADII):
            target = base + forward * radius + [0.0, 0.0, height]
            for _ in range(30):
                p, rotation = _fk(model, data, qadr, site, q)
                # Keep the seed's top-down orientation: the tool axis (z) and the wrist.
                tilt = np.cross(rotation[:, 2], rest_rotation[:, 2])
                err = np.concatenate([target - p, tilt])
                mujoco.mj_comPos(model, data)
                mujoco.mj_jacSite(model, data, jp, jr, site)
                jac = np.vstack([jp[:, dadr], jr[:, dadr]])[:, planar]
                step = np.linalg.lstsq(jac, err, rcond=None)[0]
                step *= min(1.0, 0.2 / max(np.max(np.abs(step)), 1e-12))
                q[planar] = np.clip(q[planar] + step, lower[planar], upper[planar])
                if np.max(np.abs(step)) < 1e-5:
                    break
            p, rotation = _fk(model, data, qadr, site, q)
            # (The model's TCP sits 0.1 mm off the arm's plane: a seed need not be exact.)
            if np.linalg.norm(target - p) < 5e-4 and rotation[2, 2] > 0.9999:
                table[i, k] = q
            else:
                q = table[i - 1, k].copy() if i and np.isfinite(table[i - 1, k, 0]) else start
            if i == 0:
                start = q.copy()  # the next height starts from this one's nearest
    return table


def plan_grasp(kinematics: PandaKinematics, tcp, yaw: float) -> dict | None:
    """The joint waypoints of a top-down grasp with the TCP at ``tcp`` and the jaws along
    ``yaw``: ``above`` (:data:`PRE_GRASP_CLEARANCE` higher), ``descent`` (from there straight
    down to the grasp, :data:`DESCENT_WAYPOINTS` steps) and ``lift`` (straight up by
    :data:`LIFT`), each solved from the one before; None where one is out of reach."""
    tcp = np.asarray(tcp, dtype=np.float64)
    offsets = {"descent": np.linspace(PRE_GRASP_CLEARANCE, 0.0, DESCENT_WAYPOINTS + 1),
               "lift": np.linspace(0.0, LIFT, DESCENT_WAYPOINTS + 1)[1:]}
    plan = {"descent": [], "lift": []}
    q = None
    for name, heights in offsets.items():
        for dz in heights:
            q, reached = kinematics.solve(tcp + [0.0, 0.0, dz], yaw, seed=q)
            if not reached:
                return None
            plan[name].append(q)
    plan["above"] = plan["descent"][0]
    return plan


def _fk(model, data, qadr, site, q):
    data.qpos[qadr] = q
    mujoco.mj_kinematics(model, data)
    return data.site_xpos[site].copy(), data.site_xmat[site].reshape(3, 3).copy()


def _wrap(angle):
    return (np.asarray(angle) + np.pi) % (2 * np.pi) - np.pi


# -- the motion --------------------------------------------------------------------------------
class _ArmCollision(Exception):
    """Raised inside a move when a link other than the fingers touches something."""


class PandaMotion(PhaseRunner):
    """The Panda's grasp phases on one scene (:class:`~grasp_env.robots.base.Motion`).

    Args:
        scene: The scene, compiled with the Panda.
        robot: The Panda robot (its hand and part names).
        frame_callback: Called with ``data`` every ``frame_every`` steps (video frames).
        frame_every: Steps between frames.
    """

    def __init__(self, scene: Scene, robot: PandaRobot,
                 frame_callback: Callable[[mujoco.MjData], None] | None = None,
                 frame_every: int = 20):
        act = np.array([scene.actuators[a] for a in ACTUATORS])
        super().__init__(scene, act, frame_callback, frame_every)
        self.hand = robot.hand
        self.kinematics = PandaKinematics(robot.mjcf)
        model = scene.model
        # Which geoms are the arm's links (not the fingers) and which are the robot's.
        prefix = robot.part("")
        robot_bodies = {b for b in range(model.nbody) if model.body(b).name.startswith(prefix)}
        fingers = {mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, robot.part(b))
                   for b in FINGER_BODIES}
        body = model.geom_bodyid
        collides = (model.geom_contype != 0) | (model.geom_conaffinity != 0)
        self._is_robot = np.isin(body, list(robot_bodies))
        self._is_link = self._is_robot & ~np.isin(body, list(fingers)) & collides
        joints = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, robot.part(j))
                  for j in ARM_JOINTS]
        self._arm_q = model.jnt_qposadr[joints]
        self._plan_key = None
        self._plan = None

    # -- planning (no simulation) ---------------------------------------------------------
    def plan(self, pose: GraspPose) -> dict | None:
        """:func:`plan_grasp` of ``pose`` (its TCP by this hand's grasp rule), remembered
        for the last pose (``refusal`` plans, ``run`` executes the same plan)."""
        if pose.tcp is None:
            pose = pose.for_hand(self.hand, self.scene.table_z)
        key = (tuple(np.round(pose.tcp, 9)), round(float(pose.yaw), 9))
        if key != self._plan_key:
            self._plan_key, self._plan = key, plan_grasp(self.kinematics, pose.tcp, pose.yaw)
        return self._plan

    def refusal(self, pose: GraspPose) -> Failure | None:
        """``unreachable`` where inverse kinematics finds no joint configuration (within
        the joint limits, 1 mm and 1 degree) for the approach, the grasp or the lift."""
        return None if self.plan(pose) is not None else Failure.UNREACHABLE

    # -- execution ----------------------------------------------------------------------
    def run(self, data: mujoco.MjData, pose: GraspPose,
            settled_object_z: np.ndarray) -> ExecutionResult:
        """Execute the grasp and measure what it did; raises
        :class:`~grasp_env.robots.motion.SimulationUnstable`, and ValueError for a pose that
        :meth:`refusal` refuses."""
        self._steps = 0
        result = ExecutionResult()
        if pose.tcp is None:
            pose = pose.for_hand(self.hand, self.scene.table_z)
        plan = self.plan(pose)
        if plan is None:
            raise ValueError("the Panda cannot reach this grasp pose (refusal() says "
                             "'unreachable'); it was not executed")
        half_open = float(pose.half_opening)
        try:
            self._joint_move(data, [plan["above"]], half_open, *APPROACH)
            self._joint_move(data, plan["descent"][1:], half_open, *DESCEND)
            if self.descent_blocked(data, float(pose.tcp[2])):
                result.blocked = True
                return self._finish(result)
            # Commanded fully closed: the grip servo saturates into a force.
            self._joint_move(data, [plan["descent"][-1]], 0.0, *CLOSE)
            result.grasped_object = self.object_in_hand(data)
            if result.grasped_object is None:
                return self._finish(result)
            self._joint_move(data, plan["lift"], 0.0, *LIFT_PHASE)
            self._joint_move(data, [plan["lift"][-1]], 0.0, *HOLD)
        except _ArmCollision:
            result.arm_collision = True
            return self._finish(result)
        return self._finish(self.measure_lift(data, result, settled_object_z))

    def retreat(self, data: mujoco.MjData) -> int:
        """Open the jaws, rise straight up (as far as the arm reaches, at most to the home
        height) and go home (put there: above everything, the way home crosses nothing),
        leaving the objects where that leaves them; returns the physics steps run. Raises
        :class:`~grasp_env.robots.motion.SimulationUnstable`."""
        self._steps = 0
        arm = data.ctrl[self._act[:7]].copy()
        try:
            self._joint_move(data, [arm], self._ctrl_high[7], *RELEASE)
            tcp = self.scene.tcp_position(data)
            home_z = self.kinematics.forward(HOME_ARM)[0][2]
            _, rotation = self.kinematics.forward(data.qpos[self._arm_q])
            yaw = float(np.arctan2(rotation[1, 0], rotation[0, 0]))
            raised, reached = self.kinematics.solve(
                [tcp[0], tcp[1], max(tcp[2], home_z)], yaw, seed=arm)
            if reached:
                self._joint_move(data, [raised], self._ctrl_high[7], *RISE)
        except _ArmCollision:
            pass  # on the way out: the arm is put home next anyway
        self.put_home(data)
        self._step(data, GO_HOME_STEPS)
        return self._steps

    # -- moving ---------------------------------------------------------------------------
    def _joint_move(self, data: mujoco.MjData, waypoints, grip: float, ramp_s: float,
                    hold_s: float) -> None:
        """Ramp the arm's targets through ``waypoints`` (joint configurations, passed in
        order, one smoothstep over the whole path) and the grip to ``grip`` over
        ``ramp_s`` (longer where the joint velocity limits need it), then hold ``hold_s``."""
        start = data.ctrl[self._act].copy()
        points = [start] + [np.append(q, grip) for q in waypoints]
        path = np.array(points)
        travel = np.sum(np.abs(np.diff(path[:, :7], axis=0)), axis=0)
        needed = SMOOTHSTEP_PEAK * np.max(travel / (VELOCITY_FRACTION * VELOCITY_LIMITS))
        ramp_s = max(ramp_s, float(needed))
        updates = max(1, round(ramp_s / (self._dt * RAMP_UPDATE_STEPS)))
        segments = len(path) - 1
        for i in range(1, updates + 1):
            s = i / updates
            u = s * s * (3 - 2 * s) * segments
            j = min(int(u), segments - 1)
            data.ctrl[self._act] = path[j] + (path[j + 1] - path[j]) * (u - j)
            self._step(data, RAMP_UPDATE_STEPS)
        data.ctrl[self._act] = path[-1]
        hold_steps = round(hold_s / self._dt)
        while hold_steps > 0:
            n = min(hold_steps, self.frame_every)
            self._step(data, n)
            hold_steps -= n

    def _step(self, data: mujoco.MjData, n: int):
        super()._step(data, n)
        if self.link_contact(data):
            raise _ArmCollision

    def link_contact(self, data: mujoco.MjData) -> bool:
        """Whether a link other than the fingers touches anything outside the robot (the
        table, an object, the floor)."""
        n = data.ncon
        if n == 0:
            return False
        g1, g2 = data.contact.geom1[:n], data.contact.geom2[:n]
        hit = (self._is_link[g1] & ~self._is_robot[g2]) | (self._is_link[g2] & ~self._is_robot[g1])
        return bool(np.any(hit))
