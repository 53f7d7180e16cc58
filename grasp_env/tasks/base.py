"""The task seam: what an episode asks, apart from how the env simulates and senses it.

The env (:class:`grasp_env.env.GraspEnv`) owns the simulation, the sensor and the robot,
and judges every attempt by the one success rule (:func:`judge`); a :class:`Task` owns the
rules of an episode, in dm_control's spirit: which objects a scene holds, how an episode is
spawned and settled, what an attempt reports and does to the scene (its reward, whether the
episode ends, whether the next attempt needs a new frame) and the reference (known-good)
grasps. The env's ``reset`` and ``step`` do the common work and call the task's hooks at
fixed points (Gymnasium's template method, as ``MujocoEnv.reset`` calls ``reset_model``):

``reset``: ``scene_objects`` -> (scene compiled or reused, keyframe, camera pose,
randomization) -> ``initialize_episode`` -> frame rendered.
``step``: action checked -> grasp planned, run and judged -> ``attempt_info`` ->
``after_attempt`` (reward, termination, the task's info) -> a new frame if it asks for one.
``execute_rectangle`` (an attempt that does not advance the episode) calls
``attempt_info`` only; ``reference_rectangles`` is called on demand, once a frame.

A new kind of episode is one new module beside :mod:`grasp_env.tasks.single` and
:mod:`grasp_env.tasks.clutter`; :mod:`grasp_env.tasks.template` is the one to copy.
"""

from __future__ import annotations

import enum
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

if TYPE_CHECKING:  # the type names only: importing this module loads no simulator
    import mujoco

    from grasp_env.hand import HandGeometry
    from grasp_env.objects import ObjectModel
    from grasp_env.robots.base import Motion
    from grasp_env.robots.motion import ExecutionResult
    from grasp_env.scene import Scene

SUCCESS_LIFT = 0.05  # success: lifted at least this far above its settled height, and held


class Failure(enum.StrEnum):
    """Why an attempt failed: ``info["failure"]`` (None on success). A ``str`` enum, so a
    member equals, prints and serialises as its value (``Failure.MISSED == "missed"``)."""

    NO_DEPTH = "no_depth"
    """No depth reading under the rectangle: the grasp cannot be placed."""
    OUT_OF_REACH = "out_of_reach"
    """The pose lies outside the robot's workspace (decided before any simulation)."""
    UNREACHABLE = "unreachable"
    """An arm finds no joint configuration for the pose (decided before any simulation)."""
    TOO_WIDE = "too_wide"
    """The rectangle asks for a wider opening than the jaws have."""
    MISSED = "missed"
    """The jaws closed on nothing (both pads never touched one object)."""
    SLIPPED = "slipped"
    """Grasped, but not lifted far enough or not held to the end."""
    COLLISION = "collision"
    """The descent stopped short: the hand came down on something."""
    ARM_COLLISION = "arm_collision"
    """A link other than the fingers touched the table or an object."""
    SIM_UNSTABLE = "sim_unstable"
    """The simulation raised a warning or became non-finite."""


@dataclass(frozen=True)
class Outcome:
    """The task's verdict on one grasp attempt."""

    success: bool
    failure: Failure | None
    """None on success, else why."""
    grasped_object: int | None
    """Index in the scene of the object both pads closed on, or None."""


def judge(execution: ExecutionResult) -> Outcome:
    """The success rule of the built-in tasks: an object grasped (both pads on it), lifted
    by :data:`SUCCESS_LIFT` above its settled height and still held after the hold. A
    descent stopped short (by the object or a neighbour) is a ``collision``; an arm's link
    (not its fingers) touching the table or an object is an ``arm_collision``."""
    if execution.arm_collision:
        return Outcome(False, Failure.ARM_COLLISION, None)
    if execution.blocked:
        return Outcome(False, Failure.COLLISION, None)
    if not execution.grasped:
        return Outcome(False, Failure.MISSED, None)
    success = bool(execution.held and execution.lift_height >= SUCCESS_LIFT)
    return Outcome(success, None if success else Failure.SLIPPED, execution.grasped_object)


