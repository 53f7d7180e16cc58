"""Coarse-to-fine image-pyramid search (the paper's Algorithm 1)."""

from __future__ import annotations

import numbers
import time

import numpy as np

from agents.search.base import SearchResult
from agents.search.grid_agent import PATCH_PAD, GridSearchAgent, layer_trace, top_indices
from agents.search.pyramid_image import ImageLayer, build_pyramid
from agents.search.scoring import score_batch, scorer_for
from agents.stages import timed

# The top layer must keep every rectangle at least this many of its pixels across: a
# smaller one is a blur of one or two pixels that no evaluator can rank.
MIN_TOP_LAYER_PX = 2.0


def gamma(rectangles) -> np.ndarray:
    """The paper's inter-layer map: a layer-``j`` rectangle in layer ``j-1`` pixels.

    ``cv2.pyrDown`` centres layer-``j`` pixel ``i`` on layer-``j-1`` pixel ``2 i``,
    so centres and sizes double; the angle is unchanged.
    """
    r = np.array(rectangles, dtype=np.float64)
    r[..., [0, 1, 3, 4]] *= 2.0
    return r


def _check_window(name: str, value, allow_none: bool):
    if value is None and allow_none:
        return None
    if isinstance(value, bool) or value is None or int(value) != value or value < 0:
        extra = " or None" if allow_none else ""
        raise ValueError(f"pyramid {name} must be an integer >= 0{extra}, got {value!r}")
    return int(value)


def _window_patch(layer: ImageLayer, rectangles: np.ndarray, reach: int) -> ImageLayer:
    """The part of ``layer`` that candidates (full-image pixels) and their patches touch.

    Features of a refinement window then cost its size, not the whole search area's.
    """
    margin = (reach + PATCH_PAD) * 2.0**-layer.level
    centres = layer.from_image(rectangles)[:, :2]
    low = np.floor(centres.min(axis=0) - margin).astype(int)
    high = np.ceil(centres.max(axis=0) + margin).astype(int)
    return layer.crop(low[0], low[1], high[0], high[1])


class PyramidSearch(GridSearchAgent):
    """Image-pyramid search.

    The top layer ``L-1`` is searched over the whole search area with centre step
    ``k`` in its own pixels (``k 2^(L-1)`` full-resolution pixels), all angles and
    all sizes (scaled by ``2^-(L-1)``). Each lower layer ``j`` searches a window of
    ``+-window`` steps of ``k`` (its pixels) around the mapped (:func:`gamma`) best
    ``top_m`` rectangles of the layer above, with their neighbouring angles and sizes.
    Features at layer ``j`` come from layer ``j``'s image. The grids are nested, so
    the bottom layer searches the global search's grid.

    Args:
        layers: Pyramid layers ``L`` (>= 1; 1 = global search).
        window: Centre window half-width, in steps of ``k`` (>= 0).
        angle_window: Neighbouring angles (``+-angle_window * alpha``) refined below the
            top layer; None = all angles (Algorithm 1 loops over every beta per layer).
        size_window: Neighbouring sizes refined below the top layer; None = all.
        top_m: Rectangles carried from each layer to the next (>= 1).
        evaluator: An :class:`~agents.evaluators.Evaluator`, a shipped one's name
            ("paper", the default, "small", "cnn") or an evaluator weight file.
        **grid: :class:`~agents.search.grid_agent.GridSearchAgent` options.
    """

    def __init__(self, *, layers: int = 3, window: int = 1, angle_window: int | None = 1,
                 size_window: int | None = 0, top_m: int = 1, evaluator=None, **grid):
        for name, value in (("layers", layers), ("top_m", top_m)):
            if not isinstance(value, numbers.Integral) or isinstance(value, bool) or value < 1:
                raise ValueError(f"pyramid {name} must be an integer >= 1, got {value!r}")
        self.layers = int(layers)
        self.window = _check_window("window", window, allow_none=False)
        self.angle_window = _check_window("angle_window", angle_window, allow_none=True)
        self.size_window = _check_window("size_window", size_window, allow_none=True)
        self.top_m = int(top_m)
        self.name = f"pyramid-{self.layers}"
        super().__init__(**grid)
        smallest = float(self.space.size_array.min())
        top = smallest / 2 ** (self.layers - 1)
        if top < MIN_TOP_LAYER_PX:
            most = int(np.floor(np.log2(smallest / MIN_TOP_LAYER_PX))) + 1
            raise ValueError(
                f"pyramid layers={self.layers}: its top layer would shrink the smallest "
                f"rectangle side ({smallest:g} px) to {top:.2g} px, below {MIN_TOP_LAYER_PX} "
                f"px; these sizes allow at most {most} layers")
        self.scorer = scorer_for(evaluator, "main")

    @property
    def coarsest_stride(self) -> int:
        return 2 ** (self.layers - 1)

    def search_grid(self, grid, base, start: float) -> SearchResult:
        pyramid = timed("pyramid images", build_pyramid, base, self.layers)
        trace, evaluations, seeds = [], 0, None
        for level in reversed(range(self.layers)):
            layer_start = time.perf_counter()
            if seeds is None:
                idx = grid.full(stride=2**level)
                if len(idx) == 0:  # every coarse centre blocked: start from all the clear ones
                    idx = grid.full()
                if len(idx) == 0:  # no candidate the gripper can reach
                    return SearchResult.nothing_found(time.perf_counter() - start)
            else:
                idx = grid.window(seeds, 2**level, self.window, self.angle_window,
                                  self.size_window)
            layer = pyramid[level]
            if seeds is not None:
                layer = timed("pyramid images", _window_patch, layer, grid.rectangles(idx),
                              grid.space.reach)
            scores = score_batch(self.scorer, layer, layer.from_image(grid.rectangles(idx)))
            keep = top_indices(scores, self.top_m)
            seeds = idx[keep]
            evaluations += len(idx)
            trace.append(layer_trace(f"layer{level}", grid, idx, scores, int(keep[0]),
                                     time.perf_counter() - layer_start))
        return SearchResult(
            rectangle=trace[-1].best_rectangle,
            score=trace[-1].best_score,
            evaluations=evaluations,
            seconds=time.perf_counter() - start,
            trace=trace,
        )
