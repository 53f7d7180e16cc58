"""Markdown tables and the cells every report writes the same way."""

from __future__ import annotations

import math


def cell(value, fmt: str = "{:.3f}") -> str:
    """``value`` formatted, or ``n/a`` for None and NaN."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "n/a"
    return fmt.format(value)


def rate(value: float | None, interval: tuple[float, float] | None) -> str:
    """A rate with its interval, ``97% [94%, 99%]``."""
    if value is None or interval is None:
        return "n/a"
    return f"{value:.0%} [{interval[0]:.0%}, {interval[1]:.0%}]"


def table(rows: list[list[str]], header: list[str]) -> str:
    """A markdown table; every row must have a cell per header column."""
    for row in rows:
        if len(row) != len(header):
            raise ValueError(f"a row of {len(row)} cells under {len(header)} columns: {row}")
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)
