"""The package layout's rules: which packages may import which, no cycles, light imports.

Dependencies run one way: benchmarks -> agents -> grasp_env -> grasp_env.util (the shared
utilities, the bottom layer: they import nothing else of the project); inside agents,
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
PACKAGES = ("grasp_env", "agents", "benchmarks", "tools")


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports(path: Path, top_level_only: bool, type_checking: bool = False) -> set[str]:
    """The project modules ``path`` imports (absolute imports; the project has no others):
    at module level only, or anywhere (in functions too); those under
    ``if TYPE_CHECKING:`` (run only by type checkers) with ``type_checking``."""
    found = set()
    tree = ast.parse(path.read_text())
    nodes = ast.walk(tree) if type_checking else _nodes(tree.body, top_level_only)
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


def _type_checking_only(node) -> bool:
    test = getattr(node, "test", None)
    return isinstance(node, ast.If) and (
        (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING")
        or (isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"))


def _nodes(body, top_level_only: bool):
    for node in body:
        if _type_checking_only(node):
            yield from _nodes(node.orelse, top_level_only)
            continue
        if top_level_only and isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef
                                         | ast.Lambda):
            continue
        yield node
        yield from _nodes(ast.iter_child_nodes(node), top_level_only)


def _exists(name: str) -> bool:
    base = ROOT.joinpath(*name.split("."))
    return base.with_suffix(".py").is_file() or (base / "__init__.py").is_file()


MODULES = {module_name(p): p for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py")}
# Import cycles known and allowed: none (issue 33's, through evaluators.cnn <-> sae and
# learning.train <-> cnn_training, are gone); a new one fails the test.
KNOWN_CYCLES: tuple[frozenset, ...] = ()

# The shared utilities: the bottom layer (test_the_shared_utilities_are_the_bottom_layer).
UTILITIES = "grasp_env.util"
# (importer prefix, forbidden prefixes)
RULES = [
    ("grasp_env", ("agents", "benchmarks")),
    ("agents", ("benchmarks",)),
    ("agents.perception", ("agents.search", "agents.evaluators", "agents.learning")),
    ("agents.evaluators", ("agents.search", "agents.learning")),
    ("agents.search", ("agents.learning",)),
    ("agents.learning", ("agents.search",)),
    # The hand is data passed down: the grasp rule, the geometry and the objects take it.
    ("grasp_env.hand", ("grasp_env.robots", "grasp_env.objects", "grasp_env.geometry",
                        "grasp_env.scene", "grasp_env.env", "grasp_env.tasks")),
    ("grasp_env.geometry", ("grasp_env.robots", "grasp_env.objects", "grasp_env.tasks")),
    ("grasp_env.objects", ("grasp_env.robots", "grasp_env.tasks", "grasp_env.scene")),
    ("grasp_env.scene", ("grasp_env.tasks", "grasp_env.env")),
    # The sensor renders and senses a compiled scene: it knows no env, task, robot or scene.
    ("grasp_env.sensors", ("grasp_env.env", "grasp_env.clutter_env", "grasp_env.tasks",
                           "grasp_env.robots", "grasp_env.scene", "grasp_env.objects")),
]


def _under(name: str, prefix: str) -> bool:
    return name == prefix or name.startswith(prefix + ".")


@pytest.mark.parametrize("importer, forbidden", RULES)
def test_dependencies_run_one_way(importer, forbidden):
    broken = [
        f"{name} imports {target}"
        for name, path in MODULES.items() if _under(name, importer)
        for target in imports(path, top_level_only=False, type_checking=True)
        if any(_under(target, f) for f in forbidden)
    ]
    assert not broken, broken


def test_the_shared_utilities_are_the_bottom_layer():
    """grasp_env.util imports nothing of the project but itself: grasp_env's other modules,
    agents, benchmarks and tools build on it."""
    utilities = {name: path for name, path in MODULES.items() if _under(name, UTILITIES)}
    assert utilities, f"no modules under {UTILITIES}"
    broken = [
        f"{name} imports {target}"
        for name, path in utilities.items()
        for target in imports(path, top_level_only=False, type_checking=True)
        if not _under(target, UTILITIES)
    ]
    assert not broken, broken


def import_cycles(graph: dict[str, set[str]]) -> list[frozenset[str]]:
    """The modules that import each other round a circle: ``graph``'s strongly connected
    components of more than one module (Tarjan's algorithm)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    cycles = []

    def visit(node):
        index[node] = low[node] = len(index)
        stack.append(node)
        for target in graph.get(node, ()):
            if target not in index:
                visit(target)
                low[node] = min(low[node], low[target])
            elif target in stack:
                low[node] = min(low[node], index[target])
        if low[node] == index[node]:
            component = set()
            while not component or node not in component:
                component.add(stack.pop())
            if len(component) > 1:
                cycles.append(frozenset(component))

    for node in graph:
        if node not in index:
            visit(node)
    return cycles


def test_no_import_cycles():
    """No two modules import each other, directly or round a circle, at module level or in
    a function (a deferred import hides a cycle, it does not break one); a package's
    ``__init__`` importing its submodules counts too, as they may import the package."""
    graph = {name: {t for t in imports(path, top_level_only=False) if t != name}
             for name, path in MODULES.items()}
    cycles = import_cycles(graph)
    new = [sorted(c) for c in cycles if c not in KNOWN_CYCLES]
    assert not new, f"import cycles: {new}"
    gone = [sorted(c) for c in KNOWN_CYCLES if c not in cycles]
    assert not gone, f"these cycles are gone: take them out of KNOWN_CYCLES: {gone}"


def test_the_cycle_check_finds_a_circle_through_a_deferred_import(tmp_path):
    module = tmp_path / "m.py"
    module.write_text("import typing\nif typing.TYPE_CHECKING:\n    import grasp_env.env\n"
                      "def f():\n    import grasp_env.scene\n")
    assert imports(module, top_level_only=False) == {"grasp_env.scene"}
    assert imports(module, top_level_only=True) == set()
    assert import_cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [
        frozenset("abc")]


CHECK = """
import sys
import {module}
loaded = [m for m in {heavy!r} if m in sys.modules]
assert not loaded, f"importing {module} loaded {{loaded}}"
"""


@pytest.mark.parametrize("module, heavy", [
    ("grasp_env.util.files", ("mujoco", "torch", "numba")),
    ("grasp_env.util.backends", ("mujoco", "torch", "numba")),
    ("grasp_env.hand", ("mujoco", "torch", "numba")),
    ("grasp_env.hand_mjcf", ("mujoco", "torch", "numba")),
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
