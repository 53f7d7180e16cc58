"""``pyramid-grasp COMMAND [OPTIONS]``: the user's commands under one console script.

    pyramid-grasp compare --quick          # = python benchmarks/compare_search.py --quick
    pyramid-grasp leaderboard --suites paper --quick
    pyramid-grasp dataset --scenes 8 --trials-per-scene 16
    pyramid-grasp compare --help           # a command's options

Each command is the ``main(argv)`` of a module that also runs as ``python -m module`` (and
``benchmarks/compare_search.py`` as a script); :data:`COMMANDS` maps the names to them. Only
the chosen command's module is imported, so ``pyramid-grasp --help`` starts at once. The
shared options (``--seeds``, ``--objects``, ``--out``, ...) read the same in every command
(:data:`grasp_env.cli.SHARED`).
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Sequence

from grasp_env import cli

PROGRAM = "pyramid-grasp"
COMMANDS: dict[str, tuple[str, str]] = {
    "compare": ("benchmarks.compare_search",
                "the paper's comparison: agents x objects x seeds, each rectangle executed"),
    "leaderboard": ("benchmarks.leaderboard", "every agent through protocol v1's suites"),
    "reproduce": ("benchmarks.reproduce", "rerun a committed result's slice and compare"),
    "cornell": ("benchmarks.cornell", "the Cornell rectangle metric against lift"),
    "scene-digest": ("benchmarks.scene_digest",
                     "digest every stage of a scene, or compare two machines' digests"),
    "dataset": ("agents.dataset", "label grasp rectangles with the simulator"),
    "train": ("agents.train", "train an evaluator (--model sae|cnn|dense)"),
}
"""Command name -> (module with ``main(argv) -> int``, one line of what it does)."""


def usage() -> str:
    """The dispatcher's own help: its commands and what each does."""
    width = max(map(len, COMMANDS))
    rows = "\n".join(f"  {name:<{width}}  {about}" for name, (_, about) in COMMANDS.items())
    return (f"usage: {PROGRAM} COMMAND [OPTIONS]\n\ncommands:\n{rows}\n\n"
            f"'{PROGRAM} COMMAND --help' lists a command's options.")


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command ``argv`` (default: the process's arguments) names; its exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(usage(), file=sys.stdout if argv else sys.stderr)
        return 0 if argv else 2
    name, rest = argv[0], argv[1:]
    if name not in COMMANDS:
        print(f"error: unknown command {name!r}; commands: {', '.join(COMMANDS)}",
              file=sys.stderr)
        return 2
    module = importlib.import_module(COMMANDS[name][0])
    cli.set_program(f"{PROGRAM} {name}")
    try:
        status = module.main(rest)
    finally:
        cli.set_program(None)
    return status if isinstance(status, int) else 0


if __name__ == "__main__":
    sys.exit(main())
