"""Exhaustive global search: every grid candidate at full resolution."""

from __future__ import annotations

import time

from agents.search.base import SearchResult
from agents.search.grid_agent import GridSearchAgent, layer_trace
from agents.search.scoring import resolve_scorer, score_batch


class GlobalSearch(GridSearchAgent):
    """Scores every candidate of the grid (step ``k``, all angles and sizes); best wins.

    Args:
        scorer: ``scorer(layer, rectangles) -> scores``; default: the main evaluator.
        evaluator: Alternatively an :class:`~agents.evaluators.Evaluator`, a size name
            (``"paper"``, the default, or ``"small"``) or an evaluator weight file.
        **grid: :class:`~agents.search.grid_agent.GridSearchAgent` options
            (``step``, ``alpha``, ``sizes``, ``area``, ``area_config``).
    """

    name = "global"

    def __init__(self, *, scorer=None, evaluator=None, **grid):
        super().__init__(**grid)
        self.scorer = resolve_scorer(scorer, evaluator, "main")

    def search_grid(self, grid, layer, start: float) -> SearchResult:
        idx = grid.full()
        if len(idx) == 0:  # no candidate the gripper can reach
            return SearchResult.nothing_found(time.perf_counter() - start)
        scores = score_batch(self.scorer, layer, layer.from_image(grid.rectangles(idx)))
        best = int(scores.argmax())
        trace = layer_trace("global", grid, idx, scores, best, time.perf_counter() - start)
        return SearchResult(
            rectangle=trace.best_rectangle,
            score=trace.best_score,
            evaluations=len(idx),
            seconds=time.perf_counter() - start,
            trace=[trace],
        )
