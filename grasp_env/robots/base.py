"""The robot seam: what a robot gives the env.

A robot is one module under :mod:`grasp_env.robots` (copy :mod:`grasp_env.robots.template`)
providing a :class:`Robot`:

- its MJCF (:attr:`Robot.mjcf`), attached to the table scene by
  :func:`grasp_env.scene.build_scene` under the prefix ``"<name>/"`` (so every part of it is
  named ``"<name>/<part>"``; :meth:`Robot.part` spells it);
- its hand's geometry (:attr:`Robot.hand`, a :class:`grasp_env.hand.HandGeometry`, read
  from its model): the sizes the grasp rule of :mod:`grasp_env.hand` works with, passed
  down as data to the grasp pose, the grasp hints, the tasks' reference rectangles and the
  search agents (the env publishes it as ``env.unwrapped.hand`` and ``info["hand"]``);
- its motion (:meth:`Robot.motion`, a :class:`Motion` per compiled scene): what it refuses
  before any simulation and how it executes the grasp phases (approach, descend, close,
  lift, hold) and clears the way afterwards.

:func:`register_robot` adds one; the envs take ``robot="<name>"``. This module loads no
simulator, so the search agents can read a hand's geometry without MuJoCo.
"""

from __future__ import annotations

import abc
import functools
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

from grasp_env.hand import HandGeometry

if TYPE_CHECKING:
    import mujoco

    from grasp_env.geometry.grasp_pose import GraspPose
    from grasp_env.robots.motion import ExecutionResult
    from grasp_env.scene import Scene
    from grasp_env.tasks.base import Failure

@runtime_checkable
class Motion(Protocol):
    """A robot's motion on one compiled scene (:meth:`Robot.motion`).

    Every method that simulates raises :class:`grasp_env.robots.motion.SimulationUnstable`
    when MuJoCo warns or the state turns non-finite.

    Attributes:
        timestep: The scene's physics step (seconds): ``sim_steps * timestep`` is the
            simulated time a motion took.
    """

    timestep: float

    def refusal(self, pose: GraspPose) -> Failure | None:
        """Why this robot cannot attempt ``pose`` at all (e.g. ``Failure.OUT_OF_REACH``,
        ``Failure.UNREACHABLE``), decided before any simulation; None to go ahead. The
        hand's opening (``too_wide``) is checked by the env before this."""
        ...

    def run(self, data: mujoco.MjData, pose: GraspPose,
            settled_object_z: np.ndarray) -> ExecutionResult:
        """Execute the grasp phases on ``data`` for ``pose`` (:func:`rectangle_to_pose`
        with this robot's hand: ``pose.tcp`` and ``pose.half_opening`` are set) and
        measure what happened. ``settled_object_z`` holds each scene object's settled
        height (its lift is measured against it)."""
        ...

    def retreat(self, data: mujoco.MjData) -> int:
        """Open the hand and take the robot home (out of the camera's view), leaving the
        objects where that leaves them; returns the physics steps run."""
        ...


class Robot(abc.ABC):
    """A robot the envs can grasp with (see the module docstring).

    Subclasses set :attr:`name` and :attr:`mjcf` and implement :attr:`hand`,
    :meth:`home` and :meth:`motion`.

    Attributes:
        name: The ``robot=`` name; its parts are named ``"<name>/<part>"`` in the scene.
        mjcf: The robot's MJCF file. Its ``worldbody`` holds the robot, mounted in world
            coordinates (the table top is at z = 0.75 m, its centre at the origin); it may
            have defaults, tendons, equalities, contact exclusions and actuators, all
            attached with it. Angles in radians. The hand's pads are geoms
            ``"left_pad"`` and ``"right_pad"``, the TCP a site ``"tcp"``.
        pad_geoms: The pad geoms' names in :attr:`mjcf`.
        tcp_site: The TCP site's name in :attr:`mjcf`.
    """

    name: str = ""
    mjcf: Path = Path()
    pad_geoms: tuple[str, str] = ("left_pad", "right_pad")
    tcp_site: str = "tcp"

    @property
    @abc.abstractmethod
    def hand(self) -> HandGeometry:
        """The hand's geometry (read from :attr:`mjcf`, or given)."""

    @abc.abstractmethod
    def home(self) -> tuple[dict[str, float], dict[str, float]]:
        """The home pose, out of the camera's view with the hand open: ``(qpos, ctrl)``,
        each by joint (actuator) name of :attr:`mjcf`. The scene's ``"home"`` keyframe."""

    @abc.abstractmethod
    def motion(self, scene: Scene,
               frame_callback: Callable[[mujoco.MjData], None] | None = None,
               frame_every: int = 20) -> Motion:
        """The robot's :class:`Motion` on ``scene`` (compiled with this robot);
        ``frame_callback`` is called with the data every ``frame_every`` physics steps of
        a motion (video frames)."""

    def part(self, name: str) -> str:
        """The scene name of part ``name`` of :attr:`mjcf`."""
        return f"{self.name}/{name}"

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r})"


_REGISTRY: dict[str, Callable[[], Robot]] = {}


def register_robot(name: str, factory: Callable[[], Robot]) -> None:
    """Make ``robot=name`` build ``factory()`` (a :class:`Robot` whose ``name`` is
    ``name``). Re-registering a name replaces it."""
    if not isinstance(name, str) or not name.strip() or "/" in name:
        raise ValueError(f"a robot name must be a non-empty string without '/', got {name!r}")
    if not callable(factory):
        raise ValueError(f"register_robot({name!r}): factory must be callable, got {factory!r}")
    _REGISTRY[name] = factory
    make_robot.cache_clear()


def available_robots() -> tuple[str, ...]:
    """The registered robot names."""
    return tuple(_REGISTRY)


@functools.cache
def make_robot(name: str) -> Robot:
    """The robot registered as ``name`` (one instance per process and name)."""
    if name not in _REGISTRY:
        raise ValueError(f"robot must be one of {sorted(_REGISTRY)}, got {name!r}")
    robot = _REGISTRY[name]()
    if not isinstance(robot, Robot) or robot.name != name:
        raise ValueError(f"robot {name!r}: its factory must return a Robot named {name!r}, "
                         f"got {robot!r}")
    return robot
