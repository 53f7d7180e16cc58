"""The grasp phases every robot's motion shares, and what one attempt measured.

A vertical parallel-jaw grasp runs the classic top-down script: open, move above the
grasp, descend, close, lift, hold. Actuator targets are ramped (smoothstep) so the
force-limited servos track them without impacts. A robot's motion
(:class:`grasp_env.robots.base.Motion`, e.g. :class:`grasp_env.robots.gantry.GantryMotion`)
builds on :class:`PhaseRunner` and measures what happened (:class:`ExecutionResult`):
whether the descent was blocked, which object both pads touch after closing
(robosuite/ManiSkill's *grasped*), how far it rose above its *settled* height (dm_control's
lift) and whether the pads still hold it. Whether that counts as success is the task's
rule (:mod:`grasp_env.tasks`).
"""

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import mujoco
import numpy as np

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
GO_HOME_STEPS = 10  # after the robot is put home: lets the servos take hold
# No phase ramps or holds longer than this (simulated seconds, 10x the longest above): a
# longer one is refused, since MuJoCo's stepping cannot be interrupted once it runs.
MAX_PHASE_SECONDS = 10.0


def check_duration(name: str, seconds, maximum: float) -> float:
    """``seconds`` as a float in ``[0, maximum]`` simulated seconds, else a ValueError
    naming ``name`` (a bound keeps every simulation from running for hours in C)."""
    if isinstance(seconds, bool) or not isinstance(seconds, int | float | np.integer
                                                  | np.floating):
        raise ValueError(f"{name} must be a number of simulated seconds, got {seconds!r}")
    value = float(seconds)
    if not 0.0 <= value <= maximum:  # NaN fails too
        raise ValueError(f"{name} must be in [0, {maximum:g}] simulated seconds, got {seconds!r}")
    return value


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
        arm_collision: A link other than the fingers touched the table or an object (arms).
    """

    blocked: bool = False
    grasped_object: int | None = None
    lift_height: float = 0.0
    held: bool = False
    sim_steps: int = 0
    arm_collision: bool = False

    @property
    def grasped(self) -> bool:
        return self.grasped_object is not None


class SimulationUnstable(RuntimeError):
    """MuJoCo raised a warning or the state became non-finite."""


class PhaseRunner:
    """Ramped actuator moves on a scene's ``MjData``, counted and filmed: the base of a
    robot's motion.

    Args:
        scene: The compiled scene.
        actuators: The actuator ids a motion commands, in the order of its targets.
        frame_callback: Called with ``data`` every ``frame_every`` steps (video frames).
        frame_every: Steps between frames.
    """

    def __init__(self, scene: Scene, actuators: np.ndarray,
                 frame_callback: Callable[[mujoco.MjData], None] | None = None,
                 frame_every: int = 20):
        if isinstance(frame_every, bool) or not isinstance(frame_every, int) or frame_every < 1:
            raise ValueError(f"frame_every must be a whole number >= 1, got {frame_every!r}")
        self.scene = scene
        self.frame_callback = frame_callback
        self.frame_every = frame_every
        model = scene.model
        self.timestep = float(model.opt.timestep)
        self._dt = model.opt.timestep
        self._act = np.asarray(actuators)
        self._ctrl_low = model.actuator_ctrlrange[self._act, 0]
        self._ctrl_high = model.actuator_ctrlrange[self._act, 1]
        self._steps = 0
        self._in_phase = False  # within _phase: the sleeping steps' settings are made
        # The robot's own joints (every joint but the objects' free joints).
        joints = [j for j in range(model.njnt) if model.jnt_type[j] != mujoco.mjtJoint.mjJNT_FREE]
        self._arm_qpos = np.array([model.jnt_qposadr[j] for j in joints])
        self._arm_dofs = np.array([model.jnt_dofadr[j] for j in joints])
        # Scene.park's float: an object whose applied force is exactly its weight, upward.
        self._object_bodies = np.array([obj.body for obj in scene.objects], np.int64)
        self._parked_force = np.zeros((len(scene.objects), 6))
        self._parked_force[:, :3] = (model.body_subtreemass[self._object_bodies, None]
                                     * -model.opt.gravity)

    # -- what a grasp measures ------------------------------------------------------------
    def descent_blocked(self, data: mujoco.MjData, grasp_z: float) -> bool:
        """Whether the TCP stopped more than :data:`BLOCKED_TOLERANCE` above ``grasp_z``."""
        return bool(self.scene.tcp_position(data)[2] > grasp_z + BLOCKED_TOLERANCE)

    def object_in_hand(self, data: mujoco.MjData) -> int | None:
        """The first scene object both pads touch, or None (:meth:`Scene.pads_touching` of
        every object, from one pass over the contacts: a clutter scene holds dozens)."""
        n = data.ncon
        if n == 0:
            return None
        g1, g2 = data.contact.geom1[:n], data.contact.geom2[:n]
        left, right = (set(g2[g1 == pad].tolist()) | set(g1[g2 == pad].tolist())
                       for pad in self.scene.pad_geoms)
        return next((i for i, obj in enumerate(self.scene.objects)
                     if not obj.geoms.isdisjoint(left) and not obj.geoms.isdisjoint(right)),
                    None)

    def measure_lift(self, data: mujoco.MjData, result: ExecutionResult,
                     settled_object_z) -> ExecutionResult:
        """``result`` with the grasped object's lift above its settled height and whether
        both pads still hold it."""
        index = result.grasped_object
        result.lift_height = float(
            self.scene.object_position(data, index)[2] - np.asarray(settled_object_z)[index]
        )
        result.held = all(self.scene.pads_touching(data, index))
        return result

    def put_home(self, data: mujoco.MjData) -> None:
        """Put the robot's joints at the home keyframe, at rest, its targets there too."""
        model = self.scene.model
        arm = self._arm_qpos
        data.qpos[arm] = model.key_qpos[self.scene.home_key][arm]
        data.qvel[self._arm_dofs] = 0.0
        data.ctrl[self._act] = model.key_ctrl[self.scene.home_key][self._act]

    def _finish(self, result: ExecutionResult) -> ExecutionResult:
        result.sim_steps = self._steps
        return result

    # -- moving ---------------------------------------------------------------------------
    def _move(self, data: mujoco.MjData, goal: np.ndarray, ramp_s: float, hold_s: float):
        """Ramp the actuator targets to ``goal`` over ``ramp_s``, then hold for ``hold_s``
        (each at most :data:`MAX_PHASE_SECONDS`)."""
        check_duration("a phase's ramp", ramp_s, MAX_PHASE_SECONDS)
        check_duration("a phase's hold", hold_s, MAX_PHASE_SECONDS)
        start = data.ctrl[self._act].copy()
        updates = max(1, round(ramp_s / (self._dt * RAMP_UPDATE_STEPS)))
        with self._phase(data):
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

    @contextmanager
    def _phase(self, data: mujoco.MjData) -> Iterator[None]:
        """The steps within under one setting of the sleeping steps (see :func:`_sleeping`),
        made once for a phase's ~40 steps rather than at each."""
        if _sleep_tolerance is None or self._in_phase:
            yield
            return
        with _sleeping(self.scene.model, data, _sleep_tolerance, self._parked(data)):
            self._in_phase = True
            try:
                yield
            finally:
                self._in_phase = False

    def _step(self, data: mujoco.MjData, n: int):
        model = self.scene.model
        if _sleep_tolerance is None or self._in_phase:
            mujoco.mj_step(model, data, nstep=n)
        else:
            with _sleeping(model, data, _sleep_tolerance, self._parked(data)):
                mujoco.mj_step(model, data, nstep=n)
        before = self._steps
        self._steps += n
        if self.frame_callback and before // self.frame_every != self._steps // self.frame_every:
            self.frame_callback(data)
        # ndarray methods, not np.any/np.all: this runs ~170 times a grasp
        if data.warning.number.any() or not np.isfinite(data.qpos).all():
            raise SimulationUnstable(warning_summary(data))

    def _parked(self, data: mujoco.MjData) -> np.ndarray:
        """The bodies of the objects :meth:`Scene.park` has taken out (their applied force
        is exactly their weight, upward)."""
        held = data.xfrc_applied[self._object_bodies]
        return self._object_bodies[(held == self._parked_force).all(axis=1)]


