"""The plug-in interface every grasp-search agent implements."""

from __future__ import annotations

import abc
from dataclasses import dataclass, field

import numpy as np


@dataclass
class LayerTrace:
    """What one layer (or stage) of a search did.

    Attributes:
        name: Layer or stage name, e.g. ``"layer2"``, ``"global"``, ``"cascade-main"``.
        candidates: Number of rectangles scored in this layer.
        best_rectangle: Best rectangle of the layer, ``(5,)`` float32, full-image pixels.
        best_score: Its score.
        seconds: Wall time spent in the layer (candidate generation, features, scoring).
    """

    name: str
    candidates: int
    best_rectangle: np.ndarray
    best_score: float
    seconds: float


@dataclass
class SearchResult:
    """Outcome of one search.

    Attributes:
        rectangle: Chosen grasp ``[cx, cy, angle, width, height]``, ``(5,)`` float32,
            full-image pixels (see :mod:`grasp_env.geometry.rectangles`); all NaN when
            nothing was found (the env refuses it as an action).
        score: Score of the chosen rectangle (``nan`` when nothing was scored or found).
        evaluations: Number of rectangle evaluations over all layers and stages.
        seconds: Wall time of the whole search, from observation to answer.
        trace: One entry per layer or stage, in the order they ran.
        found: False when the observation shows nothing to grasp (no object above the
            table, or no candidate the gripper can come down to): the search answers
            quickly and the rectangle means nothing.
    """

    rectangle: np.ndarray
    score: float
    evaluations: int
    seconds: float
    trace: list[LayerTrace] = field(default_factory=list)
    found: bool = True

    @classmethod
    def nothing_found(cls, seconds: float, evaluations: int = 0) -> SearchResult:
        """The answer of a search that saw nothing to grasp."""
        return cls(np.full(5, np.nan, np.float32), float("nan"), evaluations, seconds, [],
                   found=False)


class SearchAgent(abc.ABC):
    """A grasp-search agent: observation in, one grasp rectangle out.

    Agents see only the observation dict (``rgb``, ``depth``, ``intrinsics``).
    """

    name: str = "agent"

    @abc.abstractmethod
    def search(self, obs: dict) -> SearchResult:
        """Search the observation for the best grasp rectangle."""

    def act(self, obs: dict) -> np.ndarray:
        """Gymnasium-style action: the rectangle of :meth:`search`."""
        return self.search(obs).rectangle

    def load(self) -> None:
        """Load what searching needs (evaluator weights, compiled kernels) now.

        Benchmarks call it before the clock starts, so that no timed search pays for
        loading; a search without it loads lazily. The default loads nothing.
        """
        return None

    def reset(self, seed: int | None = None) -> None:
        """Start a new episode (call it beside ``env.reset``); deterministic agents ignore it.

        An agent that draws random numbers restarts its generator from ``seed`` (mixed with
        its own construction seed), so each episode gets its own reproducible draws whatever
        ran before. ``None`` keeps the current generator.
        """
        del seed  # nothing to restart here


# Depth beyond this many metres is no reading a grasping camera gives: it is in other units.
MAX_DEPTH_M = 10.0
# Unit checks look at every this-many-th pixel in each direction (cheap: a few thousand).
_SAMPLE_STRIDE = 8


def validate_observation(obs) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Check an observation and return ``(rgb uint8, depth float32, intrinsics float64)``.

    Depth is planar metres (0, or non-finite, where the sensor has no reading), RGB is
    uint8. Integer depth, or depth whose typical value is beyond :data:`MAX_DEPTH_M`, is
    taken for millimetres and refused with the conversion to make; so are float RGB (its
    conversion is named too) and depth that is mostly negative.

    Raises:
        ValueError: a key is missing, the arrays do not fit together, or their units are
            not the ones above.
    """
    if not isinstance(obs, dict):
        raise ValueError(f"observation must be a dict, got {type(obs).__name__}")
    missing = [key for key in ("rgb", "depth", "intrinsics") if key not in obs]
    if missing:
        raise ValueError(f"observation lacks key(s) {missing}")
    rgb = np.asarray(obs["rgb"])
    raw_depth = np.asarray(obs["depth"])
    intrinsics = np.asarray(obs["intrinsics"], dtype=np.float64)
    if rgb.ndim != 3 or rgb.shape[2] != 3:
        raise ValueError(f"observation 'rgb' must be (H, W, 3), got {rgb.shape}")
    if raw_depth.shape != rgb.shape[:2]:
        raise ValueError(
            f"observation 'depth' shape {raw_depth.shape} != rgb shape {rgb.shape[:2]}")
    if intrinsics.shape != (3, 3) or not np.all(np.isfinite(intrinsics)):
        raise ValueError(f"observation 'intrinsics' must be a finite (3, 3) matrix, got "
                         f"shape {intrinsics.shape}")
    if intrinsics[0, 0] <= 0 or intrinsics[1, 1] <= 0:
        raise ValueError("observation 'intrinsics' must have positive focal lengths fx, fy")
    if rgb.dtype != np.uint8:
        hint = ""
        if rgb.dtype.kind == "f" and rgb.size and np.nanmax(rgb[::_SAMPLE_STRIDE]) <= 1.0:
            hint = "; it looks like floats in [0, 1]: pass (rgb * 255).round().astype(np.uint8)"
        raise ValueError(f"observation 'rgb' must be uint8 (0-255), got {rgb.dtype}{hint}")
    if raw_depth.dtype.kind != "f":
        raise ValueError(
            f"observation 'depth' must be floating metres, got {raw_depth.dtype}; integer "
            "depth is usually millimetres (as most sensors and datasets store it): pass "
            "depth / 1000.0")
    depth = raw_depth.astype(np.float32, copy=False)
    sample = depth[::_SAMPLE_STRIDE, ::_SAMPLE_STRIDE]
    with np.errstate(invalid="ignore"):
        if np.mean(sample < 0) > 0.5:
            raise ValueError("observation 'depth' is mostly negative: it must be metres along "
                             "the optical axis (positive), 0 where there is no reading")
        readings = sample[np.isfinite(sample) & (sample > 0)]
    if readings.size and np.median(readings) > MAX_DEPTH_M:
        raise ValueError(
            f"observation 'depth' reads {np.median(readings):.4g} typically, beyond "
            f"{MAX_DEPTH_M:g} m: it looks like millimetres; pass depth / 1000.0")
    return rgb, depth, intrinsics
