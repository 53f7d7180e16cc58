"""A third-party agent, importable as ``tests.agents.search.custom_agent:CentreAgent``.

It is the README's 20-line example: look at the depth image, grasp the nearest blob
across its shorter side.
"""

import time

import numpy as np

from agents import SearchAgent, SearchResult


class CentreAgent(SearchAgent):
    """Grasp the centroid of everything nearer than the table, closing along image x."""

    name = "centre"

    def __init__(self, width: float = 50.0, height: float = 28.0):
        self.width, self.height = width, height

    def search(self, obs: dict) -> SearchResult:
        start = time.perf_counter()
        depth = obs["depth"]
        valid = depth > 0
        near = valid & (depth < np.median(depth[valid]) - 0.01)
        ys, xs = np.nonzero(near if near.any() else valid)
        rect = np.array([xs.mean(), ys.mean(), 0.0, self.width, self.height], np.float32)
        return SearchResult(rect, float("nan"), 0, time.perf_counter() - start, [])
