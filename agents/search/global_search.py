"""Exhaustive global search: every grid candidate at full resolution."""

from __future__ import annotations

import time

from agents.search.base import SearchResult
from agents.search.grid_agent import GridSearchAgent, layer_trace
from agents.search.scoring import score_batch, scorer_for


class GlobalSearch(GridSearchAgent):
    """Scores every candidate of the grid (step ``k``, all angles and sizes); best wins.

    Args:
        evaluator: An :class:`~agents.evaluators.Evaluator`, a shipped one's name
            (``"paper"``, the default, ``"small"``, ``"cnn"``) or an evaluator weight file.
        **grid: :class:`~agents.search.grid_agent.GridSearchAgent` options
            (``step``, ``alpha``, ``sizes``, ``area``, ``area_config``).
    """

    name = "global"

    def __init__(self, *, evaluator=None, **grid):
        super().__init__(**grid)
        self.scorer = scorer_for(evaluator, "main")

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
