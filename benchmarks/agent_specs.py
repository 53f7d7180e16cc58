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


def display_names(specs) -> dict[str, str]:
    """``{spec: the name reports show}``: a plug-in (``module:Class``, ``path/file.py:Class``)
    by its class's ``name`` (its class name if it keeps the default), with the spec's
    arguments; the project's agents by their spec. Where two specs would show alike (or a
    plug-in like a project agent), they keep their specs."""
    from agents.search.base import SearchAgent
    from agents.search.registry import agent_class, available

    shown = {}
    for spec in specs:
        name, kwargs = parse_agent_spec(spec)
        if name in available() or ":" not in name:
            shown[spec] = spec
            continue
        try:
            cls = agent_class(name)
        except (ValueError, ImportError, SyntaxError):
            shown[spec] = spec
            continue
        label = cls.name if cls.name != SearchAgent.name else cls.__name__
        arguments = spec[len(name):]  # ":key=value,..." as the spec spells them
        shown[spec] = f"{label}{arguments}"
    labels = list(shown.values())
    return {spec: label if labels.count(label) == 1 and (label == spec or label not in specs)
            else spec for spec, label in shown.items()}
