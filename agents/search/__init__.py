"""Grasp-search agents behind one interface: global, cascade, pyramid, dense and random.

>>> from agents.search import make
>>> agent = make("pyramid", layers=3)          # doctest: +SKIP
>>> rectangle = agent.act(obs)                  # doctest: +SKIP
"""

from agents.search.area import AreaConfig, SearchArea, find_search_area
from agents.search.base import LayerTrace, SearchAgent, SearchResult
from agents.search.cascade import CascadeSearch
from agents.search.clearance import FingerClearance
from agents.search.dense import DenseAgent
from agents.search.global_search import GlobalSearch
from agents.search.pyramid import PyramidSearch, gamma
from agents.search.pyramid_image import ImageLayer, build_pyramid, crop_layer
from agents.search.random_agent import RandomAgent
from agents.search.registry import ENTRY_POINT_GROUP, available, make
from agents.search.space import DEFAULT_SIZES, Grid, SearchSpace

__all__ = [
    "DEFAULT_SIZES",
    "ENTRY_POINT_GROUP",
    "AreaConfig",
    "CascadeSearch",
    "DenseAgent",
    "FingerClearance",
    "GlobalSearch",
    "Grid",
    "ImageLayer",
    "LayerTrace",
    "PyramidSearch",
    "RandomAgent",
    "SearchAgent",
    "SearchArea",
    "SearchResult",
    "SearchSpace",
    "available",
    "build_pyramid",
    "crop_layer",
    "find_search_area",
    "gamma",
    "make",
]
