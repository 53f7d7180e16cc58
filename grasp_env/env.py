"""The grasp envs' common base and ``PyramidGrasp-v0``: the Gymnasium face of scene, sensor,
robot and task.

:class:`GraspEnv` does what every episode needs (the compiled scenes, the Kinect frame
and its camera jitter from :mod:`grasp_env.sensors.rendering`, the randomization, planning
and running a grasp with the robot) and calls its :class:`~grasp_env.tasks.base.Task`'s
hooks for the rules;
:class:`PyramidGraspEnv` is it with the paper's single-object task,
:class:`grasp_env.clutter_env.PyramidGraspClutterEnv` with the clutter task.
"""

from __future__ import annotations

import copy
import numbers
import os
import time
from dataclasses import dataclass

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces
from gymnasium.utils import EzPickle
from gymnasium.vector import AutoresetMode

from grasp_env._gl import make_renderer, renderer_allowed
from grasp_env.geometry.camera import pose_from_mujoco
from grasp_env.geometry.grasp_pose import NoDepthError, rectangle_to_pose
from grasp_env.geometry.rectangles import wrap_angle
from grasp_env.objects import PAPER_OBJECTS, load_object
from grasp_env.objects.splits import resolve_objects
from grasp_env.randomization import Randomizer
from grasp_env.robots import DEFAULT_ROBOT, Motion, Robot, resolve_robot
from grasp_env.robots.motion import SimulationUnstable
from grasp_env.scene import Scene, build_scene
from grasp_env.sensors import make_depth_model
from grasp_env.sensors.kinect import KINECT_V1
from grasp_env.sensors.rendering import kinect_renderer, place_camera, sense_frame
from grasp_env.tasks.base import EpisodeRecord, Failure, Outcome, Simulation, Task, judge
from grasp_env.tasks.single import SETTLE_SECONDS, SingleObjectTask
from grasp_env.timing import Timing
from grasp_env.vector import warn_if_built_to_drop_actions

# Every value info["failure"] can take besides None (the members of Failure, as strings).
FAILURE_REASONS = tuple(failure.value for failure in Failure)
# The intrinsics' bound in the observation space, in frame sides: no focal length or
# principal point of a real camera comes near 100 times the image's larger side.
INTRINSICS_BOUND_SIDES = 100
# Compiled scenes (model, state, renderers: tens of MB each) kept per env, least recently
# used dropped first: a clutter env meets a new object set every round, and a long run
# (a dataset worker) otherwise grows without bound. A scene is rebuilt identically.
MAX_SCENES = 8


@dataclass
class _SceneSlot:
    """A compiled scene with its simulation state, the robot's motion and the renderers (one
    per set of objects)."""

    scene: Scene
    data: mujoco.MjData
    motion: Motion
    sim: Simulation
    kinect: mujoco.Renderer
    base_cam_pos: np.ndarray
    base_cam_quat: np.ndarray
    overview: mujoco.Renderer | None = None


