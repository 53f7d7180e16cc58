"""agents.search.base: the plug-in interface and the load() hook the benchmarks call."""

import numpy as np

from agents import SearchAgent, SearchResult, make
from agents.search.scoring import DefaultScorer


def test_load_loads_every_default_evaluator_of_an_agent():
    agent = make("cascade")
    scorers = [s for s in agent.scorers() if isinstance(s, DefaultScorer)]
    assert {s.stage for s in scorers} == {"main", "cascade"}
    assert all(s._scorer is None for s in scorers)
    agent.load()
    assert all(s._scorer is not None for s in scorers)


def test_a_plug_in_needs_only_search():
    class Fixed(SearchAgent):
        def search(self, obs):
            return SearchResult(np.array([1, 2, 0, 3, 4], np.float32), 0.0, 0, 0.0)

    agent = Fixed()
    agent.load()
    agent.reset(seed=3)
    assert agent.act({}).tolist() == [1, 2, 0, 3, 4]
