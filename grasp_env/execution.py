"""Scripted execution of one vertical parallel-jaw grasp.

The gripper follows the classic top-down script: open, move above the grasp,
descend, close, lift, hold. Joint targets are ramped (smoothstep) so the
force-limited servos track them without impacts. The script measures what happened
(:class:`ExecutionResult`): whether the descent was blocked, which object both pads
touch after closing (robosuite/ManiSkill's *grasped*), how far it rose above its
*settled* height (dm_control's lift) and whether the pads still hold it. Whether that
counts as success is the task's rule (:mod:`grasp_env.task`).
"""

from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np

from grasp_env.gripper import gripper_geometry
from grasp_env.scene import Scene

# Heights of the script (metres).
PRE_GRASP_CLEARANCE = 0.12  # the approach stops this far above the grasp height
LIFT = 0.15
BLOCKED_TOLERANCE = 0.008  # a descent that stops this far above its target hit something

# The ramped targets change every this many physics steps (8 ms): smooth for the servos,
# and it keeps Python out of the inner loop.
RAMP_UPDATE_STEPS = 4

# Phase durations (seconds of simulated time): (ramp, hold).
APPROACH = (0.6, 0.15)
DESCEND = (0.35, 0.15)
CLOSE = (0.1, 0.4)
LIFT_PHASE = (0.5, 0.0)
HOLD = (0.0, 1.0)
# Clearing the way after an attempt (clutter episodes): open, rise, go home.
RELEASE = (0.1, 0.1)
RISE = (0.3, 0.0)
GO_HOME_STEPS = 10  # after the arm is put home: lets the servos take hold


@dataclass
class ExecutionResult:
    """What one grasp attempt did.

    Attributes:
        blocked: The descent stopped short of the grasp height (it hit something).
        grasped_object: Index (in the scene) of the object both pads touch after closing,
            or None.
        lift_height: How far that object rose above its settled height (m).
        held: Both pads still touch it at the end of the hold.
        sim_steps: Physics steps run.
    """

    blocked: bool = False
    grasped_object: int | None = None
    lift_height: float = 0.0
    held: bool = False
    sim_steps: int = 0

    @property
    def grasped(self) -> bool:
        return self.grasped_object is not None


class SimulationUnstable(RuntimeError):
    """MuJoCo raised a warning or the state became non-finite."""


