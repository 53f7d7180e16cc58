"""The two-stage cascade of Lenz et al.: a small model prunes, the main model decides."""

from __future__ import annotations

import numbers
import time

from agents.search.base import SearchResult
from agents.search.grid_agent import GridSearchAgent, layer_trace, top_indices
from agents.search.scoring import is_size_name, score_batch, scorer_for


class CascadeSearch(GridSearchAgent):
    """Small-model scores for every candidate, main-model re-scores of the best ``top_k``.

    Evaluations = all candidates + ``min(top_k, candidates)``.

    Args:
        top_k: Candidates passed from the first to the second stage (>= 1).
        evaluator: Second-stage (main) evaluator (an Evaluator, a shipped one's name or a
            weight file); default: the default size's main evaluator.
        coarse_evaluator: First-stage evaluator; default: the cascade network of
            ``evaluator``'s size when that is a size name ("small" gives 16-8), else of the
            default size (50-50).
        **grid: :class:`~agents.search.grid_agent.GridSearchAgent` options.
    """

    name = "cascade"

    def __init__(self, *, top_k: int = 100, evaluator=None, coarse_evaluator=None, **grid):
        if not isinstance(top_k, numbers.Integral) or isinstance(top_k, bool) or top_k < 1:
            raise ValueError(f"cascade top_k must be an integer >= 1, got {top_k!r}")
        super().__init__(**grid)
        self.top_k = int(top_k)
        self.scorer = scorer_for(evaluator, "main")
        if coarse_evaluator is None and is_size_name(evaluator):
            coarse_evaluator = evaluator  # a size is a pair: main + its own first stage
        self.coarse_scorer = scorer_for(coarse_evaluator, "cascade")

    def scorers(self) -> tuple:
        return (self.coarse_scorer, self.scorer)

    def search_grid(self, grid, layer, start: float) -> SearchResult:
        idx = grid.full()
        if len(idx) == 0:  # no candidate the gripper can reach
            return SearchResult.nothing_found(time.perf_counter() - start)
        rectangles = layer.from_image(grid.rectangles(idx))
        coarse = score_batch(self.coarse_scorer, layer, rectangles)
        first = layer_trace("cascade-coarse", grid, idx, coarse, int(coarse.argmax()),
                            time.perf_counter() - start)

        second_start = time.perf_counter()
        keep = top_indices(coarse, self.top_k)
        scores = score_batch(self.scorer, layer, rectangles[keep])
        best = int(scores.argmax())
        second = layer_trace("cascade-main", grid, idx[keep], scores, best,
                             time.perf_counter() - second_start)
        return SearchResult(
            rectangle=second.best_rectangle,
            score=second.best_score,
            evaluations=len(idx) + len(keep),
            seconds=time.perf_counter() - start,
            trace=[first, second],
        )
