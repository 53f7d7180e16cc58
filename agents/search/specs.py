"""Agent specs as the commands and :func:`agents.make` read them: ``pyramid-3``,
``pyramid:layers=2,window=3``, ``pyramid-3:evaluator=cnn``, ``my_pkg.agents:MyAgent:alpha=0.5``.

Trailing ``:``-separated parts that contain ``=`` are keyword arguments (numbers and
``true``/``false`` are converted); the rest is the agent's name, which may itself be a
``module:Class`` import string."""

from __future__ import annotations


def parse_agent_spec(spec: str) -> tuple[str, dict]:
    """Split ``"pyramid:layers=2,window=2"`` into ``("pyramid", {"layers": 2, "window": 2})``.

    Raises:
        ValueError: A keyword part that is not ``key=value``, or a key given twice.
    """
    parts = spec.split(":")
    kwargs: dict = {}
    while len(parts) > 1 and "=" in parts[-1]:
        for item in parts.pop().split(","):
            key, _, value = item.partition("=")
            if not key or not value:
                raise ValueError(f"agent {spec!r}: bad argument {item!r} (want key=value)")
            if key in kwargs:  # which one would win is a guess; refuse it
                raise ValueError(f"agent {spec!r}: argument {key!r} is given twice")
            kwargs[key] = _literal(value)
    return ":".join(parts), kwargs


def _literal(text: str):
    for cast in (int, float):
        try:
            return cast(text)
        except ValueError:
            pass
    return {"true": True, "false": False}.get(text.lower(), text)
