"""What the grid-search agents (global, cascade, pyramid) share: config and set-up."""

from __future__ import annotations

import abc
import time
import warnings
from dataclasses import replace

import numpy as np

from agents.perception.patches import warm_up
from agents.search.area import AreaConfig, SearchArea, find_search_area
from agents.search.base import LayerTrace, SearchAgent, SearchResult, validate_observation
from agents.search.clearance import PARALLEL_MIN_RECTANGLES, FingerClearance
from agents.search.pyramid_image import ImageLayer, crop_layer
from agents.search.scoring import DefaultScorer
from agents.search.space import DEFAULT_SIZES, Grid, SearchSpace, frame_scale, hand_sizes
from agents.stages import timed
from grasp_env.hand_mjcf import reference_hand

# A first scan of more candidates than this takes minutes on a CPU: say so before it starts.
LARGE_SEARCH = 10**6

# Extra pixels around the farthest patch corner, so feature filters (normals:
# Gaussian sigma 1.5 px plus +-2 px differences) see real image at the patch
# border rather than the crop's edge.
PATCH_PAD = 8


def as_area(area) -> SearchArea | None:
    """A fixed search area from ``(x0, y0, x1, y1)`` (inclusive pixels) or a SearchArea."""
    if area is None or isinstance(area, SearchArea):
        return area
    values = np.asarray(area, dtype=np.float64).reshape(-1)
    if values.size != 4 or not np.all(np.isfinite(values)) or np.any(values != np.round(values)):
        raise ValueError(f"area must be integer (x0, y0, x1, y1), got {area!r}")
    x0, y0, x1, y1 = (int(v) for v in values)
    if x0 < 0 or y0 < 0 or x1 < x0 or y1 < y0:
        raise ValueError(f"area (x0, y0, x1, y1) must be non-empty and non-negative, got {area!r}")
    return SearchArea(x0, y0, x1, y1)


def resolve_area(fixed: SearchArea | None, config: AreaConfig, depth, intrinsics,
                 min_size: int = 1) -> SearchArea | None:
    """The fixed area (checked against the image), or the one found on the depth image; None
    when nothing stands above the table (nothing to grasp)."""
    rows, cols = depth.shape
    if fixed is not None:
        if fixed.x1 >= cols or fixed.y1 >= rows:
            raise ValueError(f"search area {fixed.bounds} exceeds the {cols} x {rows} image")
        return fixed
    area = timed("area fit", find_search_area, depth, intrinsics, config)
    return area.grown_to(min_size, depth.shape) if area.found else None


CALIBRATED = "calibrated"


def check_threshold(threshold):
    """A grid agent's ``threshold`` option checked: None, ``"calibrated"`` or a finite
    number (ValueError otherwise)."""
    if threshold is None or threshold == CALIBRATED:
        return threshold
    if isinstance(threshold, bool) or not isinstance(threshold, int | float | np.floating) \
            or not np.isfinite(threshold):
        raise ValueError(f"threshold must be None, 'calibrated' or a finite score, got "
                         f"{threshold!r}")
    return float(threshold)


_WARMED_CLEARANCES: set = set()


def _warm_clearance(clearance: FingerClearance) -> None:
    """Compile the clearance kernel (and start the workers a large batch splits over) on a
    small image, so that no timed search pays for it: once per rule and process (a benchmark
    builds its agents afresh for every scene; the kernels stay compiled)."""
    if clearance in _WARMED_CLEARANCES:
        return
    depth = np.full((64, 64), 0.8, np.float32)
    depth[28:36, 28:36] = 0.78  # something in the top view
    view = clearance.view(depth, np.array([[525.0, 0, 32], [0, 525.0, 32], [0, 0, 1]]),
                          np.array([0.0, 0.0, -1.0, 0.8]))
    for count in (1, PARALLEL_MIN_RECTANGLES):
        view(np.tile([32.0, 32.0, 0.0, 30.0, 20.0], (count, 1)))
    _WARMED_CLEARANCES.add(clearance)


