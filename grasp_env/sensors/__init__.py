"""Depth models: what the simulated sensor does to the clean rendered depth.

A depth model is any object with ``max_range_m`` (its farthest reading, which bounds the
observation space) and ``apply(depth, intrinsics, rng) -> depth``, which turns the clean
metric planar depth that MuJoCo renders into what the sensor reports (0 = no reading),
drawing every random number from ``rng``. The env checks every answer against its
observation space (:func:`checked_depth`: the camera's shape, float metres in
``[0, max_range_m]``) and names the model when one is off. The env picks one by name
(``gym.make(..., depth_noise=NAME)``):

* ``"kinect"``: :class:`~grasp_env.sensors.kinect.KinectNoise`, structured-light Kinect v1
  artefacts (the default);
* ``"none"``: :class:`CleanDepth`, the rendered depth within the Kinect's range.

Add your own with :func:`register_depth_model`::

    from grasp_env.sensors import register_depth_model
    register_depth_model("my_sensor", MySensorModel)      # a class or factory, no arguments
    env = gym.make("PyramidGrasp-v0", depth_noise="my_sensor")

Rendering the frame that a depth model is applied to lives beside them:
:mod:`grasp_env.sensors.rendering` (the Kinect's renderer, its camera jitter, the sensed
frame) and :mod:`grasp_env.sensors.rgbd` (colours and depth from one render).

Worker processes (``--workers`` in the benchmark and the dataset command) start fresh, so
a model registered in a script is known there only if the module that registers it is
imported by the agents or objects they load; register it in your package's import.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from grasp_env.sensors.kinect import KinectNoise

__all__ = [
    "CleanDepth",
    "checked_depth",
    "DepthModel",
    "KinectNoise",
    "available_depth_models",
    "make_depth_model",
    "register_depth_model",
]


@runtime_checkable
class DepthModel(Protocol):
    """What the env asks of a depth model."""

    max_range_m: float

    def apply(
        self, depth: np.ndarray, intrinsics: np.ndarray, rng: np.random.Generator
    ) -> np.ndarray: ...


@dataclass(frozen=True)
class CleanDepth:
    """The rendered depth as it is, with a sensor's range: farther or empty pixels read 0."""

    max_range_m: float = KinectNoise.max_range_m

    def apply(self, depth: np.ndarray, intrinsics: np.ndarray, rng: np.random.Generator):
        del intrinsics, rng  # a perfect sensor needs neither
        # MuJoCo's empty pixels read about zfar * extent: no reading.
        depth[~np.isfinite(depth) | (depth > self.max_range_m)] = 0.0
        return depth


_REGISTRY: dict[str, Callable[[], DepthModel]] = {"kinect": KinectNoise, "none": CleanDepth}


def register_depth_model(
    name: str, factory: Callable[[], DepthModel], *, overwrite: bool = False
) -> None:
    """Make ``depth_noise=name`` build ``factory()``; a taken name needs ``overwrite=True``."""
    if not isinstance(name, str) or not name:
        raise ValueError(f"a depth model's name must be a non-empty string, got {name!r}")
    if not callable(factory):
        raise ValueError(f"depth model {name!r}: factory must be callable, got {factory!r}")
    if name in _REGISTRY and not overwrite:
        raise ValueError(f"depth model {name!r} is already registered (pass overwrite=True)")
    _REGISTRY[name] = factory


def available_depth_models() -> list[str]:
    """Names :func:`make_depth_model` accepts."""
    return sorted(_REGISTRY)


def make_depth_model(name: str) -> DepthModel:
    """Build the registered depth model ``name``; raises ValueError naming the choices."""
    if name not in _REGISTRY:
        raise ValueError(
            f"depth_noise must be one of {available_depth_models()}, got {name!r}"
        )
    model = _REGISTRY[name]()
    if not isinstance(model, DepthModel):
        raise ValueError(
            f"depth model {name!r} built {model!r}, which lacks max_range_m or apply()"
        )
    max_range = getattr(model, "max_range_m", None)
    if (not isinstance(max_range, int | float | np.floating | np.integer)
            or isinstance(max_range, bool) or not np.isfinite(max_range) or max_range <= 0):
        raise ValueError(f"depth model {name!r}: max_range_m must be a finite number of metres "
                         f"> 0 (it bounds the observation space), got {max_range!r}")
    return model


def checked_depth(name: str, model: DepthModel, depth, shape: tuple[int, int]) -> np.ndarray:
    """What depth model ``name`` answered, as the observation space holds it (``shape``
    float32 metres in ``[0, max_range_m]``, 0 = no reading), or a one-line ValueError
    naming the model and what is wrong (a user's model must not feed agents another
    shape, unit or range)."""
    what = f"depth model {name!r} ({type(model).__name__}).apply"
    if not isinstance(depth, np.ndarray):
        raise ValueError(f"{what} returned {type(depth).__name__}, not a {shape} array")
    if depth.shape != tuple(shape):
        raise ValueError(f"{what} returned shape {depth.shape}; the camera's is {tuple(shape)}")
    if depth.dtype.kind != "f":
        raise ValueError(f"{what} returned dtype {depth.dtype}; depth is float metres")
    depth = depth.astype(np.float32, copy=False)
    low, high = float(depth.min(initial=0.0)), float(depth.max(initial=0.0))
    if not (np.isfinite(low) and np.isfinite(high)):  # min/max carry any NaN or infinity
        raise ValueError(f"{what} returned non-finite depth (NaN or infinite); write 0 where "
                         "there is no reading")
    if low < 0.0 or high > model.max_range_m:
        raise ValueError(f"{what} returned depth in [{low:.3g}, {high:.3g}] m, outside [0, "
                         f"max_range_m={model.max_range_m:g}] (0 = no reading)")
    return depth
