"""The package layout's rules: which packages may import which, no cycles, light imports.

Dependencies run one way: benchmarks -> agents -> grasp_env; inside agents,
search -> evaluators -> perception, and learning -> env and evaluators; nothing imports
benchmarks. The numpy-only geometry loads neither MuJoCo nor torch, and the search agents
load no MuJoCo.
"""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("grasp_env", "agents", "benchmarks")


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports(path: Path, top_level_only: bool) -> set[str]:
    """The project modules ``path`` imports (absolute imports; the project has no others)."""
    tree = ast.parse(path.read_text())
    nodes = tree.body if top_level_only else ast.walk(tree)
    found = set()
    for node in nodes:
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            # "from pkg import mod" imports pkg.mod when that is a module.
            names = [node.module] + [f"{node.module}.{alias.name}" for alias in node.names]
        else:
            continue
        found.update(n for n in names if n.split(".")[0] in PACKAGES and _exists(n))
    return found


def _exists(name: str) -> bool:
    base = ROOT.joinpath(*name.split("."))
    return base.with_suffix(".py").is_file() or (base / "__init__.py").is_file()


MODULES = {module_name(p): p for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py")}

# (importer prefix, forbidden prefixes)
RULES = [
    ("grasp_env", ("agents", "benchmarks")),
    ("agents", ("benchmarks",)),
    ("agents.perception", ("agents.search", "agents.evaluators", "agents.learning")),
    ("agents.evaluators", ("agents.search", "agents.learning")),
    ("agents.search", ("agents.learning",)),
    ("agents.learning", ("agents.search",)),
]


def _under(name: str, prefix: str) -> bool:
    return name == prefix or name.startswith(prefix + ".")


@pytest.mark.parametrize("importer, forbidden", RULES)
def test_dependencies_run_one_way(importer, forbidden):
    broken = [
        f"{name} imports {target}"
        for name, path in MODULES.items() if _under(name, importer)
        for target in imports(path, top_level_only=False)
        if any(_under(target, f) for f in forbidden)
    ]
    assert not broken, broken


def test_no_import_cycles():
    graph = {name: {t for t in imports(path, top_level_only=True) if t != name}
             for name, path in MODULES.items()}
    # A package's __init__ importing its own submodules is how packages work, not a cycle.
    for name, targets in graph.items():
        targets -= {t for t in targets if _under(t, name) and MODULES[name].name == "__init__.py"}
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node):
        state[node] = 1
        stack.append(node)
        for target in graph.get(node, ()):
            if state.get(target) == 1:
                raise AssertionError("import cycle: " + " -> ".join(
                    stack[stack.index(target):] + [target]))
            if target not in state:
                visit(target)
        stack.pop()
        state[node] = 2

    for node in graph:
        if node not in state:
            visit(node)


CHECK = """
import sys
import {module}
loaded = [m for m in {heavy!r} if m in sys.modules]
assert not loaded, f"importing {module} loaded {{loaded}}"
"""


@pytest.mark.parametrize("module, heavy", [
    ("grasp_env.geometry.rectangles", ("mujoco", "torch")),
    ("grasp_env.geometry.camera", ("mujoco", "torch")),
    ("grasp_env.geometry.grasp_pose", ("mujoco", "torch")),
    ("grasp_env.geometry.metrics", ("mujoco", "torch")),
    ("grasp_env", ("mujoco", "torch", "trimesh", "shapely")),
    ("agents.search", ("mujoco", "torch")),
    ("agents", ("mujoco", "torch")),
])
@pytest.mark.slow
def test_light_imports_in_a_fresh_interpreter(module, heavy):
    done = subprocess.run([sys.executable, "-c", CHECK.format(module=module, heavy=heavy)],
                          capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]


@pytest.mark.slow
def test_the_package_top_names_load_on_use():
    code = ("import grasp_env, agents; "
            "assert grasp_env.load_object('comb').grasps; "
            "assert callable(agents.make) and 'global' in agents.available(); "
            "print(agents.SearchAgent.__name__, agents.SearchResult.__name__)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=ROOT, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.split() == ["SearchAgent", "SearchResult"]
