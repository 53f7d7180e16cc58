"""A plug-in agent whose every search finds nothing, as
``tests.benchmarks.nothing_agent:NothingAgent`` (compare_search must not execute its answer)."""

from agents import SearchAgent, SearchResult


class NothingAgent(SearchAgent):
    """Answers :meth:`SearchResult.nothing_found` whatever it sees."""

    name = "nothing"

    def search(self, obs: dict) -> SearchResult:
        return SearchResult.nothing_found(seconds=0.001, evaluations=3)
