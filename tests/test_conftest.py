"""The suite's own set-up (tests/conftest.py): slow tests are marked where they are written
(a test on a slow fixture without the mark stops collection), the modules that start Ray and
the tests that share a slow fixture are kept on one worker, and long tests start first."""

import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

# By path: "conftest" in sys.modules is whichever conftest.py pytest imported last.
_SPEC = importlib.util.spec_from_file_location("suite_conftest",
                                               Path(__file__).with_name("conftest.py"))
conftest = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(conftest)

SOURCES = {path.relative_to(conftest.TESTS).as_posix(): path.read_text()
           for path in conftest.TESTS.rglob("test_*.py")}


def test_the_ray_modules_are_one_group():
    grouped = {module for module in SOURCES if conftest._starts_ray(str(conftest.TESTS / module))}
    assert {"grasp_env/util/test_backends.py", "agents/learning/test_dataset_backends.py",
            "agents/learning/test_dataset_on_a_cluster.py",
            "benchmarks/test_compare_search_backends.py"} <= grouped
    assert "agents/search/test_space.py" not in grouped
    assert "test_conftest.py" not in grouped  # it names the fixture, starts no Ray


def test_every_slow_fixture_exists():
    sources = "\n".join([*SOURCES.values(),
                         *(path.read_text() for path in conftest.TESTS.rglob("conftest.py"))])
    for name in conftest.SLOW_FIXTURES:
        assert re.search(rf"^def {name}\(", sources, re.M), f"SLOW_FIXTURES: no fixture {name}"


def _collect(folder: Path, test_source: str) -> subprocess.CompletedProcess:
    """Collect one test module beside a copy of the suite's conftest.py, in a subprocess."""
    folder.mkdir()
    (folder / "conftest.py").write_text((conftest.TESTS / "conftest.py").read_text())
    (folder / "test_example.py").write_text(test_source)
    return subprocess.run([sys.executable, "-m", "pytest", "--collect-only", "-q", "-n", "0",
                           "-p", "no:cacheprovider", str(folder)], cwd=folder,
                          capture_output=True, text=True, timeout=300)


def test_a_test_on_a_slow_fixture_must_carry_the_slow_mark(tmp_path):
    unmarked = _collect(tmp_path / "unmarked", "def test_a(quick_run):\n    pass\n")
    assert unmarked.returncode != 0
    assert "not marked slow" in unmarked.stdout + unmarked.stderr
    assert "test_example.py::test_a" in unmarked.stdout + unmarked.stderr
    marked = _collect(tmp_path / "marked", "import pytest\n\n@pytest.mark.slow\n"
                                           "def test_a(quick_run):\n    pass\n")
    assert marked.returncode == 0, marked.stdout + marked.stderr
    assert "1 test collected" in marked.stdout


def test_the_readmes_leaderboard_run_and_help_sweep_are_slow():
    from tests import test_readme

    for test in (test_readme.test_the_plugin_command_runs_verbatim_from_a_users_directory,
                 test_readme.test_every_python_command_of_the_readme_exists):
        assert "slow" in {mark.name for mark in getattr(test, "pytestmark", [])}, test.__name__


def test_a_modules_tests_share_one_worker_and_its_module_fixtures(tmp_path):
    folder = tmp_path / "suite"
    folder.mkdir()
    (folder / "conftest.py").write_text((conftest.TESTS / "conftest.py").read_text())
    log = tmp_path / "made.log"
    for module in ("a", "b"):
        (folder / f"test_{module}.py").write_text(
            "import os\nimport pytest\n\n@pytest.fixture(scope='module')\ndef made():\n"
            f"    with open({str(log)!r}, 'a') as f:\n"
            f"        f.write('{module} ' + os.environ['PYTEST_XDIST_WORKER'] + '\\n')\n\n"
            "@pytest.mark.parametrize('i', range(6))\ndef test_x(made, i):\n    pass\n")
    done = subprocess.run([sys.executable, "-m", "pytest", "-q", "-n", "2", "--dist",
                           "loadgroup", "-p", "no:cacheprovider", str(folder)], cwd=folder,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0 and "12 passed" in done.stdout, done.stdout + done.stderr
    made = log.read_text().split()
    assert sorted(made[::2]) == ["a", "b"], made  # each module's fixture made once


SESSION_FIXTURE = '''


@pytest.fixture(scope="session")
def quick_run():
    with open(os.environ["MADE"], "a") as made:
        made.write("made\\n")
'''
USES_IT = ("import pytest\n\n\n@pytest.mark.slow\n@pytest.mark.parametrize('i', range(4))\n"
           "def test_uses_it(quick_run, i):\n    pass\n")


@pytest.mark.slow  # two xdist workers in a subprocess
def test_the_tests_of_a_shared_slow_fixture_make_it_once_across_modules(tmp_path):
    # Two modules on a session fixture: one group, on one worker (an xdist_group that pytest 9
    # ignored left each module a unit of its own, on either worker).
    folder = tmp_path / "shared"
    folder.mkdir()
    (folder / "conftest.py").write_text((conftest.TESTS / "conftest.py").read_text()
                                        + SESSION_FIXTURE)
    for module in ("a", "b"):
        (folder / f"test_{module}.py").write_text(USES_IT)
    made = tmp_path / "made.txt"
    done = subprocess.run([sys.executable, "-m", "pytest", "-q", "-n", "2", "--dist",
                           "loadgroup", "-p", "no:cacheprovider", str(folder)], cwd=folder,
                          capture_output=True, text=True, timeout=300,
                          env={**os.environ, "MADE": str(made)})
    assert done.returncode == 0, done.stdout + done.stderr
    assert "8 passed" in done.stdout
    assert made.read_text() == "made\n"  # one worker made it, once


def test_a_long_test_of_its_own_is_collected_first(tmp_path):
    collected = _collect(tmp_path / "first", "import pytest\n\n\ndef test_a():\n    pass\n\n\n"
                                             "@pytest.mark.slow(first=True)\n"
                                             "def test_long():\n    pass\n")
    assert collected.returncode == 0, collected.stdout + collected.stderr
    names = [line for line in collected.stdout.splitlines() if "::" in line]
    assert names == ["test_example.py::test_long", "test_example.py::test_a"]
