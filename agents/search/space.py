"""The grasp search space shared by all grid agents.

A candidate is an integer index ``(ix, iy, ia, isz)``: its centre is
``(x0 + ix * step, y0 + iy * step)`` in full-image pixels (``x0, y0`` = the search
area's corner), its angle ``angles[ia]`` and its size ``sizes[isz]``. A coarser
grid uses every ``stride``-th index, so the grids of a pyramid are nested: the
top layer's centres are a subset of the middle layer's, which are a subset of
the full-resolution grid (the global search's).
"""

from __future__ import annotations

import numbers
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from agents.search.area import SearchArea
from agents.stages import timed
from grasp_env.geometry.rectangles import wrap_angle

# (width, height) in full-resolution pixels. From 0.8 m (fx = 525) 64 px is 9.8 cm, just
# inside the gripper's 10 cm opening at table level; 28 px is the 4 cm pad length.
DEFAULT_SIZES = ((36.0, 28.0), (50.0, 28.0), (64.0, 28.0))
# The camera the paper's sizes are in pixels of: a focal length (px) and the table's distance
# (m, the camera's height above it). Other frames scale them by their pixels per metre.
REFERENCE_FOCAL = 525.0
REFERENCE_TABLE_DISTANCE = 0.8
# A frame's scale is rounded to this many steps per doubling (2^(1/4) = 19% apart): the
# camera's jitter (a few cm of height) keeps the paper's pixel sizes exactly, and scales
# of 0.5 and 2 are met exactly.
SCALE_STEPS_PER_OCTAVE = 4


def frame_scale(focal: float, table_distance: float) -> float:
    """A frame's pixels per metre at the table over the reference camera's
    (:data:`REFERENCE_FOCAL` px at :data:`REFERENCE_TABLE_DISTANCE` m), rounded to
    :data:`SCALE_STEPS_PER_OCTAVE` steps per doubling."""
    raw = (focal / table_distance) / (REFERENCE_FOCAL / REFERENCE_TABLE_DISTANCE)
    steps = np.round(np.log2(raw) * SCALE_STEPS_PER_OCTAVE)
    return float(2.0 ** (steps / SCALE_STEPS_PER_OCTAVE))


def hand_sizes(sizes, hand, reference, scale: float, widest: float) -> tuple:
    """``sizes`` (pixels for ``reference``, a hand, at the reference camera) for ``hand`` on
    a frame of ``scale`` (:func:`frame_scale`): widths by the ratio of the hands' openings,
    heights by that of their pad lengths, both by ``scale``; widths at most ``widest``
    pixels (the hand's full opening at the table), so none is too wide. The same tuple
    when nothing changes."""
    opening = hand.max_opening / reference.max_opening * scale
    jaw = hand.pad_length / reference.pad_length * scale
    if opening == 1.0 and jaw == 1.0 and max(w for w, _ in sizes) <= widest:
        return tuple(sizes)
    out = []
    for width, height in sizes:
        size = (float(min(width * opening, widest)), float(height * jaw))
        if size not in out:  # clipping may fold two widths into one
            out.append(size)
    return tuple(out)


# Finer angle steps than this are below what a 24 x 24 patch resolves, and multiply the grid
# past any memory (alpha=1e-6 asked for 1.8e8 angles); more sizes than this, likewise.
MIN_ALPHA_DEG = 0.5
MAX_SIZES = 64


