"""Command lines from dataclasses: a command's options are its config dataclass's fields.

Every command (``agents.dataset``, ``agents.train``, the benchmarks) declares one
dataclass whose fields, with their types, defaults and docstrings, are its options, as
CleanRL's scripts do; :func:`parse` turns ``argv`` into one through `tyro
<https://brentyi.github.io/tyro/>`_. A config that can be wrong in ways a type cannot
say defines ``check()``, raising ValueError; :func:`parse` prints that as a one-line
``error: ...`` and exits with status 2, before any work starts (a ValueError raised outside
``check()`` and tyro's parsing is a bug and keeps its traceback).

One concept, one flag: the options several commands share (``--seeds``, ``--objects``,
``--robot``, ``--out``, ``--workers``, ``--backend``, ``--address``, ``--suites``) take
their metavar and help from :data:`SHARED` through :func:`shared`, so every command's
``--help`` says them the same way (tests/test_commands.py checks it); ``--seeds`` is always
``N|A..B``, read by :func:`parse_seeds`.
"""

from __future__ import annotations

import re
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TypeVar

import tyro

T = TypeVar("T")


_program: str | None = None


def set_program(name: str | None) -> None:
    """Name the command for its usage line (the ``pyramid-grasp`` dispatcher says
    ``pyramid-grasp compare``); None: as :func:`program_name` finds it."""
    global _program
    _program = name


def parse(config_type: type[T], argv: Sequence[str] | None = None) -> T:
    """The ``config_type`` that ``argv`` (default: the process's arguments) asks for.

    The user's bad flags end the process with status 2 and one line: tyro's own parse
    errors (a malformed or unknown flag, a ValueError of the config's ``__post_init__``)
    and the ValueErrors of ``check()`` and of an empty ``--out``. A ValueError from
    anywhere else (a default that fails, a config tyro cannot read: a bug, not a flag)
    keeps its traceback.
    """
    args = sys.argv[1:] if argv is None else list(argv)
    _one_line(_refuse_empty_out, args)
    config = tyro.cli(config_type, args=args, prog=program_name(config_type))
    check = getattr(config, "check", None)
    if check is not None:
        _one_line(check)
    return config


def _one_line(step, *args) -> None:
    """Run ``step``; its ValueError (a bad flag) as ``error: ...`` on stderr, status 2."""
    try:
        step(*args)
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        raise SystemExit(2) from None


def _refuse_empty_out(args: list[str]) -> None:
    """ValueError for ``--out ""``: a ``Path`` option would read it as ``.``, the working
    directory, and the command would write there."""
    for k, arg in enumerate(args):
        value = args[k + 1] if arg == "--out" and k + 1 < len(args) else (
            arg.removeprefix("--out=") if arg.startswith("--out=") else None)
        if value is not None and not value.strip():
            raise ValueError("--out must name a directory or a file, got an empty string")


def program_name(config_type: type) -> str:
    """How the user started the command, for its usage line: ``python -m package.module``
    (not the module file's absolute path), or the script as it was run."""
    if _program is not None:
        return _program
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


@dataclass(frozen=True)
class SharedFlag:
    """How every command that has the option shows it."""

    metavar: str
    help: str


SHARED: dict[str, SharedFlag] = {
    "seeds": SharedFlag("N|A..B", "Seeds: a count N (seeds 0 to N - 1) or a range A..B (seeds A "
                        "to B - 1)."),
    "objects": SharedFlag("SPEC [SPEC ...]", "Objects: names (paper names, ycb:*), splits (train, "
                          "test, paper, ycb, catalogue), gen:SEED or gen:A..B (gen-train: "
                          "likewise) or mesh paths (grasp_env.objects.splits)."),
    "robot": SharedFlag("NAME", "The robot that grasps (grasp_env.robots: gantry, panda, or one "
                        "registered)."),
    "out": SharedFlag("PATH", "Where the command writes: its output folder, or the file it "
                      "names."),
    "workers": SharedFlag("N", "Processes (or Ray tasks) run at once; they help only with a free "
                          "core per worker."),
    "backend": SharedFlag("{local,ray}", "Where the work runs: this machine's processes, or Ray "
                          "(pip install \".[ray]\")."),
    "address": SharedFlag("auto|HOST:PORT", "With --backend ray: the cluster to join (auto: the "
                          "one this machine is part of)."),
    "suites": SharedFlag("SUITE [SUITE ...]", "Suites of protocol v1 (benchmarks.protocol)."),
}
"""The shared options' metavars and help, by field name."""


def shared(concept: str, default: str | None):
    """``Annotated`` metadata of the shared option ``concept`` (a key of :data:`SHARED`),
    its default described as ``default`` (None: a required option)."""
    flag = SHARED[concept]
    return tyro.conf.arg(metavar=flag.metavar, help=flag.help, help_behavior_hint=(
        "(required)" if default is None else f"(default: {default})"))


_SEED_RANGE = re.compile(r"(\d+)\.\.(\d+)")


def parse_seeds(text: str, most: int | None = None,
                highest: int | None = None) -> tuple[int, int]:
    """``"N"`` (seeds 0 to N - 1) or ``"A..B"`` (A to B - 1) as ``(start, stop)``; ValueError
    naming ``--seeds`` for anything else, an empty range, more than ``most`` seeds or a seed
    above ``highest``."""
    text = str(text).strip()
    span = _SEED_RANGE.fullmatch(text)
    if span:
        start, stop = int(span.group(1)), int(span.group(2))
    elif text.isdigit():
        start, stop = 0, int(text)
    else:
        raise ValueError(f"--seeds must be a count N or a range A..B (seeds A to B - 1), "
                         f"got {text!r}")
    if stop <= start:
        raise ValueError(f"--seeds {text} names no seed (a count >= 1, or A..B with A < B)")
    if most is not None and stop - start > most:
        raise ValueError(f"--seeds {text} asks for {stop - start:,} seeds; at most "
                         f"{most:,} in one command")
    if highest is not None and stop - 1 > highest:
        raise ValueError(f"--seeds {text}: seeds go up to {highest}")
    return start, stop


def seed_range(text: str, most: int | None = None) -> range:
    """The seeds ``--seeds text`` names (see :func:`parse_seeds`)."""
    return range(*parse_seeds(text, most))
