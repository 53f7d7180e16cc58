"""Copy the tables the README shows from the reports the benchmarks wrote.

    python tools/sync_readme.py          # rewrite README.md's marked blocks
    python tools/sync_readme.py --check  # exit 1 if any block differs from its source

A block in README.md (or any markdown file given) is::

    <!-- table: docs/leaderboard/leaderboard.md#Headline -->
    ...the first markdown table of that file (after its heading "## Headline"), copied here...
    <!-- end table -->

so every figure the front door shows comes from a file a benchmark wrote, and a test
(tests/test_readme.py) fails when the two drift apart.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BLOCK = re.compile(r"(<!-- table: (?P<source>\S+) -->\n)(?P<body>.*?)(<!-- end table -->)",
                   re.DOTALL)


def _slug(text: str) -> str:
    """A heading as its link anchor: lower case, words joined by ``-``."""
    return "-".join(re.findall(r"[a-z0-9]+", text.lower()))


def first_table(source: str, root: Path = ROOT) -> str:
    """The first run of lines starting with ``|`` in the file ``source`` names (a markdown
    table), after the first heading whose anchor starts with ``NAME`` when ``source`` is
    ``path#NAME`` (``#speed-up-against-global`` for "## Speed-up against global search")."""
    path_text, _, heading = source.partition("#")
    path = root / path_text
    lines = path.read_text().splitlines()
    if heading:
        starts = [i for i, line in enumerate(lines)
                  if line.startswith("#") and _slug(line.lstrip("#")).startswith(_slug(heading))]
        if not starts:
            raise ValueError(f"{path} has no heading {heading!r}")
        lines = lines[starts[0] + 1:]
    rows, started = [], False
    for line in lines:
        if line.startswith("|"):
            rows.append(line)
            started = True
        elif started:
            break
    if not rows:
        raise ValueError(f"{path} holds no markdown table")
    return "\n".join(rows) + "\n"


def synced(text: str, root: Path = ROOT) -> str:
    """``text`` with every marked block replaced by its source's first table."""
    return BLOCK.sub(lambda m: m.group(1) + first_table(m.group("source"), root) + m.group(4),
                     text)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python tools/sync_readme.py", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("files", nargs="*", type=Path, default=[ROOT / "README.md"])
    parser.add_argument("--check", action="store_true", help="only report differences")
    args = parser.parse_args(argv)
    stale = []
    for path in args.files:
        text = path.read_text()
        new = synced(text)
        if new != text:
            stale.append(path)
            if not args.check:
                path.write_text(new)
    if args.check and stale:
        print("stale tables in: " + ", ".join(map(str, stale)), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
