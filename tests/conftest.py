"""Shared test set-up: headless rendering and modest thread counts on 2-core CI, one local
Ray instance for the tests of the Ray backend, and how the suite is spread over processes.

The suite runs on pytest-xdist workers, one per core, unless the command line says otherwise
(``-n 0`` runs it in one process, as do ``-p no:xdist`` and ``--pdb``): an ``addopts`` of
``-n auto`` would break ``-p no:xdist``. Every test module that starts Ray (it uses
:func:`local_ray` or imports ray) is one ``xdist_group``: its tests run one after another on
one worker, so that no two Ray instances share the two cores, and a module's Ray instance is
started once. So are the tests that share a slow fixture made once a module or a session
(:data:`SLOW_FIXTURES`), across modules too: spread over both workers, each would make it
again. Every other module's tests also run on one worker (its module-scoped fixtures are
made once): :func:`pytest_xdist_make_scheduler`. Units start in collection order, and a long
test of its own (a whole command in a subprocess) is marked ``@pytest.mark.slow(first=True)``
and collected first, so that no worker is left alone with it at the end.

The slow tier (``-m slow``; ``-m "not slow"`` is the fast one) is marked where each test is
written: ``@pytest.mark.slow``, or a module's ``pytestmark = pytest.mark.slow``. A test
that takes more than about 4 s on the loaded 2-core machine belongs there (CI prints each
tier's slowest tests, ``--durations``); one that uses a fixture of :data:`SLOW_FIXTURES`
must be (collection stops otherwise).
"""

import functools
import os
from pathlib import Path

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("OMP_NUM_THREADS", "1")

TESTS = Path(__file__).resolve().parent
RAY_GROUP = "ray"


@functools.cache
def _starts_ray(path: str) -> bool:
    """Whether the test module at ``path`` starts Ray (read once a module)."""
    try:
        with open(path, encoding="utf-8") as handle:
            source = handle.read()
    except OSError:
        return False
    return "local_ray" in source or "import ray" in source


# Fixtures that take seconds to make (a Ray instance, a quick comparison, a dataset, a
# decomposed mesh, a robot report): a test that uses one must be marked slow where it is
# written, and the tests that share one made once a module or session are one xdist group.
SLOW_FIXTURES = frozenset({"local_ray", "quick_run", "tiny_dataset", "cup", "robot_report_out"})


@pytest.hookimpl(tryfirst=True)
def pytest_cmdline_main(config):
    """One xdist worker per core, ``--dist loadgroup``, when ``-n`` was not given."""
    option = config.option
    if (not config.pluginmanager.has_plugin("xdist") or hasattr(config, "workerinput")
            or getattr(option, "numprocesses", None) is not None or option.usepdb
            or getattr(option, "dist", "no") != "no"):
        return
    option.numprocesses = "auto"
    option.dist = "loadgroup"


def _shared_fixture(item) -> str | None:
    """The slow fixture, made once a module or a session, that ``item`` shares with others."""
    for name in sorted(SLOW_FIXTURES.intersection(item.fixturenames)):
        definitions = item._fixtureinfo.name2fixturedefs.get(name)
        if definitions and definitions[-1].scope != "function":
            return name
    return None


def _send_to_one_worker(item, group: str) -> None:
    """What xdist (3.8) does for an ``xdist_group`` mark: the group's name after an ``@`` in
    the test's id, which its scheduler reads. xdist writes ``item._nodeid``, which pytest 9
    no longer has (the id is ``item._id``): without this every test is a group of its own."""
    from _pytest.nodeid import NodeId

    if isinstance(getattr(item, "_id", None), NodeId) and "@" not in item.nodeid:
        item._id = NodeId.parse(f"{item.nodeid}@{group}")


def _starts_first(item) -> bool:
    slow = item.get_closest_marker("slow")
    return slow is not None and slow.kwargs.get("first", False)


def pytest_xdist_make_scheduler(config, log):
    """Under ``--dist loadgroup``: a test without an ``xdist_group`` runs on the worker of
    the rest of its module, so that a module-scoped fixture (an env, a dataset, a trained
    network) is made once, not once per worker (measured: 20% less CPU in the fast tier)."""
    if config.getvalue("dist") != "loadgroup":
        return None
    from xdist.scheduler import LoadGroupScheduling

    class ModuleOrGroupScheduling(LoadGroupScheduling):
        def _split_scope(self, nodeid: str) -> str:
            scope = super()._split_scope(nodeid)
            return nodeid.split("::", 1)[0] if scope == nodeid else scope

    # Collection order, in which slow(first=True) tests come first: xdist's reorder by the
    # number of tests would start a module of one long test last.
    config.option.loadscopereorder = False
    return ModuleOrGroupScheduling(config, log)


@pytest.hookimpl(tryfirst=True)  # before xdist reads the groups
def pytest_collection_modifyitems(config, items):
    """Ray modules on one worker, the tests of a shared slow fixture on one worker, the long
    tests of their own first; stop where a test uses a slow fixture but is not marked."""
    unmarked = []
    for item in items:
        # One group a test (xdist joins the names of several into another group).
        group = RAY_GROUP if _starts_ray(str(item.path)) else _shared_fixture(item)
        if group is not None:
            item.add_marker(pytest.mark.xdist_group(group))
            if getattr(config.option, "loadgroup", False):  # a worker of --dist loadgroup
                _send_to_one_worker(item, group)
        if SLOW_FIXTURES.intersection(item.fixturenames) and not item.get_closest_marker("slow"):
            unmarked.append(item.nodeid)
    items.sort(key=lambda item: not _starts_first(item))  # stable: the rest keep their order
    if unmarked:
        raise pytest.UsageError(
            f"{len(unmarked)} tests use a slow fixture ({', '.join(sorted(SLOW_FIXTURES))}) "
            f"but are not marked slow; add @pytest.mark.slow where each is written: "
            f"{', '.join(unmarked[:5])}")


@pytest.fixture(scope="module")
def local_ray():
    """A real local Ray instance with 2 CPUs, shared by a module's tests (starting one costs
    seconds) and stopped after them, so that no other test runs beside an idle Ray."""
    import ray

    ray.init(num_cpus=2, include_dashboard=False, logging_level="warning")
    yield ray
    ray.shutdown()