@dataclass
class EpisodeRecord:
    """One rendered frame of an episode and what a grasp planned on it restores.

    Attributes:
        objects: The scene's bodies by name (scene order).
        obs: The observation (``rgb``, ``depth``, ``intrinsics``) the frame gave.
        camera_pose: ``(4, 4)`` true camera-to-world pose at the frame (OpenCV axes).
        state: The full MuJoCo integration state the frame was rendered in.
        settled_z: ``(n,)`` every body's height at the frame (lifts are measured from it).
        object_poses: Every body's ``(position, rotation matrix)`` at the frame.
        render_s: Wall-clock seconds the frame took to render.
        over: The episode has ended; ``step`` refuses until ``reset``.
        references: The task's reference rectangles of this frame, once asked for.
    """

    objects: tuple[str, ...]
    obs: dict
    camera_pose: np.ndarray
    state: np.ndarray
    settled_z: np.ndarray
    object_poses: list
    render_s: float
    over: bool = False
    references: tuple[np.ndarray, np.ndarray] | None = field(default=None, repr=False)


@dataclass(frozen=True)
class Simulation:
    """What the env lends a task's hooks: the compiled scene and its state, the robot.

    Attributes:
        scene: The compiled scene (:class:`grasp_env.scene.Scene`).
        data: Its simulation state.
        motion: The robot's motion on this scene (:class:`grasp_env.robots.base.Motion`).
        hand: The robot's hand (:class:`grasp_env.hand.HandGeometry`).
        model_of: The env's (cached) :class:`~grasp_env.objects.ObjectModel` of a name.
        restore: Puts ``data`` back in the state the current frame was rendered in.
    """

    scene: Scene
    data: mujoco.MjData
    motion: Motion
    hand: HandGeometry
    model_of: Callable[[str], ObjectModel]
    restore: Callable[[], None]


@dataclass(frozen=True)
class AfterAttempt:
    """What :meth:`Task.after_attempt` answers: the step's result and what it did to the
    scene.

    Attributes:
        reward: The attempt's reward.
        terminated: The episode reached its goal (Gymnasium's ``terminated``).
        truncated: The episode was cut off (its limits, or a scene that broke).
        info: The task's entries of ``step``'s ``info`` (they update the attempt's).
        new_frame: The scene changed: the env renders a new frame for the next attempt
            (False: the episode's frame stays, as in a one-grasp episode).
        sim_steps: Physics steps the hook ran.
    """

    reward: float
    terminated: bool
    truncated: bool = False
    info: dict = field(default_factory=dict)
    new_frame: bool = False
    sim_steps: int = 0


def success_reward(outcome: Outcome | None) -> float:
    """The built-in tasks' reward: 1 for a successful grasp, else 0."""
    return 1.0 if outcome is not None and outcome.success else 0.0


@runtime_checkable
class Task(Protocol):
    """The rules of an episode (see the module docstring for when each hook is called).

    Attributes:
        scene_box: The pile box the scene needs (``(half x, half y, wall height)`` metres,
            :func:`grasp_env.scene.build_scene`'s ``box``) or None.
        object_names: Every name an episode may hold (the env loads, and so checks, them).
    """

    scene_box: tuple[float, float, float] | None
    object_names: tuple[str, ...]

    def scene_objects(self, rng: np.random.Generator) -> tuple[str, ...]:
        """The bodies (names, in order) of the next episode's scene. The env compiles one
        scene per distinct tuple and keeps it, so a task with a fixed tuple never
        recompiles."""
        ...

    def initialize_episode(self, sim: Simulation, rng: np.random.Generator) -> dict:
        """Spawn the episode's objects on the reset scene and let physics settle them;
        returns the task's entries of ``reset``'s ``info``. Raises RuntimeError where the
        scene cannot be set up (the objects do not settle, no layout fits)."""
        ...

    def attempt_info(self, info: dict, outcome: Outcome | None, sim: Simulation) -> dict:
        """The attempt's ``info`` as the task reports it (``outcome``, by :func:`judge`, is
        None where the grasp was refused or failed before the motion ran). Returns a new
        dict; called by ``step`` and by ``execute_rectangle``."""
        ...

    def after_attempt(self, sim: Simulation, outcome: Outcome | None,
                      info: dict) -> AfterAttempt:
        """The episode's answer to an attempt of ``step`` (``info``: the attempt's, from
        :meth:`attempt_info`): update the scene and the episode's counts, and return the
        reward, whether the episode ended, the task's ``info`` entries and whether the next
        attempt needs a new frame."""
        ...

    def reference_rectangles(self, sim: Simulation,
                             record: EpisodeRecord) -> tuple[np.ndarray, np.ndarray]:
        """Image rectangles of known-good grasps on the frame of ``record`` (from the
        simulator's ground truth, never what an agent sees) for the robot's hand
        ``sim.hand``: ``(N, 5)`` float32 rectangles, best first, and the ``(N,)`` int64
        index of each one's object (as the task's ``reset`` info names the objects)."""
        ...