# The grasp phases' sleeping of bodies at rest: None (the default) steps every body
# (see sleep_at_rest).
_sleep_tolerance: float | None = None


@contextmanager
def sleep_at_rest(tolerance: float = 0.01) -> Iterator[None]:
    """Within the block, the grasp phases let bodies at rest sleep (MuJoCo's island
    sleeping, ``mjENBL_SLEEP``): an object whose island stays below ``tolerance`` (m/s,
    rad/s) is not simulated until something touches it. Cheaper trial physics for the
    dataset, whose trials start from a settled scene; ``mj_setState`` and ``mj_forward``
    wake every body, so each attempt is the same whatever ran before it. Resets and
    settling are never affected (they do not step through a :class:`PhaseRunner`)."""
    global _sleep_tolerance
    if isinstance(tolerance, bool) or not isinstance(tolerance, int | float) or not (
            0.0 < tolerance <= 1.0):
        raise ValueError(f"sleep tolerance must be a number in (0, 1], got {tolerance!r}")
    before, _sleep_tolerance = _sleep_tolerance, tolerance
    try:
        yield
    finally:
        _sleep_tolerance = before


@contextmanager
def _sleeping(model: mujoco.MjModel, data: mujoco.MjData, tolerance: float,
              parked: np.ndarray) -> Iterator[None]:
    """Steps within with sleeping on. The ``parked`` bodies float far from everything on
    an applied force, which keeps MuJoCo from ever letting them sleep: for these steps
    gravity compensation holds them instead (the same force, from the model: MuJoCo's is
    per body, so every body of a parked object's subtree gets it, as the applied force
    carries the subtree's weight), so they fall asleep and cost nothing; both are put back
    after. Needs a model with a gravity-compensated body (``ngravcomp``; every robot here
    has one), else they stay awake."""
    flags, before = model.opt.enableflags, model.opt.sleep_tolerance
    model.opt.enableflags = flags | int(mujoco.mjtEnableBit.mjENBL_SLEEP)
    model.opt.sleep_tolerance = tolerance
    swap = parked.size and model.ngravcomp
    if swap:
        held = _subtrees(model, parked)
        forces, gravcomp = data.xfrc_applied[parked], model.body_gravcomp[held]
        data.xfrc_applied[parked] = 0.0
        model.body_gravcomp[held] = 1.0
    try:
        yield
    finally:
        model.opt.enableflags, model.opt.sleep_tolerance = flags, before
        if swap:
            data.xfrc_applied[parked] = forces
            model.body_gravcomp[held] = gravcomp


def _subtrees(model: mujoco.MjModel, roots: np.ndarray) -> np.ndarray:
    """The bodies of the subtrees below ``roots``, the roots included (one body each for
    the objects a :class:`~grasp_env.scene.Scene` builds)."""
    inside = np.zeros(model.nbody, bool)
    inside[roots] = True
    while True:  # a level of the tree a pass
        grown = inside | inside[model.body_parentid]
        grown[0] = inside[0]  # the world is its own parent
        if (grown == inside).all():
            return np.flatnonzero(inside)
        inside = grown


def warning_summary(data: mujoco.MjData) -> str:
    """Name the MuJoCo warnings raised so far (or report a non-finite state)."""
    names = [mujoco.mjtWarning(i).name for i, n in enumerate(data.warning.number) if n > 0]
    return ", ".join(names) if names else "non-finite state"