class GraspEnv(gym.Env):
    """The base of the grasp envs: one table, one Kinect, one robot, a task's rules.

    ``reset`` and ``step`` do the common work and call the task's hooks (see
    :mod:`grasp_env.tasks.base`); subclasses choose the task and document the env.

    Args:
        task: The rules (a :class:`~grasp_env.tasks.base.Task`).
        depth_noise, render_mode, camera_jitter, randomize, object_mass, robot: See
            :class:`PyramidGraspEnv`.
    """

    # Each episode of PyramidGrasp-v0 is one step: Gymnasium's default "next step"
    # autoreset would spend every other vector step (and its action) on a reset.
    metadata = {"render_modes": ["rgb_array", "rgb_array_list"], "render_fps": 25,
                "autoreset_mode": AutoresetMode.SAME_STEP}
    # The keys ``reset(options=...)`` takes: none, an episode is its seed's (a subclass that
    # reads options names them here, so that every other key is still refused).
    reset_options: frozenset[str] = frozenset()

    def __init__(
        self,
        task: Task,
        *,
        depth_noise: str = "kinect",
        render_mode: str | None = None,
        camera_jitter: bool = True,
        randomize: str | dict = "none",
        object_mass: float | None = None,
        robot: str | Robot = DEFAULT_ROBOT,
    ):
        if not isinstance(task, Task):
            raise ValueError(f"task must implement grasp_env.tasks.base.Task, got {task!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be one of {self.metadata['render_modes']} or None, "
                f"got {render_mode!r}"
            )
        if not isinstance(camera_jitter, bool | np.bool_):
            raise ValueError(f"camera_jitter must be True or False, got {camera_jitter!r}")
        if object_mass is not None:
            object_mass = _number("object_mass", object_mass, minimum=0.0, inclusive=False)
        warn_if_built_to_drop_actions(type(self).__name__)
        self.robot = resolve_robot(robot)
        self.hand = self.robot.hand
        self.task = task
        self.depth_model = make_depth_model(depth_noise)
        self._depth_model_name = depth_noise
        self.randomizer = Randomizer(randomize, self.depth_model)  # checks the setting
        self._randomization = {}
        self.object_mass = object_mass
        self.render_mode = render_mode
        self.camera_jitter = bool(camera_jitter)
        self._objects = {}

        self.camera = KINECT_V1
        self.intrinsics = self.camera.intrinsics().astype(np.float32)
        width, height = self.camera.width, self.camera.height
        self.observation_space = spaces.Dict(
            {
                "rgb": spaces.Box(0, 255, (height, width, 3), np.uint8),
                "depth": spaces.Box(0.0, self.depth_model.max_range_m, (height, width), np.float32),
                "intrinsics": spaces.Box(0.0, INTRINSICS_BOUND_SIDES * max(width, height),
                                         (3, 3), np.float32),
            }
        )
        self.action_space = spaces.Box(
            low=np.array([0, 0, -np.pi / 2, 1, 1], np.float32),
            high=np.array(
                [width - 1, height - 1, np.pi / 2, width, height],
                np.float32,
            ),
        )
        self._slots: dict[tuple[str, ...], _SceneSlot] = {}
        self._slot: _SceneSlot | None = None
        self._record: EpisodeRecord | None = None
        self._closed = False
        self._frames: list[np.ndarray] = []

    # -- objects and scenes ----------------------------------------------------------------
    @staticmethod
    def _close_slot(slot: _SceneSlot) -> None:
        slot.kinect.close()
        if slot.overview is not None:
            slot.overview.close()

    def model_of(self, name: str):
        """The :class:`~grasp_env.objects.ObjectModel` of ``name`` (loaded once per env)."""
        if name not in self._objects:
            self._objects[name] = load_object(name, mass=self.object_mass)
        return self._objects[name]

    def _scene_slot(self, names: tuple[str, ...]) -> _SceneSlot:
        if names in self._slots:
            self._slots[names] = self._slots.pop(names)  # most recently used last
        else:
            while len(self._slots) >= MAX_SCENES:  # clutter draws a new object set per round
                self._close_slot(self._slots.pop(next(iter(self._slots))))
            renderer_allowed()
            scene = build_scene([self.model_of(name) for name in names], self.camera,
                                box=self.task.scene_box, robot=self.robot)
            data = mujoco.MjData(scene.model)
            cam = scene.kinect_camera
            frame_every = max(1, round(1.0 / (self.metadata["render_fps"]
                                              * scene.model.opt.timestep)))
            motion = self.robot.motion(scene, frame_callback=self._record_frame,
                                       frame_every=frame_every)
            self._slots[names] = _SceneSlot(
                scene=scene,
                data=data,
                motion=motion,
                sim=Simulation(scene, data, motion, self.hand, self.model_of, self._restore),
                kinect=kinect_renderer(scene.model, self.camera),
                base_cam_pos=scene.model.cam_pos[cam].copy(),
                base_cam_quat=scene.model.cam_quat[cam].copy(),
            )
        return self._slots[names]

    @property
    def episode(self) -> EpisodeRecord | None:
        """The current frame's :class:`~grasp_env.tasks.base.EpisodeRecord` (None before
        ``reset``). Holds the simulator's ground truth: for tests and tools, not agents."""
        return self._record

    # -- Gymnasium API -----------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        self._check_reset_options(options)
        super().reset(seed=seed)
        renderer_allowed()  # a forked child must not reach a renderer its parent made
        rng = self.np_random
        names = self.task.scene_objects(rng)
        slot = self._scene_slot(names)
        self._slot = slot
        scene, data = slot.scene, slot.data

        t0 = time.perf_counter()
        mujoco.mj_resetDataKeyframe(scene.model, data, scene.home_key)
        place_camera(scene.model, scene.kinect_camera, slot.base_cam_pos, slot.base_cam_quat,
                     rng if self.camera_jitter else None)
        self._randomization, self.depth_model = self.randomizer.apply(rng, scene)
        task_info = self.task.initialize_episode(slot.sim, rng)
        settle_s = time.perf_counter() - t0

        self._record = self._observe(slot, names, rng)
        self._frames = []
        self._closed = False
        info = {
            **task_info,
            **self._robot_info(),
            "camera_pose": self._record.camera_pose.copy(),
            "timing": Timing(settle_s=settle_s, render_s=self._record.render_s),
            "randomization": copy.deepcopy(self._randomization),
        }
        return self._copy_obs(self._record.obs), info

    def _check_reset_options(self, options) -> None:
        """Refuse options that are not a dict, or name a key this env does not read (they
        would be ignored without a word)."""
        if options is None:
            return
        if not isinstance(options, dict):
            raise ValueError(f"reset options must be a dict or None, got "
                             f"{type(options).__name__} {options!r}")
        unknown = sorted(map(repr, set(options) - self.reset_options))
        if unknown:
            takes = (f"it takes {sorted(self.reset_options)}" if self.reset_options
                     else "it takes none: an episode is set by its seed and the env's arguments")
            raise ValueError(f"{type(self).__name__}.reset: unknown option(s) "
                             f"{', '.join(unknown)}; {takes}")

    def _observe(self, slot: _SceneSlot, names, rng: np.random.Generator) -> EpisodeRecord:
        """Render the Kinect frame of the scene as it is and record what a grasp planned on
        it restores: the simulation state, every object's settled height and pose."""
        scene, model, data = slot.scene, slot.scene.model, slot.data
        t0 = time.perf_counter()
        camera_pose = pose_from_mujoco(
            data.cam_xpos[scene.kinect_camera], data.cam_xmat[scene.kinect_camera]
        )
        rgb, depth = sense_frame(slot.kinect, data, scene.kinect_camera, self.depth_model,
                                 self._depth_model_name, self.intrinsics, rng)
        render_s = time.perf_counter() - t0

        state_spec = mujoco.mjtState.mjSTATE_INTEGRATION
        state = np.empty(mujoco.mj_stateSize(model, state_spec))
        mujoco.mj_getState(model, data, state, state_spec)
        obs = {"rgb": rgb, "depth": depth, "intrinsics": self.intrinsics.copy()}
        indices = range(len(scene.objects))
        return EpisodeRecord(
            objects=tuple(names),
            obs=obs,
            camera_pose=camera_pose,
            state=state,
            settled_z=np.array([scene.object_position(data, i)[2] for i in indices]),
            object_poses=[
                (scene.object_position(data, i), scene.object_rotation(data, i)) for i in indices
            ],
            render_s=render_s,
        )

    def _robot_info(self) -> dict:
        """The robot's name and its hand as plain numbers in metres (what an agent searches
        with: :meth:`grasp_env.hand.HandGeometry.from_dict` reads it back)."""
        return {"robot": self.robot.name, "hand": self.hand.as_dict()}

    def step(self, action):
        self._check_episode("step()")
        if self._record.over:
            raise RuntimeError("the episode is over; call reset()")
        rectangle = self._validate_action(action)
        slot = self._slot
        info, outcome = self._attempt(rectangle)
        info = self.task.attempt_info(info, outcome, slot.sim)

        t0 = time.perf_counter()
        after = self.task.after_attempt(slot.sim, outcome, info)
        terminated, truncated = bool(after.terminated), bool(after.truncated)
        info.update(after.info)
        if after.new_frame:
            settle_s = time.perf_counter() - t0
            timing = info["timing"]
            self._record = self._observe(slot, self._record.objects, self.np_random)
            info["timing"] = Timing(
                execute_s=timing["execute_s"], sim_steps=timing["sim_steps"] + after.sim_steps,
                motion_seconds=timing["motion_seconds"], settle_s=settle_s,
                render_s=self._record.render_s)
        self._record.over = terminated or truncated
        info.update(self._robot_info())
        info["randomization"] = copy.deepcopy(self._randomization)
        return (self._copy_obs(self._record.obs), float(after.reward), terminated, truncated,
                info)

    def render(self):
        if self.render_mode is None or self._slot is None:
            return None
        if self.render_mode == "rgb_array_list":
            frames, self._frames = self._frames, []
            return frames or [self._overview_frame(self._slot.data)]
        return self._overview_frame(self._slot.data)

    def close(self):
        for slot in self._slots.values():
            self._close_slot(slot)
        self._slots.clear()
        self._slot = None
        self._record = None
        self._closed = True

    # -- grasping -------------------------------------------------------------------------------
    def execute_rectangle(self, rectangle) -> dict:
        """Execute one grasp rectangle on the current frame's scene without advancing the
        episode.

        The simulation is restored to the state the observation was rendered in, so a
        dataset generator can try many rectangles on one rendered frame. Returns the
        attempt's part of :meth:`step`'s ``info``.
        """
        self._check_episode("execute_rectangle()")
        info, outcome = self._attempt(self._validate_action(rectangle))
        return self.task.attempt_info(info, outcome, self._slot.sim)

    def _attempt(self, rectangle: np.ndarray) -> tuple[dict, Outcome | None]:
        """Plan and run a valid rectangle's grasp from the frame's state: returns the info
        dict and the task's :class:`~grasp_env.tasks.base.Outcome` (None where the grasp
        was refused or failed before the motion ran, and ``slot.data`` was left as it was)."""
        record, slot = self._record, self._slot
        outcome = None
        t0 = time.perf_counter()
        info = {
            "success": False,
            "grasped": False,
            "lift_height": 0.0,
            "failure": None,
            "grasp_pose": None,
        }
        steps = 0
        try:
            pose = rectangle_to_pose(rectangle, record.obs["depth"], self.intrinsics,
                                     record.camera_pose, self.hand, slot.scene.table_z)
            info["grasp_pose"] = pose.as_dict()
            info["failure"] = self._refusal(pose)
            if info["failure"] is None:
                result = self._run_grasp(pose)
                steps = result.sim_steps
                outcome = judge(result)
                info.update(
                    success=outcome.success,
                    grasped=result.grasped,
                    lift_height=result.lift_height,
                    failure=outcome.failure,
                )
        except NoDepthError:
            info["failure"] = Failure.NO_DEPTH
        except SimulationUnstable:
            info["failure"] = Failure.SIM_UNSTABLE
            outcome = Outcome(False, Failure.SIM_UNSTABLE, None)
        info["timing"] = Timing(
            render_s=record.render_s, execute_s=time.perf_counter() - t0, sim_steps=steps,
            motion_seconds=steps * slot.motion.timestep,
        )
        return info, outcome

    def _refusal(self, pose) -> Failure | None:
        """Why a grasp pose cannot be attempted at all, or None."""
        if self.hand.too_wide(pose.opening):
            return Failure.TOO_WIDE
        return self._slot.motion.refusal(pose)

    def _run_grasp(self, pose):
        """Restore the frame's scene and run the robot's grasp motion on it."""
        self._restore()
        self._frames = []
        return self._slot.motion.run(self._slot.data, pose, self._record.settled_z)

    def _restore(self) -> None:
        """Put the simulation back in the state the current frame was rendered in."""
        slot = self._slot
        mujoco.mj_setState(slot.scene.model, slot.data, self._record.state,
                           mujoco.mjtState.mjSTATE_INTEGRATION)
        slot.data.warning.number[:] = 0
        mujoco.mj_forward(slot.scene.model, slot.data)

    def reference_rectangles(self, with_owners: bool = False):
        """Image rectangles of known-good grasps on the current frame, best first, for this
        env's robot's hand (the task's :meth:`~grasp_env.tasks.base.Task.reference_rectangles`).

        These use the simulator's ground truth (object poses, true camera pose): they are the
        tests' and the dataset's known-good grasps, never something an agent sees.
        Returns an ``(N, 5)`` float32 array (N may be 0 where no grasp fits); with
        ``with_owners`` also the ``(N,)`` index of the object of each (into ``reset``'s
        ``info["objects"]``; all 0 for one object).
        """
        self._check_episode("reference_rectangles()")
        record = self._record
        if record.references is None:
            record.references = self.task.reference_rectangles(self._slot.sim, record)
        rects, owners = record.references
        return (rects.copy(), owners.copy()) if with_owners else rects.copy()

    # -- helpers ---------------------------------------------------------------------------
    def _check_episode(self, call: str) -> None:
        if self._closed:
            raise RuntimeError(f"{call} on a closed env; make a new one (or reset() this one)")
        if self._record is None:
            raise RuntimeError(f"call reset() before {call}")

    def _validate_action(self, action) -> np.ndarray:
        raw = np.asarray(action)
        if raw.dtype.kind not in "iuf":  # not booleans, complex numbers, strings or objects
            raise ValueError(
                f"action must be 5 real numbers [cx, cy, angle, width, height], got "
                f"{raw.dtype} values {action!r}"
            )
        a = raw.astype(np.float64)
        if a.shape != (5,):
            raise ValueError(
                f"action must have shape (5,) [cx, cy, angle, width, height], got {a.shape}"
            )
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action must be finite, got {a.tolist()}")
        cx, cy, angle, width, height = a
        columns, rows = self.camera.width, self.camera.height
        if not (0 <= cx <= columns - 1 and 0 <= cy <= rows - 1):
            raise ValueError(
                f"rectangle centre ({cx:.1f}, {cy:.1f}) is outside the {columns}x{rows} image"
            )
        low, high = self.action_space.low, self.action_space.high
        if not (low[3] <= width <= high[3] and low[4] <= height <= high[4]):
            raise ValueError(
                f"rectangle width and height must be in [{low[3]:g}, {high[3]:g}] and "
                f"[{low[4]:g}, {high[4]:g}] pixels, got {width:g}, {height:g}"
            )
        a[2] = wrap_angle(angle)
        return a

    def _overview_frame(self, data: mujoco.MjData) -> np.ndarray:
        slot = self._slot
        if slot.overview is None:
            slot.overview = make_renderer(slot.scene.model, self.camera.height, self.camera.width)
        slot.overview.update_scene(data, camera=slot.scene.overview_camera)
        return slot.overview.render().copy()

    def _record_frame(self, data: mujoco.MjData):
        if self.render_mode == "rgb_array_list":
            self._frames.append(self._overview_frame(data))

    @staticmethod
    def _copy_obs(obs: dict) -> dict:
        return {k: v.copy() for k, v in obs.items()}


