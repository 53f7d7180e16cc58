"""The robot seam: what a robot gives the env, and the hand's grasp rule in one place.

A robot is one module under :mod:`grasp_env.robots` (copy :mod:`grasp_env.robots.template`)
providing a :class:`Robot`:

- its MJCF (:attr:`Robot.mjcf`), attached to the table scene by
  :func:`grasp_env.scene.build_scene` under the prefix ``"<name>/"`` (so every part of it is
  named ``"<name>/<part>"``; :meth:`Robot.part` spells it);
- its hand's geometry (:attr:`Robot.hand`, a :class:`HandGeometry`): the one home of the
  pad and palm footprints, the opening rule, the grasp-height rule and the footprint's
  reach, read by :func:`grasp_env.geometry.grasp_pose.rectangle_to_pose`, the grasp hints
  (:mod:`grasp_env.objects.grasp_hints`), the reference rectangles of the tasks and the
  finger-clearance check of the search agents (``agents.search.clearance``);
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
from dataclasses import dataclass, fields
from pathlib import Path
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

if TYPE_CHECKING:
    import mujoco

    from grasp_env.execution import ExecutionResult
    from grasp_env.geometry.grasp_pose import GraspPose
    from grasp_env.scene import Scene
    from grasp_env.tasks.base import Failure

# The grasp rule's default numbers (the gantry gripper's; a hand may set its own).
GRASP_DEPTH = 0.02  # pad centres go this far below the surface the jaws close around ...
PAD_FLOOR_CLEARANCE = 0.002  # ... but the pad bottoms stay this far above the table
OPENING_MARGIN = 0.01  # the jaws open this much wider than the grasp asks


@dataclass(frozen=True)
class HandGeometry:
    """A parallel-jaw hand's sizes (metres) and its grasp rule.

    The hand's frame is its tool centre point (TCP): the point midway between the pad
    centres, z up, the jaws closing along x.

    Attributes:
        max_opening: Distance between the pads' inner faces when fully open.
        pad_thickness: Pad extent along the closing direction.
        pad_length: Pad extent across the closing direction (the rectangle's ``height``).
        pad_height: Pad extent along the vertical.
        palm_height: Height of the palm's centre above the TCP (the palm collides, so a
            grasp that lowers it onto the object is blocked).
        palm_half_size: The palm box's half sizes: along the closing direction, across it,
            vertical.
        grasp_depth: The pad centres go this far below the surface the jaws close around ...
        pad_floor_clearance: ... but the pad bottoms stay this far above the table.
        opening_margin: The jaws open this much wider than the grasp asks.
    """

    max_opening: float
    pad_thickness: float
    pad_length: float
    pad_height: float
    palm_height: float
    palm_half_size: tuple[float, float, float]
    grasp_depth: float = GRASP_DEPTH
    pad_floor_clearance: float = PAD_FLOOR_CLEARANCE
    opening_margin: float = OPENING_MARGIN

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            values = value if isinstance(value, tuple) else (value,)
            if f.name == "palm_half_size" and len(values) != 3:
                raise ValueError(f"HandGeometry.palm_half_size must be 3 numbers, got {value!r}")
            for v in values:
                if isinstance(v, bool) or not isinstance(v, int | float) or not np.isfinite(v) \
                        or v < 0:
                    raise ValueError(f"HandGeometry.{f.name} must be finite numbers >= 0 "
                                     f"metres, got {value!r}")
        if self.max_opening <= 0 or self.pad_length <= 0 or self.pad_height <= 0:
            raise ValueError("HandGeometry: max_opening, pad_length and pad_height must be > 0")

    @property
    def jaw_clearance(self) -> float:
        """Distance from the TCP to each open pad's inner face."""
        return self.max_opening / 2

    @property
    def pad_floor(self) -> float:
        """Lowest height of the pad centres above the table."""
        return self.pad_height / 2 + self.pad_floor_clearance

    @property
    def footprint_reach(self) -> float:
        """How far (metres, on the table) the open hand's footprint (pads and palm)
        reaches from the grasp centre."""
        return float(max(np.hypot(self.max_opening / 2 + self.pad_thickness,
                                  self.pad_length / 2),
                         np.hypot(*self.palm_half_size[:2])))

    def half_opening(self, opening):
        """How far each open pad's inner face stands from the TCP when the jaws open for a
        grasp of ``opening`` (metres): :attr:`opening_margin` wider, at most fully open."""
        return np.minimum(0.5 * (np.asarray(opening) + self.opening_margin), self.max_opening / 2)

    def grasp_height(self, surface_z, table_z: float = 0.0):
        """Height of the pad centres (the TCP) for a grasp whose jaws close around
        ``surface_z`` (a number or an array of them)."""
        return np.maximum(np.asarray(surface_z) - self.grasp_depth, table_z + self.pad_floor)


@runtime_checkable
class Motion(Protocol):
    """A robot's motion on one compiled scene (:meth:`Robot.motion`).

    Every method that simulates raises :class:`grasp_env.execution.SimulationUnstable`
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
