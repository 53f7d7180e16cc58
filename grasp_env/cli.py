"""Command lines from dataclasses: a command's options are its config dataclass's fields.

Every command (``agents.dataset``, ``agents.train``, the benchmarks) declares one
dataclass whose fields, with their types, defaults and docstrings, are its options, as
CleanRL's scripts do; :func:`parse` turns ``argv`` into one through `tyro
<https://brentyi.github.io/tyro/>`_. A config that can be wrong in ways a type cannot
say defines ``check()``, raising ValueError; :func:`parse` prints that as a one-line
``error: ...`` and exits with status 2, before any work starts.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from typing import TypeVar

import tyro

T = TypeVar("T")


def parse(config_type: type[T], argv: Sequence[str] | None = None) -> T:
    """The ``config_type`` that ``argv`` (default: the process's arguments) asks for."""
    config = tyro.cli(config_type, args=None if argv is None else list(argv))
    check = getattr(config, "check", None)
    if check is not None:
        try:
            check()
        except ValueError as error:
            print(f"error: {error}", file=sys.stderr)
            raise SystemExit(2) from None
    return config


def names(default: str, metavar: str = "NAME [NAME ...]"):
    """``Annotated`` metadata of a list option whose default is described, not shown."""
    return tyro.conf.arg(metavar=metavar, help_behavior_hint=f"(default: {default})")