class GridSearchAgent(SearchAgent):
    """Base of agents that score a grid of rectangles.

    Args:
        step: Centre step ``k`` in pixels (of the finest layer).
        alpha: Angle step in degrees.
        sizes: Rectangle ``(width, height)`` pairs, full-resolution pixels; None (the
            default): the paper's (:data:`~agents.search.space.DEFAULT_SIZES`) for the
            reference hand at the reference camera, following the agent's hand
            (:meth:`set_hand`) and each frame's scale (:meth:`space_for`).
        area: Fixed search area ``(x0, y0, x1, y1)``; None = find it on each depth image.
        area_config: Thresholds of the area finder.
        clearance: Skip the candidates whose open pads or palm would come down on
            something (:class:`~agents.search.clearance.FingerClearance`): True (the
            default) checks with the agent's hand (:meth:`set_hand`; the reference hand
            before one is given), a ``FingerClearance`` with its own, False (or None)
            scores every candidate (the paper's search).
        threshold: "Nothing graspable" below this score: a search whose best candidate
            scores less answers ``found=False`` (a NaN rectangle; ``score`` keeps the best
            one's). None (the default, the paper's search) never; ``"calibrated"`` the
            threshold calibrated on validation trials and stored in the (final-stage)
            evaluator's weight file (:func:`agents.learning.metrics.calibrate_threshold`); or
            a number, in the evaluator's score units.
    """

    name = "grid"

    def __init__(self, *, step: int = 4, alpha: float = 15.0, sizes=None, area=None,
                 area_config: AreaConfig | None = None,
                 clearance: FingerClearance | bool = True, threshold=None):
        # The paper's sizes follow the hand and the frame's scale; given sizes are pixels.
        self.sizes_follow_hand = sizes is None
        sizes = DEFAULT_SIZES if sizes is None else sizes
        self.space = SearchSpace(step, alpha, tuple(map(tuple, np.asarray(sizes).tolist())))
        self._spaces: dict = {}
        self.clearance_follows_hand = clearance is True
        if area_config is not None and not isinstance(area_config, AreaConfig):
            raise ValueError(f"area_config must be an AreaConfig, got {area_config!r}")
        self.area_config = area_config or AreaConfig()
        if clearance is True:
            clearance = FingerClearance()
        elif clearance is False or clearance is None:
            clearance = None
        elif not isinstance(clearance, FingerClearance):
            raise ValueError(f"clearance must be True, False or a FingerClearance, got "
                             f"{clearance!r}")
        self.clearance = clearance
        self.fixed_area = as_area(area)
        if self.fixed_area is not None:
            Grid(self.space, self.fixed_area, self.coarsest_stride)  # raises if k is too big
        self.threshold_option = check_threshold(threshold)
        self._threshold: float | None = None
        self._warned_large = False

    def set_hand(self, hand) -> None:
        """Grasp with ``hand`` (see :meth:`SearchAgent.set_hand`): the default clearance
        checks its footprints, the paper's sizes take its openings. The same hand again (a
        runner hands it over after every reset) keeps what was made for it."""
        before = self.hand
        super().set_hand(hand)
        if self.hand == before:
            return
        if self.clearance_follows_hand:
            self.clearance = FingerClearance(self.hand)
        self._spaces = {}

    def space_for(self, focal: float, table_distance: float) -> SearchSpace:
        """The search space on a frame of ``focal`` pixels whose table lies
        ``table_distance`` metres away: the paper's sizes for :attr:`hand` at the frame's
        scale (:func:`~agents.search.space.hand_sizes`) and the centre step at that scale
        (unchanged for the reference hand at the reference camera), or the sizes given."""
        if not self.sizes_follow_hand:
            return self.space
        scale = frame_scale(focal, table_distance)
        hand = self.hand or reference_hand()
        widest = hand.max_opening * focal / table_distance
        # The widest opening clips the sizes: it is in the key, or a frame's sizes would
        # depend on which frame filled the cache first (the cache is cleared at 64 spaces).
        key = (scale, self.hand, widest)
        if key not in self._spaces:
            if len(self._spaces) >= 64:
                self._spaces.clear()
            reference = reference_hand()
            # The centre step too: the same grid on the table at any resolution.
            self._spaces[key] = replace(
                self.space, step=max(1, int(round(self.space.step * scale))),
                sizes=hand_sizes(self.space.sizes, hand, reference, scale, widest))
        return self._spaces[key]

    def scorers(self) -> tuple:
        """The scorers this agent searches with (subclasses with more override it)."""
        return (self.scorer,)

    def load(self) -> None:
        """Compile the feature kernels, load the default evaluators,
        then run the warm-up search (see SearchAgent): every other kernel a search uses."""
        warm_up()
        if self.clearance is not None:
            _warm_clearance(self.clearance)  # reads the gripper's sizes too
        for scorer in self.scorers():
            if isinstance(scorer, DefaultScorer):
                scorer.load()
        _ = self.threshold  # a missing calibration fails here, before any timed search
        super().load()

    @property
    def threshold(self) -> float | None:
        """The "nothing graspable" score in effect (None: off); ``"calibrated"`` is read
        from the final-stage evaluator on first use.

        Raises:
            ValueError: ``threshold="calibrated"`` with an evaluator that has none.
        """
        if self.threshold_option != CALIBRATED:
            return self.threshold_option
        if self._threshold is None:
            scorer = self.scorers()[-1]
            value = getattr(scorer, "threshold", None)
            if value is None:
                raise ValueError(f"threshold='calibrated': the evaluator of {scorer!r} has no "
                                 "calibrated threshold (train it with python -m agents.train, "
                                 "or pass a number)")
            self._threshold = float(value)
        return self._threshold

    def search(self, obs: dict) -> SearchResult:
        start = time.perf_counter()
        threshold = self.threshold
        prepared = self.prepare(obs)
        if prepared is None:
            return SearchResult.nothing_found(time.perf_counter() - start)
        result = self.search_grid(*prepared, start)
        if threshold is not None and result.found and result.score < threshold:
            return replace(result, rectangle=np.full(5, np.nan, np.float32), found=False,
                           seconds=time.perf_counter() - start)
        return result

    @abc.abstractmethod
    def search_grid(self, grid: Grid, layer: ImageLayer, start: float) -> SearchResult:
        """The search proper, on ``prepare``'s grid and image; ``start`` is its clock."""

    @property
    def coarsest_stride(self) -> int:
        """Index stride of the coarsest grid this agent searches."""
        return 1

    def prepare(self, obs) -> tuple[Grid, ImageLayer] | None:
        """Search grid and the full-resolution patch image (area + patch reach) of ``obs``,
        or None when the observation shows nothing above the table."""
        rgb, depth, intrinsics = validate_observation(obs)
        area = resolve_area(self.fixed_area, self.area_config, depth, intrinsics,
                            self.space.step * self.coarsest_stride)
        if area is None:
            return None
        plane = area.plane
        if plane is None and (self.clearance is not None or self.sizes_follow_hand):
            # a fixed area: the table was never looked for
            plane = timed("area fit", find_search_area, depth, intrinsics,
                          self.area_config).plane
        space = self.space if plane is None else self.space_for(
            float(np.sqrt(intrinsics[0, 0] * intrinsics[1, 1])), float(plane[3]))
        if space.step != self.space.step:  # the area was grown for the unscaled grid
            area = area.grown_to(space.step * self.coarsest_stride, depth.shape)
        grid = Grid(space, area, self.coarsest_stride,
                    self.reachable(area, depth, intrinsics, space, plane))
        self._warn_if_large(grid)
        bounds = area.padded_bounds(space.reach + PATCH_PAD, depth.shape)
        return grid, timed("pyramid images", crop_layer, rgb, depth, intrinsics, bounds)

    def _warn_if_large(self, grid: Grid) -> None:
        """Warn (once per agent) when the first full scan of ``grid`` is over LARGE_SEARCH."""
        count = grid.count(self.coarsest_stride)
        if count <= LARGE_SEARCH or self._warned_large:
            return
        self._warned_large = True
        space = grid.space
        warnings.warn(
            f"{self.name}: {count:,} candidates to score on this frame ({grid.nx} x {grid.ny} "
            f"centres at k={space.step} px, {grid.n_angles} angles at alpha={space.alpha:g} "
            f"deg, {grid.n_sizes} sizes), over {LARGE_SEARCH:,}: this search takes minutes; a "
            "larger step or alpha makes it faster", stacklevel=4)

    def reachable(self, area: SearchArea, depth, intrinsics, space: SearchSpace, plane):
        """The clearance check on this depth image whose table is ``plane`` (None when off
        or no table is found)."""
        if self.clearance is None or plane is None:
            return None
        bounds = area.padded_bounds(space.reach, depth.shape)  # the rectangles' reach
        return timed("top view", self.clearance.view, depth, intrinsics, plane, bounds)


def layer_trace(name, grid: Grid, idx, scores, best: int, seconds: float) -> LayerTrace:
    """Trace entry of one scored batch whose winner is ``idx[best]``."""
    return LayerTrace(
        name=name,
        candidates=int(len(idx)),
        best_rectangle=grid.rectangles(idx[best : best + 1])[0].astype(np.float32),
        best_score=float(scores[best]),
        seconds=float(seconds),
    )


def top_indices(scores: np.ndarray, count: int) -> np.ndarray:
    """Indices of the ``count`` highest scores, best first (ties: lower index first)."""
    return np.argsort(-scores, kind="stable")[:count]
