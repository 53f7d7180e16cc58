"""Agent specs on a benchmark's command line: ``pyramid-3``, ``pyramid:layers=2,window=3``,
``my_pkg.agents:MyAgent:alpha=0.5``; and the ``--evaluator`` record of a run."""

from __future__ import annotations

import hashlib
from pathlib import Path

from agents.search.specs import parse_agent_spec

__all__ = ["build_agents", "check_distinct", "evaluator_record", "parse_agent_spec"]


def check_distinct(specs) -> None:
    """Raise ValueError if two specs name the same agent (the same name and arguments)."""
    seen = {}
    for spec in specs:
        name, kwargs = parse_agent_spec(spec)
        key = (name, tuple(sorted(kwargs.items())))
        if key in seen:
            raise ValueError(f"--agents names {seen[key]!r} twice")
        seen[key] = spec


def build_agents(specs: list[str], evaluator: str | None = None) -> dict:
    """Instantiate every agent spec, the grid agents with ``--evaluator``'s evaluators unless
    the spec names its own (raises ValueError on a bad one)."""
    from agents.search import make
    from agents.search.registry import evaluator_kwargs

    agents = {}
    for spec in specs:
        name, kwargs = parse_agent_spec(spec)
        agents[spec] = make(name, **(evaluator_kwargs(name, evaluator) | kwargs))
    return agents


def evaluator_record(option: str | None) -> dict:
    """``--evaluator`` as results.json records it: the evaluator of each stage and the SHA-256
    of any weight file among them (the shipped ones are in the code fingerprint), so a
    resumed run refuses results scored by other weights."""
    from agents.search.registry import evaluator_choices

    choices = evaluator_choices(option)
    files = {c: hashlib.sha256(Path(c).read_bytes()).hexdigest()
             for c in choices.values() if Path(c).is_file()}
    return {**choices, "files": files}