@dataclass(frozen=True)
class SearchSpace:
    """Grid of candidate rectangles.

    Attributes:
        step: Centre spacing ``k`` in pixels of the finest searched layer (>= 1).
        alpha: Angle step in degrees (> 0); angles are ``0, alpha, ... < 180``.
        sizes: ``(width, height)`` pairs in full-resolution pixels.
    """

    step: int = 4
    alpha: float = 15.0
    sizes: tuple = DEFAULT_SIZES
    _size_array: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        if (not isinstance(self.step, numbers.Real) or isinstance(self.step, bool)
                or not np.isfinite(self.step) or int(self.step) != self.step or self.step < 1):
            raise ValueError(f"centre step k must be an integer >= 1 pixel, got {self.step!r}")
        if (not isinstance(self.alpha, numbers.Real) or isinstance(self.alpha, bool)
                or not np.isfinite(self.alpha) or not MIN_ALPHA_DEG <= self.alpha <= 180):
            raise ValueError(f"angle step alpha must be in [{MIN_ALPHA_DEG:g}, 180] degrees, got "
                             f"{self.alpha!r}")
        try:
            sizes = np.asarray(self.sizes, dtype=np.float64)
        except (TypeError, ValueError):
            sizes = np.empty(0)
        if sizes.ndim != 2 or sizes.shape[1] != 2 or not 1 <= len(sizes) <= MAX_SIZES:
            raise ValueError(f"sizes must be a list of 1-{MAX_SIZES} (width, height) pairs, got "
                             f"{self.sizes!r}")
        if not np.all(np.isfinite(sizes)) or np.any(sizes <= 0):
            raise ValueError(f"sizes must be positive, got {self.sizes}")
        object.__setattr__(self, "step", int(self.step))
        object.__setattr__(self, "_size_array", sizes)

    @property
    def angles(self) -> np.ndarray:
        """Candidate closing angles (radians), wrapped into ``[-pi/2, pi/2)``."""
        return wrap_angle(np.deg2rad(np.arange(0.0, 180.0, self.alpha)))

    @property
    def size_array(self) -> np.ndarray:
        """``(S, 2)`` float64 widths and heights."""
        return self._size_array

    @property
    def reach(self) -> int:
        """Largest half-diagonal of a candidate (pixels): how far a patch reaches."""
        return int(np.ceil(np.hypot(*self._size_array.T).max() / 2))


