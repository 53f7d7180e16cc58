"""``robot="gantry"``: the parallel-jaw gripper on a Cartesian gantry (the default robot).

The gripper (``assets/robots/gantry/gantry.xml``) rides slides x, y and z and a yaw hinge
anchored at the table centre, so its joint targets are the grasp pose itself: no inverse kinematics,
no arm to collide, a reach of the gantry's travel. A floating hand is the convention of
VGN and GIGA; :class:`GantryMotion` runs the classic top-down script (open, approach,
descend, close, lift, hold) with the shared phases of :mod:`grasp_env.robots.motion`.
"""

from __future__ import annotations

from collections.abc import Callable

import mujoco
import numpy as np

from grasp_env.geometry.grasp_pose import GraspPose
from grasp_env.hand import HandGeometry
from grasp_env.hand_mjcf import hand_from_mjcf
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
    RELEASE,
    RISE,
    ExecutionResult,
    PhaseRunner,
)
from grasp_env.scene import Scene
from grasp_env.tasks.base import Failure

ACTUATORS = ("x", "y", "z", "yaw", "grip")
HOME_QPOS = {"x": 0.0, "y": 0.45, "z": 0.45, "yaw": 0.0, "left_finger": 0.05,
             "right_finger": 0.05}  # parked out of the Kinect's view (y = 0.45 m), open
HOME_CTRL = {"x": 0.0, "y": 0.45, "z": 0.45, "yaw": 0.0, "grip": 0.05}


class GantryRobot(Robot):
    """The gantry gripper (see the module docstring)."""

    name = "gantry"
    mjcf = asset_path("robots/gantry/gantry.xml")

    @property
    def hand(self) -> HandGeometry:
        return hand_from_mjcf(str(self.mjcf))

    def home(self):
        return dict(HOME_QPOS), dict(HOME_CTRL)

    def motion(self, scene: Scene, frame_callback=None, frame_every: int = 20) -> GantryMotion:
        return GantryMotion(scene, self, frame_callback, frame_every)


class GantryMotion(PhaseRunner):
    """The gantry's grasp script on one scene (:class:`~grasp_env.robots.base.Motion`).

    Args:
        scene: The scene, compiled with the gantry.
        robot: The gantry robot (its hand and part names).
        frame_callback: Called with ``data`` every ``frame_every`` steps (video frames).
        frame_every: Steps between frames.
    """

    def __init__(self, scene: Scene, robot: Robot,
                 frame_callback: Callable[[mujoco.MjData], None] | None = None,
                 frame_every: int = 20):
        act = np.array([scene.actuators[a] for a in ACTUATORS])
        super().__init__(scene, act, frame_callback, frame_every)
        model = scene.model
        gantry = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, robot.part("gantry_x"))
        self._origin = model.body_pos[gantry].copy()  # joint (x, y, z) = 0 puts the TCP here
        self.hand = robot.hand

    # -- geometry -----------------------------------------------------------------------
    def reachable(self, position: np.ndarray) -> bool:
        """Whether the gantry can put the TCP above ``position`` and down to the table."""
        q = np.asarray(position)[:2] - self._origin[:2]
        return bool(np.all(q >= self._ctrl_low[:2]) and np.all(q <= self._ctrl_high[:2]))

    def refusal(self, pose: GraspPose) -> Failure | None:
        """``out_of_reach`` where the gantry's travel does not reach the pose."""
        return None if self.reachable(pose.position) else Failure.OUT_OF_REACH

    def grasp_height(self, surface_z: float) -> float:
        """Height of the pad centres for a grasp whose rectangle sees ``surface_z``."""
        return float(self.hand.grasp_height(surface_z, self.scene.table_z))

    # -- execution ----------------------------------------------------------------------
    def run(self, data: mujoco.MjData, pose: GraspPose,
            settled_object_z: np.ndarray) -> ExecutionResult:
        """Execute the grasp and measure what it did; raises
        :class:`~grasp_env.robots.motion.SimulationUnstable`."""
        self._steps = 0
        result = ExecutionResult()
        if pose.tcp is None:
            pose = pose.for_hand(self.hand, self.scene.table_z)
        grasp_z = float(pose.tcp[2])
        half_open = float(pose.half_opening)
        target = np.array([pose.tcp[0], pose.tcp[1], grasp_z, pose.yaw])

        above = self._joint_targets(target + [0, 0, PRE_GRASP_CLEARANCE, 0], half_open)
        self._move(data, above, *APPROACH)
        down = self._joint_targets(target, half_open)
        self._move(data, down, *DESCEND)
        if self.descent_blocked(data, grasp_z):
            result.blocked = True
            return self._finish(result)

        closed = down.copy()
        closed[4] = 0.0  # commanded fully closed: the grip servo saturates into a force
        self._move(data, closed, *CLOSE)
        result.grasped_object = self.object_in_hand(data)
        if result.grasped_object is None:
            return self._finish(result)

        lifted = closed.copy()
        lifted[2] += LIFT
        self._move(data, lifted, *LIFT_PHASE)
        self._move(data, lifted, *HOLD)
        return self._finish(self.measure_lift(data, result, settled_object_z))

    def retreat(self, data: mujoco.MjData) -> int:
        """Open the jaws, rise to the home height and go home (put there: nothing is that
        high), leaving the objects where that leaves them (the next attempt of a clutter
        episode starts from there); returns the physics steps run. Raises
        :class:`~grasp_env.robots.motion.SimulationUnstable`."""
        self._steps = 0
        home = self.scene.model.key_ctrl[self.scene.home_key][self._act]
        opened = data.ctrl[self._act].copy()
        opened[4] = self._ctrl_high[4]
        self._move(data, opened, *RELEASE)
        raised = opened.copy()
        raised[2] = max(raised[2], home[2])
        self._move(data, raised, *RISE)
        # Above every object now: the way home crosses nothing, so the gantry is put there.
        self.put_home(data)
        self._step(data, GO_HOME_STEPS)
        return self._steps

    def _joint_targets(self, tcp_xyz_yaw: np.ndarray, half_open: float) -> np.ndarray:
        q = np.empty(5)
        q[:3] = tcp_xyz_yaw[:3] - self._origin
        q[3] = tcp_xyz_yaw[3]
        q[4] = half_open
        return np.clip(q, self._ctrl_low, self._ctrl_high)
