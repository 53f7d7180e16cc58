"""Baseline: a uniformly random rectangle inside the search area."""

from __future__ import annotations

import time

import numpy as np

from agents.search.area import AreaConfig
from agents.search.base import LayerTrace, SearchAgent, SearchResult, validate_observation
from agents.search.grid_agent import as_area, resolve_area
from agents.search.space import DEFAULT_SIZES, SearchSpace, frame_scale, hand_sizes
from grasp_env.hand_mjcf import reference_hand


class RandomAgent(SearchAgent):
    """Centre uniform in the search area, angle uniform in ``[-pi/2, pi/2)``, size from ``sizes``.

    Args:
        seed: Seed or ``numpy.random.Generator``; the same seed gives the same sequence
            of rectangles. :meth:`reset` with an episode seed restarts the sequence from
            both seeds.
        sizes: ``(width, height)`` pairs to choose from, full-resolution pixels; None (the
            default): the grid agents' default sizes, following the agent's hand and the
            frame's scale as theirs do (:meth:`~agents.search.grid_agent.GridAgent.space_for`).
        area / area_config: As for the grid agents.
    """

    name = "random"

    def __init__(self, *, seed: int | np.random.Generator = 0, sizes=None,
                 area=None, area_config: AreaConfig | None = None):
        if isinstance(seed, np.random.Generator):
            self.rng = seed
            self._base_seed = int(seed.integers(2**63))  # what reset() mixes with the episode's
        elif isinstance(seed, (int, np.integer)) and not isinstance(seed, bool) and seed >= 0:
            self.rng = np.random.default_rng(int(seed))
            self._base_seed = int(seed)
        else:
            raise ValueError(f"seed must be an int >= 0 or a numpy Generator, got {seed!r}")
        self.sizes_follow_hand = sizes is None
        sizes = DEFAULT_SIZES if sizes is None else sizes
        self.sizes = SearchSpace(sizes=tuple(map(tuple, np.asarray(sizes).tolist()))).size_array
        self.area_config = area_config or AreaConfig()
        self.fixed_area = as_area(area)

    def load(self) -> None:
        """The warm-up search (see SearchAgent), its draws undone: loading leaves the
        sequence of rectangles where it was."""
        state = self.rng.bit_generator.state
        super().load()
        self.rng.bit_generator.state = state

    def reset(self, seed: int | None = None) -> None:
        if seed is None:
            return
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f"episode seed must be an int >= 0 or None, got {seed!r}")
        self.rng = np.random.default_rng([self._base_seed, int(seed)])

    def search(self, obs: dict) -> SearchResult:
        start = time.perf_counter()
        _, depth, intrinsics = validate_observation(obs)
        area = resolve_area(self.fixed_area, self.area_config, depth, intrinsics)
        if area is None:
            return SearchResult.nothing_found(time.perf_counter() - start)
        centre = self.rng.uniform([area.x0, area.y0], [area.x1, area.y1])
        angle = self.rng.uniform(-np.pi / 2, np.pi / 2)
        sizes = self.sizes
        if self.sizes_follow_hand and area.plane is not None:
            focal = float(np.sqrt(intrinsics[0, 0] * intrinsics[1, 1]))
            reference = reference_hand()
            hand = self.hand or reference
            distance = float(area.plane[3])
            sizes = np.array(hand_sizes(tuple(map(tuple, sizes.tolist())), hand, reference,
                                        frame_scale(focal, distance),
                                        hand.max_opening * focal / distance))
        size = sizes[self.rng.integers(len(sizes))]
        rectangle = np.array([*centre, angle, *size], dtype=np.float32)
        seconds = time.perf_counter() - start
        return SearchResult(rectangle, float("nan"), 0, seconds,
                            [LayerTrace("random", 0, rectangle, float("nan"), seconds)])
