"""Grasp-search agents, the evaluators they score with, and how those are learned.

>>> import agents
>>> agent = agents.make("pyramid-3")           # doctest: +SKIP
>>> result = agent.search(obs)                   # doctest: +SKIP

Packages, in the direction they depend on each other: :mod:`agents.search` (the agents)
-> :mod:`agents.evaluators` (scores of feature vectors) -> :mod:`agents.perception`
(the features of an RGB-D frame); :mod:`agents.learning` makes evaluators from the env.
"""

import os
import sys
import warnings

# A search runs three thread pools on the same cores: torch (the evaluator), numba (the patch
# features) and OpenCV. OpenMP's default is to spin for a while after every parallel region,
# which on a small machine starves the other pools and makes millisecond calls take tens of
# milliseconds. Passive waiting must be chosen before torch loads its OpenMP runtime, so it
# is set here (unless the user set it); it has no effect if torch was imported first.
if "OMP_WAIT_POLICY" not in os.environ:
    os.environ["OMP_WAIT_POLICY"] = "PASSIVE"
    if "torch" in sys.modules:
        warnings.warn(
            "agents was imported after torch, so OpenMP keeps its spinning threads and searches "
            "may run several times slower; import agents first or set OMP_WAIT_POLICY=PASSIVE",
            RuntimeWarning, stacklevel=2)

# The public face: build agents by name, and the interface a plug-in implements.
from agents.search.base import SearchAgent, SearchResult  # noqa: E402
from agents.search.registry import available, make  # noqa: E402

__all__ = ["SearchAgent", "SearchResult", "available", "make"]
