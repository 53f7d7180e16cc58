"""Grasp-search agents, the evaluators they score with, and how those are learned.

>>> import agents
>>> agent = agents.make("pyramid-3")           # doctest: +SKIP
>>> result = agent.search(obs)                   # doctest: +SKIP

Packages, in the direction they depend on each other: :mod:`agents.search` (the agents)
-> :mod:`agents.evaluators` (scores of feature vectors) -> :mod:`agents.perception`
(the features of an RGB-D frame); :mod:`agents.learning` makes evaluators from the env.
"""

# First: it records whether torch was imported before agents (see grasp_env/util/threads.py).
from grasp_env.util import threads  # noqa: F401, I001
# Before any kernel is decorated: a cache folder numba can write (grasp_env/util/kernel_cache.py).
from grasp_env.util import kernel_cache  # noqa: F401, I001

# The public face: build agents by name, and the interface a plug-in implements.
from agents.search.base import SearchAgent, SearchResult
from agents.search.registry import available, make

__all__ = ["SearchAgent", "SearchResult", "available", "make"]