class GraspExecutor:
    """Runs the grasp script on a scene's ``MjData``.

    Args:
        scene: the compiled scene.
        frame_callback: called with ``data`` every ``frame_every`` steps (video frames).
        frame_every: steps between frames.
    """

    def __init__(
        self,
        scene: Scene,
        frame_callback: Callable[[mujoco.MjData], None] | None = None,
        frame_every: int = 20,
    ):
        self.scene = scene
        self.frame_callback = frame_callback
        self.frame_every = frame_every
        model = scene.model
        self._dt = model.opt.timestep
        gantry = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "gantry_x")
        self._origin = model.body_pos[gantry].copy()  # joint (x, y, z) = 0 puts the TCP here
        self._act = np.array([scene.actuators[a] for a in ("x", "y", "z", "yaw", "grip")])
        self._ctrl_low = model.actuator_ctrlrange[self._act, 0]
        self._ctrl_high = model.actuator_ctrlrange[self._act, 1]
        self._gripper = gripper_geometry()
        self._steps = 0
        # The gripper's own joints (every joint but the objects' free joints).
        joints = [j for j in range(model.njnt) if model.jnt_type[j] != mujoco.mjtJoint.mjJNT_FREE]
        self._arm_qpos = np.array([model.jnt_qposadr[j] for j in joints])
        self._arm_dofs = np.array([model.jnt_dofadr[j] for j in joints])

    # -- geometry -----------------------------------------------------------------------
    def reachable(self, position: np.ndarray) -> bool:
        """Whether the gantry can put the TCP above ``position`` and down to the table."""
        q = np.asarray(position)[:2] - self._origin[:2]
        return bool(np.all(q >= self._ctrl_low[:2]) and np.all(q <= self._ctrl_high[:2]))

    def grasp_height(self, surface_z: float) -> float:
        """Height of the pad centres for a grasp whose rectangle sees ``surface_z``."""
        return float(self._gripper.grasp_height(surface_z, self.scene.table_z))

    # -- execution ----------------------------------------------------------------------
    def run(
        self,
        data: mujoco.MjData,
        position: np.ndarray,
        yaw: float,
        opening: float,
        settled_object_z: np.ndarray,
    ) -> ExecutionResult:
        """Execute the grasp and measure what it did; raises :class:`SimulationUnstable`.

        ``settled_object_z`` holds each scene object's settled height (its lift is
        measured against it).
        """
        self._steps = 0
        result = ExecutionResult()
        grasp_z = self.grasp_height(float(position[2]))
        half_open = float(self._gripper.half_opening(opening))
        target = np.array([position[0], position[1], grasp_z, yaw])

        above = self._joint_targets(target + [0, 0, PRE_GRASP_CLEARANCE, 0], half_open)
        self._move(data, above, *APPROACH)
        down = self._joint_targets(target, half_open)
        self._move(data, down, *DESCEND)
        if self.scene.tcp_position(data)[2] > grasp_z + BLOCKED_TOLERANCE:
            result.blocked = True
            return self._finish(result)

        closed = down.copy()
        closed[4] = 0.0  # commanded fully closed: the grip servo saturates into a force
        self._move(data, closed, *CLOSE)
        result.grasped_object = next(
            (i for i in range(len(self.scene.objects)) if all(self.scene.pads_touching(data, i))),
            None,
        )
        if result.grasped_object is None:
            return self._finish(result)

        lifted = closed.copy()
        lifted[2] += LIFT
        self._move(data, lifted, *LIFT_PHASE)
        self._move(data, lifted, *HOLD)
        index = result.grasped_object
        result.lift_height = float(
            self.scene.object_position(data, index)[2] - np.asarray(settled_object_z)[index]
        )
        result.held = all(self.scene.pads_touching(data, index))
        return self._finish(result)

    def retreat(self, data: mujoco.MjData) -> int:
        """Open the jaws, rise to the home height and go home (put there: nothing is that
        high), leaving the objects where that leaves them (the next attempt of a clutter
        episode starts from there); returns the physics steps run. Raises
        :class:`SimulationUnstable`."""
        self._steps = 0
        home = self.scene.model.key_ctrl[self.scene.home_key][self._act]
        opened = data.ctrl[self._act].copy()
        opened[4] = self._ctrl_high[4]
        self._move(data, opened, *RELEASE)
        raised = opened.copy()
        raised[2] = max(raised[2], home[2])
        self._move(data, raised, *RISE)
        # Above every object now: the way home crosses nothing, so the arm is put there.
        model = self.scene.model
        arm = self._arm_qpos
        data.qpos[arm] = model.key_qpos[self.scene.home_key][arm]
        data.qvel[self._arm_dofs] = 0.0
        data.ctrl[self._act] = home
        self._step(data, GO_HOME_STEPS)
        return self._steps

    def _finish(self, result: ExecutionResult) -> ExecutionResult:
        result.sim_steps = self._steps
        return result

    def _joint_targets(self, tcp_xyz_yaw: np.ndarray, half_open: float) -> np.ndarray:
        q = np.empty(5)
        q[:3] = tcp_xyz_yaw[:3] - self._origin
        q[3] = tcp_xyz_yaw[3]
        q[4] = half_open
        return np.clip(q, self._ctrl_low, self._ctrl_high)

    def _move(self, data: mujoco.MjData, goal: np.ndarray, ramp_s: float, hold_s: float):
        """Ramp the actuator targets to ``goal`` over ``ramp_s``, then hold for ``hold_s``."""
        start = data.ctrl[self._act].copy()
        updates = max(1, round(ramp_s / (self._dt * RAMP_UPDATE_STEPS)))
        for i in range(1, updates + 1):
            s = i / updates
            data.ctrl[self._act] = start + (goal - start) * (s * s * (3 - 2 * s))
            self._step(data, RAMP_UPDATE_STEPS)
        data.ctrl[self._act] = goal
        hold_steps = round(hold_s / self._dt)
        while hold_steps > 0:
            n = min(hold_steps, self.frame_every)
            self._step(data, n)
            hold_steps -= n

    def _step(self, data: mujoco.MjData, n: int):
        model = self.scene.model
        mujoco.mj_step(model, data, nstep=n)
        before = self._steps
        self._steps += n
        if self.frame_callback and before // self.frame_every != self._steps // self.frame_every:
            self.frame_callback(data)
        if np.any(data.warning.number) or not np.all(np.isfinite(data.qpos)):
            raise SimulationUnstable(warning_summary(data))


def warning_summary(data: mujoco.MjData) -> str:
    """Name the MuJoCo warnings raised so far (or report a non-finite state)."""
    names = [mujoco.mjtWarning(i).name for i, n in enumerate(data.warning.number) if n > 0]
    return ", ".join(names) if names else "non-finite state"