class PyramidGraspEnv(GraspEnv, EzPickle):
    """Grasp one object on a table from a single simulated Kinect RGB-D frame.

    ## Description
    A table with one object lies under a Kinect v1 looking straight down from 0.8 m
    (640x480, fx = fy = 525 px, small seeded pose jitter). An agent looks at the RGB-D
    frame and answers with one oriented grasp rectangle in the image. The env maps the
    rectangle to a vertical parallel-jaw grasp
    (:func:`grasp_env.geometry.grasp_pose.rectangle_to_pose`, with the robot's hand),
    executes it with the robot in MuJoCo (the gantry gripper by default: open, approach,
    descend, close, lift 15 cm, hold 1 s) and reports whether the object was lifted.

    ## Action Space
    ``Box(shape=(5,), float32)``: ``[cx, cy, angle, width, height]``. ``cx, cy``: the
    rectangle centre in pixels; ``angle`` in ``[-pi/2, pi/2)``: the direction along which
    the jaws close, from the image x axis, counter-clockwise as seen in the image (y
    points down; GG-CNN / Cornell convention; other angles are wrapped); ``width``: the
    extent along that direction (the opening), ``height``: across it (the jaw size), both
    in pixels. A malformed action raises ``ValueError``.

    ## Observation Space
    ``Dict``: ``rgb`` ``(480, 640, 3)`` uint8; ``depth`` ``(480, 640)`` float32 metres of
    planar depth, 0 where the sensor has no reading; ``intrinsics`` ``(3, 3)`` float32.
    The simulator's ground truth never appears in it. ``step`` returns the observation
    the grasp was planned on.

    The rules (spawning, success, reward, termination, reference grasps) are the task's,
    :class:`grasp_env.tasks.single.SingleObjectTask`.

    ## Rewards
    1.0 if the object is lifted at least 5 cm above its settled height and still held
    at the end of the hold, else 0.0.

    ## Starting State
    The object (``object=`` or drawn from ``objects=``) is placed at a uniformly random
    position in a 20 x 14 cm box at the table centre with a uniformly random yaw, and
    physics settles it. The robot waits out of view.

    ## Episode End
    Every step is one grasp attempt and terminates the episode. ``truncated`` is always
    False (time limits belong to the ``TimeLimit`` wrapper). ``metadata["autoreset_mode"]``
    is ``SAME_STEP``: a vector env resets a finished copy within the step, so no action is
    spent on a reset (``gym.make_vec`` with the default vectorization builds it so; pass
    ``vector_kwargs={"autoreset_mode": gym.vector.AutoresetMode.SAME_STEP}`` with
    ``vectorization_mode="sync"`` or ``"async"``).

    ## Info
    ``success``, ``grasped`` (both pads touched the object after closing), ``lift_height``
    (m), ``failure`` (None or one of ``no_depth``, ``out_of_reach``, ``too_wide``,
    ``missed``, ``slipped``, ``collision``, ``sim_unstable``, and for arms ``unreachable``
    and ``arm_collision``: :class:`grasp_env.tasks.base.Failure`, a ``str`` enum),
    ``grasp_pose`` (``position``, ``yaw``, ``opening``), ``object``, ``timing``
    (``render_s``, ``execute_s``, ``sim_steps``, ``motion_seconds``: the simulated seconds
    of the robot's motion). ``reset`` returns ``object``, ``camera_pose`` (4x4
    camera-to-world, OpenCV axes) and ``timing``. Both carry ``robot`` (its name),
    ``hand`` (the robot's hand as plain numbers in metres: ``max_opening``,
    ``pad_thickness``, ``pad_length``, ``pad_height``, ``palm_height``, ``palm_half_size``
    and the grasp rule's ``grasp_depth``, ``pad_floor_clearance``, ``opening_margin``; the
    same as ``env.unwrapped.hand``, a :class:`grasp_env.hand.HandGeometry`) and
    ``randomization``: the values drawn for the episode (empty for ``randomize="none"``).

    ## Arguments
    - ``object``: ``"random"`` (default: one of the paper's six, drawn at each reset), a
      name from :func:`grasp_env.list_objects` (e.g. ``"flashlight"``, ``"ycb:037_scissors"``)
      or a path to a ``.obj``/``.stl``/``.ply`` mesh in metres.
    - ``objects``: instead of ``object``, the objects an episode draws from (uniformly, at
      each reset): a spec of :func:`grasp_env.objects.splits.resolve_objects` (``"train"``,
      ``"test"``, ``"paper"``, ``"gen:<seed>"``, names, mesh paths, or a list of them).
    - ``robot``: ``"gantry"`` (default, the gripper on a Cartesian gantry), another name
      registered in :mod:`grasp_env.robots`, or a :class:`grasp_env.robots.base.Robot`.
    - ``depth_noise``: a registered depth model (:mod:`grasp_env.sensors`): ``"kinect"``
      (default, :class:`grasp_env.sensors.kinect.KinectNoise`), ``"none"`` (clean metric
      depth) or one added with :func:`grasp_env.sensors.register_depth_model`.
    - ``render_mode``: ``None``, ``"rgb_array"`` (overview camera) or ``"rgb_array_list"``
      (the frames of the last grasp execution, one every ``1 / metadata["render_fps"]``
      simulated seconds of the motion, for videos: :mod:`grasp_env.video`).
    - ``camera_jitter``: jitter the Kinect pose at each reset (default True).
    - ``object_mass``: override the object's mass (kg).
    - ``settle_seconds``: simulated time the object settles before the frame is taken
      (default 0.5, at most 5: MuJoCo's stepping cannot be interrupted).
    - ``randomize``: ``"none"`` (default: the fixed look), ``"light"``, ``"full"`` or a dict
      of factor ranges (:mod:`grasp_env.randomization`): light, table, object colours,
      camera height and tilt, object friction and mass, Kinect noise, drawn at each reset
      from its seed (``depth_model`` is then the episode's).

    ## Version History
    - v0: initial release.
    """

    def __init__(
        self,
        object: str | None = None,  # noqa: A002 - the public argument name of the env
        depth_noise: str = "kinect",
        render_mode: str | None = None,
        camera_jitter: bool = True,
        object_mass: float | None = None,
        settle_seconds: float = SETTLE_SECONDS,
        randomize: str | dict = "none",
        objects=None,
        robot: str | Robot = DEFAULT_ROBOT,
    ):
        EzPickle.__init__(
            self, object, depth_noise, render_mode, camera_jitter, object_mass, settle_seconds,
            randomize, objects, robot,
        )  # fmt: skip
        if object is not None and objects is not None:
            raise ValueError("give object= or objects=, not both")
        if objects is not None:
            choices = tuple(resolve_objects(objects))
        else:
            object = "random" if object is None else object  # noqa: A001
            if isinstance(object, os.PathLike):
                object = os.fspath(object)  # noqa: A001
            if not isinstance(object, str) or not object.strip():
                raise ValueError(f"object must be a name or a mesh path, got {object!r}")
            choices = PAPER_OBJECTS if object == "random" else (object,)
        settle_seconds = _number("settle_seconds", settle_seconds, minimum=0.0)
        super().__init__(
            SingleObjectTask(choices, settle_seconds=settle_seconds), depth_noise=depth_noise,
            render_mode=render_mode, camera_jitter=camera_jitter, randomize=randomize,
            object_mass=object_mass, robot=robot)
        self.settle_seconds = settle_seconds
        # Load (and so validate) a single requested object now: a bad name or file fails here.
        if len(choices) == 1:
            self.model_of(choices[0])


def _number(name: str, value, minimum: float, inclusive: bool = True) -> float:
    """``value`` as a finite float above ``minimum``, or a ValueError naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name} must be a number, got {value!r}")
    value = float(value)
    if not np.isfinite(value) or value < minimum or (value == minimum and not inclusive):
        bound = ">=" if inclusive else ">"
        raise ValueError(f"{name} must be a finite number {bound} {minimum:g}, got {value!r}")
    return value
