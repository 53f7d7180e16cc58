"""The suite's own set-up (tests/conftest.py): the slow tier names real tests, and the
modules that start Ray are kept on one worker."""

import importlib.util
import re
from pathlib import Path

# By path: "conftest" in sys.modules is whichever conftest.py pytest imported last.
_SPEC = importlib.util.spec_from_file_location("suite_conftest",
                                               Path(__file__).with_name("conftest.py"))
conftest = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(conftest)

SOURCES = {path.relative_to(conftest.TESTS).as_posix(): path.read_text()
           for path in conftest.TESTS.rglob("test_*.py")}


def test_every_slow_test_named_exists():
    for module, names in conftest.SLOW_TESTS.items():
        assert module in SOURCES, f"SLOW_TESTS names a missing module {module}"
        for name in names:
            assert re.search(rf"^def {name}\(", SOURCES[module], re.M), \
                f"SLOW_TESTS: {module} has no test {name}"


def test_the_ray_modules_are_one_group():
    grouped = {module for module in SOURCES if conftest._starts_ray(str(conftest.TESTS / module))}
    assert {"agents/test_backends.py", "agents/learning/test_dataset_backends.py",
            "agents/learning/test_dataset_on_a_cluster.py",
            "benchmarks/test_compare_search_backends.py"} <= grouped
    assert "agents/search/test_space.py" not in grouped


def test_every_slow_fixture_exists():
    sources = "\n".join(SOURCES.values()) + (conftest.TESTS / "conftest.py").read_text()
    for name in conftest.SLOW_FIXTURES:
        assert re.search(rf"^def {name}\(", sources, re.M), f"SLOW_FIXTURES: no fixture {name}"
