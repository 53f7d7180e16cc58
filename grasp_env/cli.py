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
from pathlib import Path
from typing import TypeVar

import tyro

T = TypeVar("T")


def parse(config_type: type[T], argv: Sequence[str] | None = None) -> T:
    """The ``config_type`` that ``argv`` (default: the process's arguments) asks for."""
    config = tyro.cli(config_type, args=None if argv is None else list(argv),
                      prog=program_name(config_type))
    check = getattr(config, "check", None)
    if check is not None:
        try:
            check()
        except ValueError as error:
            print(f"error: {error}", file=sys.stderr)
            raise SystemExit(2) from None
    return config


def program_name(config_type: type) -> str:
    """How the user started the command, for its usage line: ``python -m package.module``
    (not the module file's absolute path), or the script as it was run."""
    main_spec = getattr(sys.modules.get("__main__"), "__spec__", None)
    if main_spec is not None and main_spec.name:  # python -m package.module
        return f"python -m {main_spec.name.removesuffix('.__main__')}"
    if config_type.__module__ != "__main__":  # called from code: name the config's module
        return f"python -m {config_type.__module__}"
    script = sys.argv[0] if sys.argv and sys.argv[0] else "command"
    try:  # a script under the working directory by its relative path, else as it was typed
        script = str(Path(script).resolve().relative_to(Path.cwd()))
    except ValueError:
        pass
    return f"python {script}"

def names(default: str, metavar: str = "NAME [NAME ...]"):
    """``Annotated`` metadata of a list option whose default is described, not shown."""
    return tyro.conf.arg(metavar=metavar, help_behavior_hint=f"(default: {default})")
