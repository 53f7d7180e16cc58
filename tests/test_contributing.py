"""CONTRIBUTING.md's "where to add things" names only what exists: every path in it is a
file or folder of the repository, every dotted name an importable module or attribute."""

import importlib
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("grasp_env", "agents", "benchmarks", "tools")


def where_to_add_things() -> str:
    text = (ROOT / "CONTRIBUTING.md").read_text()
    start = text.index("Where to add things:")
    end = text.index("\n\n", text.index("| to add |", start))
    return text[start:end]


def quoted(text: str) -> list[str]:
    return re.findall(r"`([^`]+)`", text)


def test_every_path_it_names_exists():
    paths = [q for q in quoted(where_to_add_things()) if "/" in q and " " not in q]
    assert len(paths) >= 10  # the table is read, not skipped
    missing = [p for p in paths if not (ROOT / p).exists()]
    assert not missing, missing


def _resolves(name: str) -> bool:
    parts = name.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:cut]))
        except ImportError:
            continue
        for attribute in parts[cut:]:
            if not hasattr(obj, attribute):
                return False
            obj = getattr(obj, attribute)
        return True
    return False


def test_every_dotted_name_it_names_resolves():
    names = [re.sub(r"\(.*", "", q) for q in quoted(where_to_add_things())]
    dotted = [n for n in names if re.fullmatch(r"[a-z_]+(\.[A-Za-z_]+)+", n)
              and n.split(".")[0] in PACKAGES]
    assert dotted, "no dotted name found"
    broken = [n for n in dotted if not _resolves(n)]
    assert not broken, broken


def test_a_stale_name_is_caught():
    # The check itself: the name the file once gave for the success rule does not resolve.
    assert not _resolves("grasp_env.tasks.single.SingleObjectTask.outcome")
    assert _resolves("grasp_env.tasks.base.judge")