class Grid:
    """The search space laid over one search area.

    Args:
        space: The candidate grid definition.
        area: Search area, full-image pixels.
        coarsest_stride: Stride of the coarsest grid that will be used (``2^(L-1)`` for
            an ``L``-layer pyramid); its spacing must fit inside the area.
        reachable: Optional ``reachable(rectangles (N, 5) full-image pixels) -> (N,) bool``
            (e.g. :class:`~agents.search.clearance.ClearanceView`): :meth:`full` and
            :meth:`window` then give only the candidates it passes, so every agent
            searching this grid skips the grasps the gripper cannot reach.

    Raises:
        ValueError: the coarsest centre step is larger than the search area.
    """

    def __init__(self, space: SearchSpace, area: SearchArea, coarsest_stride: int = 1,
                 reachable: Callable[[np.ndarray], np.ndarray] | None = None):
        spacing = space.step * coarsest_stride
        if spacing > area.width or spacing > area.height:
            raise ValueError(
                f"centre step {spacing} px (k={space.step} x stride {coarsest_stride}) is larger "
                f"than the {area.width} x {area.height} px search area"
            )
        self.space = space
        self.area = area
        self.nx = (area.width - 1) // space.step + 1
        self.ny = (area.height - 1) // space.step + 1
        self.n_angles = len(space.angles)
        self.n_sizes = len(space.size_array)
        self.reachable = reachable

    def _reachable(self, idx: np.ndarray) -> np.ndarray:
        """The rows of ``idx`` that :attr:`reachable` passes (all without one)."""
        if self.reachable is None or len(idx) == 0:
            return idx
        passed = timed("clearance", self.reachable, self.rectangles(idx))
        return idx[np.asarray(passed, dtype=bool)]

    def count(self, stride: int = 1) -> int:
        """How many candidates :meth:`full` considers with this stride (before the
        reachability check), computed without building them."""
        return (len(_covering(self.nx, stride)) * len(_covering(self.ny, stride))
                * self.n_angles * self.n_sizes)

    def full(self, stride: int = 1) -> np.ndarray:
        """Every (reachable) candidate of the grid with centre stride ``stride``, ``(N, 4)``
        int indices.

        With ``stride > 1`` the fewest centres are used whose cells (``+- stride / 2``)
        cover every full-resolution grid centre, centred in the area.
        """
        return timed("candidates", self._full, stride)

    def _full(self, stride: int) -> np.ndarray:
        xs = _covering(self.nx, stride)
        ys = _covering(self.ny, stride)
        return self._reachable(
            _product(xs, ys, np.arange(self.n_angles), np.arange(self.n_sizes)))

    def window(self, seeds: np.ndarray, stride: int, radius: int,
               angle_window: int | None, size_window: int | None) -> np.ndarray:
        """(Reachable) candidates around ``seeds`` (``(M, 4)``): centres
        ``seed +- radius * stride``.

        ``angle_window`` / ``size_window`` = how many neighbouring angles (cyclic) /
        sizes on each side; None = all of them. Duplicates are removed.
        """
        return timed("candidates", self._window, seeds, stride, radius, angle_window,
                     size_window)

    def _window(self, seeds, stride, radius, angle_window, size_window) -> np.ndarray:
        offsets = np.arange(-radius, radius + 1) * stride
        da = _neighbours(angle_window, self.n_angles)
        ds = _neighbours(size_window, self.n_sizes)
        combo = _product(offsets, offsets, da, ds)  # (C, 4)
        seeds = np.array(seeds, dtype=np.int64).reshape(-1, 1, 4)
        # For "all" angles or sizes, combo holds absolute indices: drop the seed's own.
        if angle_window is None:
            seeds[..., 2] = 0
        if size_window is None:
            seeds[..., 3] = 0
        idx = (seeds + combo[None]).reshape(-1, 4)
        idx[:, 2] %= self.n_angles
        inside = (
            (idx[:, 0] >= 0) & (idx[:, 0] < self.nx) & (idx[:, 1] >= 0) & (idx[:, 1] < self.ny)
            & (idx[:, 3] >= 0) & (idx[:, 3] < self.n_sizes)
        )
        idx = idx[inside]
        # Rows sorted and deduplicated through one integer key (ix most significant), as
        # np.unique(axis=0) would give them, at a fraction of its cost.
        key = ((idx[:, 0] * self.ny + idx[:, 1]) * self.n_angles + idx[:, 2]) * self.n_sizes
        key = np.unique(key + idx[:, 3])
        key, size = np.divmod(key, self.n_sizes)
        key, angle = np.divmod(key, self.n_angles)
        x, y = np.divmod(key, self.ny)
        return self._reachable(np.stack([x, y, angle, size], axis=1))

    def rectangles(self, idx: np.ndarray) -> np.ndarray:
        """``(N, 5)`` float64 rectangles, full-image pixels, of candidate indices."""
        idx = np.asarray(idx, dtype=np.int64).reshape(-1, 4)
        out = np.empty((len(idx), 5))
        out[:, 0] = self.area.x0 + idx[:, 0] * self.space.step
        out[:, 1] = self.area.y0 + idx[:, 1] * self.space.step
        out[:, 2] = self.space.angles[idx[:, 2]]
        out[:, 3:5] = self.space.size_array[idx[:, 3]]
        return out


def _covering(count: int, stride: int) -> np.ndarray:
    """Indices ``o + stride * i`` within ``0..count-1`` that leave no index farther than
    ``stride / 2`` from one of them (all indices for ``stride == 1``)."""
    if stride == 1:
        return np.arange(count)
    points = max(1, -(-(count - 1) // stride))
    start = ((count - 1) - stride * (points - 1)) // 2
    return start + stride * np.arange(points)


def _neighbours(window: int | None, count: int) -> np.ndarray:
    """Index offsets of a neighbourhood; for None, absolute indices of all entries."""
    if window is None:
        return np.arange(count)
    if int(window) != window or window < 0:
        raise ValueError(f"neighbour window must be an integer >= 0 or None, got {window!r}")
    return np.arange(-int(window), int(window) + 1)


def _product(*axes) -> np.ndarray:
    """Cartesian product of 1-D integer arrays, ``(N, len(axes))``, last axis fastest."""
    grids = np.meshgrid(*axes, indexing="ij")
    return np.stack([g.reshape(-1) for g in grids], axis=1).astype(np.int64)
