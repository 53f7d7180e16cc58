"""The plug-in interface every grasp-search agent implements."""

from __future__ import annotations

import abc
from dataclasses import dataclass, field

import numpy as np

from agents.search.warm_up import warm_up_search
from grasp_env.hand import HandGeometry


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

    Agents see the observation dict (``rgb``, ``depth``, ``intrinsics``) and the hand they
    grasp with (:meth:`set_hand`: the runners hand them the env's, ``info["hand"]``).

    Attributes:
        hand: The hand the agent grasps with (a :class:`grasp_env.hand.HandGeometry`), or
            None before one is given: the agent then plans for the reference hand (the
            default robot's). Plug-ins read it here.
    """

    name: str = "agent"
    hand: HandGeometry | None = None

    def set_hand(self, hand) -> None:
        """Grasp with ``hand`` from now on: a :class:`~grasp_env.hand.HandGeometry`, its
        plain numbers (``info["hand"]`` of the env's reset and step), or None (the
        reference hand). Runners call it after every ``env.reset``; agents whose search
        follows the hand (its openings, its clearance) override it and call this one.

        Raises:
            ValueError: ``hand`` is neither.
        """
        self.hand = None if hand is None else HandGeometry.from_dict(hand)

    @abc.abstractmethod
    def search(self, obs: dict) -> SearchResult:
        """Search the observation for the best grasp rectangle."""

    def act(self, obs: dict) -> np.ndarray:
        """Gymnasium-style action: the rectangle of :meth:`search`."""
        return self.search(obs).rectangle

    def load(self) -> None:
        """Load what searching needs (evaluator weights, compiled kernels) now.

        Benchmarks call it before the clock starts, so that no timed search pays for
        loading; a search without it loads lazily. The default runs one search of a small
        synthetic scene (:func:`agents.search.warm_up.warm_up_search`, once per class and
        process), so that whatever the search compiles or allocates on first use (numba
        kernels, torch's first call) is paid here; an agent that draws random numbers
        restarts them in :meth:`reset`, which benchmarks call before every episode.
        """
        warm_up_search(self)

    def dependencies(self) -> list:
        """Files and folders this agent's answers depend on beyond its source code (weights,
        a configuration, a lookup table), as paths.

        Benchmarks hash them (a folder: every file in it) with the agent's sources, so a
        resumed run refuses results made with other contents. They already hash the files
        its spec's arguments name, the files beside its modules and the modules it imports
        (:func:`benchmarks.fingerprint.agent_inputs`); declare here what they cannot see: a
        file in a folder of its own, or one whose name the agent computes. The default
        declares nothing.
        """
        return []

    def reset(self, seed: int | None = None) -> None:
        """Start a new episode (call it beside ``env.reset``); deterministic agents ignore it.

        An agent that draws random numbers restarts its generator from ``seed`` (mixed with
        its own construction seed), so each episode gets its own reproducible draws whatever
        ran before. ``None`` keeps the current generator.
        """
        del seed  # nothing to restart here


# Depth beyond this many metres is no reading a grasping camera gives: it is in other units
# or a corrupt pixel.
MAX_DEPTH_M = 10.0
# The typical (median) reading of a camera looking at a table it can grasp on: the Kinect v1
# reads 0.4-4 m; nearer than 5 cm no depth camera focuses. Outside, the units are not metres
# (decimetres put a table at 1 m at "10 m").
TYPICAL_DEPTH_RANGE_M = (0.05, 4.0)
# A camera's horizontal field of view, degrees: from a long lens to a wide-angle one (the
# Kinect v1 has 57). Intrinsics outside it belong to another image size or are no camera.
FIELD_OF_VIEW_DEG = (10.0, 150.0)
# The principal point lies within this fraction of the image size of the image centre.
MAX_PRINCIPAL_OFFSET = 0.2
# Unit checks look at every this-many-th pixel in each direction (cheap: a few thousand).
_SAMPLE_STRIDE = 8


def check_intrinsics(intrinsics: np.ndarray, rows: int, cols: int) -> None:
    """Refuse a pinhole matrix that is no camera of an ``rows x cols`` image.

    The matrix must be upper triangular with ``[0, 0, 1]`` as its last row (a transposed one
    is not), have square-ish pixels (``fx / fy`` in [0.5, 2]), a horizontal field of view in
    :data:`FIELD_OF_VIEW_DEG` and its principal point within :data:`MAX_PRINCIPAL_OFFSET` of
    the image centre: intrinsics of a full-size frame given with a half-size one fail here.
    """
    k = intrinsics
    what = f"observation 'intrinsics' do not fit the {rows} x {cols} frame"
    if not np.allclose(k[2], [0.0, 0.0, 1.0]) or k[1, 0] != 0 or k[0, 0] <= 0 or k[1, 1] <= 0:
        raise ValueError(f"{what}: a pinhole matrix is [[fx, s, cx], [0, fy, cy], [0, 0, 1]] "
                         f"with fx, fy > 0, got {k.tolist()} (transposed?)")
    fx, fy, cx, cy = k[0, 0], k[1, 1], k[0, 2], k[1, 2]
    if not 0.5 <= fx / fy <= 2.0 or abs(k[0, 1]) > 0.1 * fx:
        raise ValueError(f"{what}: fx / fy = {fx / fy:.3g} and skew {k[0, 1]:.3g} are no real "
                         "camera's (want fx / fy in [0.5, 2], |skew| <= 0.1 fx)")
    fov = float(np.degrees(2 * np.arctan2(cols / 2, fx)))
    low, high = FIELD_OF_VIEW_DEG
    if not low <= fov <= high:
        raise ValueError(f"{what}: fx = {fx:.4g} px gives a {fov:.3g} degree horizontal field "
                         f"of view, outside [{low:g}, {high:g}] (intrinsics of another image "
                         "size, or a focal length in other units?)")
    off_x, off_y = abs(cx - (cols - 1) / 2) / cols, abs(cy - (rows - 1) / 2) / rows
    if max(off_x, off_y) > MAX_PRINCIPAL_OFFSET:
        raise ValueError(f"{what}: the principal point ({cx:.4g}, {cy:.4g}) lies "
                         f"{max(off_x, off_y):.0%} of the image size from its centre (at most "
                         f"{MAX_PRINCIPAL_OFFSET:.0%}): intrinsics of another image size?")


def validate_observation(obs) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Check an observation and return ``(rgb uint8, depth float32, intrinsics float64)``.

    Depth is planar metres (0, or non-finite, where the sensor has no reading), RGB is
    uint8. The frame is checked as a whole: integer depth (millimetres, usually), negative
    pixels, pixels beyond :data:`MAX_DEPTH_M`, a typical reading outside
    :data:`TYPICAL_DEPTH_RANGE_M` (other units) and intrinsics that are no camera of this
    image size (:func:`check_intrinsics`) are refused, with the conversion to make where
    there is one; so is float RGB.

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
    check_intrinsics(intrinsics, *rgb.shape[:2])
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
    with np.errstate(invalid="ignore"):
        negative = int(np.count_nonzero(depth < 0))
        too_far = int(np.count_nonzero(np.isfinite(depth) & (depth > MAX_DEPTH_M)))
    if negative:
        raise ValueError(f"observation 'depth' has {negative} negative pixel(s) "
                         f"({negative / depth.size:.2%}): it must be metres along the optical "
                         "axis (positive), 0 where there is no reading")
    if too_far:
        raise ValueError(
            f"observation 'depth' has {too_far} pixel(s) ({too_far / depth.size:.2%}) beyond "
            f"{MAX_DEPTH_M:g} m (up to {np.nanmax(depth):.4g}): no grasping camera reads "
            "that far; set pixels without a reading to 0, or pass depth / 1000.0 if it is "
            "millimetres")
    sample = depth[::_SAMPLE_STRIDE, ::_SAMPLE_STRIDE]
    readings = sample[np.isfinite(sample) & (sample > 0)]
    low, high = TYPICAL_DEPTH_RANGE_M
    if readings.size and not low <= np.median(readings) <= high:
        raise ValueError(
            f"observation 'depth' reads {np.median(readings):.4g} typically, outside "
            f"[{low:g}, {high:g}] m, where a camera sees a table it grasps on: it is not "
            "metres (decimetres? pass depth / 10; centimetres? depth / 100)")
    return rgb, depth, intrinsics
