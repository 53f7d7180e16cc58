"""grasp_env.util.backends on real processes and a real Ray instance: every task's result once, a
task whose worker died run again, and the errors given before any work starts."""

import math
import subprocess
import sys
import time

import pytest

from agents.learning.dataset import main as dataset_main
from benchmarks import compare_search
from grasp_env.util import backends

PAYLOADS = list(range(2, 9))
EXPECTED = {i: math.factorial(p) for i, p in enumerate(PAYLOADS)}


def collect(tasks) -> dict:
    """Results by index, failing on an index yielded twice."""
    results = {}
    for index, value in tasks:
        assert index not in results, f"task {index} yielded twice"
        results[index] = value
    return results


@pytest.mark.slow
@pytest.mark.parametrize("workers", [1, 2])
def test_local_backend_yields_every_result_once(workers):
    assert collect(backends.run_tasks(math.factorial, PAYLOADS, "local", workers)) == EXPECTED


@pytest.mark.slow
def test_ray_backend_yields_every_result_once(local_ray):
    assert collect(backends.run_tasks(math.factorial, PAYLOADS, "ray", 2)) == EXPECTED


@pytest.mark.slow
def test_ray_results_come_as_tasks_finish(local_ray):
    # The first task sleeps long; with two in flight the second's result comes first.
    order = [i for i, _ in backends.run_tasks(time.sleep, [3.0, 0.0], "ray", workers=2)]
    assert order == [1, 0]


@pytest.mark.slow
@pytest.mark.parametrize("backend", ["local", "ray"])
def test_a_task_whose_worker_died_is_run_again(backend, request, tmp_path, monkeypatch):
    if backend == "ray":
        request.getfixturevalue("local_ray")
    marker = tmp_path / "killed"
    monkeypatch.setenv(backends.KILL_HOOK_ENV, str(marker))
    assert collect(backends.run_tasks(math.factorial, PAYLOADS, backend, 2)) == EXPECTED
    assert marker.exists()  # one attempt did die


def test_the_kill_hook_spares_the_driver(tmp_path, monkeypatch):
    marker = tmp_path / "killed"
    monkeypatch.setenv(backends.KILL_HOOK_ENV, str(marker))
    assert collect(backends.run_tasks(math.factorial, PAYLOADS, "local", 1)) == EXPECTED
    assert not marker.exists()


@pytest.mark.slow
def test_closing_the_results_cancels_what_is_left(local_ray):
    tasks = backends.run_tasks(time.sleep, [0.0, 30.0], "ray", workers=2)
    start = time.perf_counter()
    assert next(tasks)[0] == 0
    tasks.close()
    assert time.perf_counter() - start < 20  # not waiting for the 30 s task
    assert local_ray.is_initialized()  # the caller's instance is left running


def test_without_ray_asking_for_it_is_a_one_line_error(monkeypatch, capsys, tmp_path):
    monkeypatch.setitem(sys.modules, "ray", None)  # what an interpreter without Ray does
    with pytest.raises(ValueError, match=r'pip install "\.\[ray\]"'):
        backends.check_backend("ray", None)
    for main, argv in [
        (dataset_main, ["--scenes", "1", "--trials-per-scene", "1"]),
        (compare_search.main, ["--quick"]),
    ]:
        with pytest.raises(SystemExit) as exit_info:
            main([*argv, "--out", str(tmp_path / "out"), "--backend", "ray"])
        assert exit_info.value.code == 2
        assert capsys.readouterr().err == f"error: {backends.RAY_MISSING}\n"
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("call, message", [
    (lambda: backends.check_backend("dask", None), "--backend must be one of"),
    (lambda: backends.check_backend("local", "auto"), "needs --backend ray"),
    (lambda: backends.run_tasks(math.factorial, [1], "local", 0), "workers must be >= 1"),
    (lambda: backends.run_tasks(lambda x: x, [1, 2], "local", 2), "top level"),
])
def test_bad_options_are_refused_before_any_work(call, message):
    with pytest.raises(ValueError, match=message):
        call()


def test_video_is_refused_on_ray(tmp_path, capsys):
    with pytest.raises(SystemExit):
        compare_search.main(["--quick", "--video", "--backend", "ray",
                             "--out", str(tmp_path / "out")])
    assert "--video" in capsys.readouterr().err


SCRIPT = """
from grasp_env.util.backends import task_reference

def scene(payload):
    return payload

print(*task_reference(scene))
"""


@pytest.mark.slow
def test_a_scripts_function_is_found_under_its_package_name(tmp_path):
    package = tmp_path / "tools_pkg"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "sweep.py").write_text(SCRIPT)
    (tmp_path / "loose.py").write_text(SCRIPT)
    env = {"PYTHONPATH": str(tmp_path), "PATH": "/usr/bin:/bin"}
    found = subprocess.run([sys.executable, str(package / "sweep.py")], capture_output=True,
                           text=True, env=env, timeout=60)
    assert found.stdout.split() == ["tools_pkg.sweep", "scene"], found.stderr
    loose = subprocess.run([sys.executable, str(tmp_path / "loose.py")], capture_output=True,
                           text=True, env=env, timeout=60)
    assert loose.returncode != 0 and "not an importable module" in loose.stderr


def _closed_port() -> int:
    """A loopback port nothing listens on (bound, then released)."""
    import socket

    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


@pytest.mark.parametrize("address, message", [
    ("not a host", "must be 'auto' or HOST:PORT"),
    ("localhost", "must be 'auto' or HOST:PORT"),
    ("127.0.0.1:99999", "not in 1-65535"),
    ("", "must be 'auto' or HOST:PORT"),
])
def test_malformed_ray_addresses_are_one_line_errors(address, message):
    with pytest.raises(ValueError, match=message):
        backends.check_backend("ray", address)


def test_an_unreachable_ray_address_fails_within_seconds():
    start = time.monotonic()
    with pytest.raises(ValueError, match="no Ray head answers"):
        backends.check_backend("ray", f"127.0.0.1:{_closed_port()}")
    assert time.monotonic() - start < backends.CONNECT_TIMEOUT_S + 5


@pytest.mark.slow
def test_a_ray_folder_in_the_working_directory_is_named(tmp_path):
    # Without Ray installed, 'import ray' finds a bare ray/ folder (Ray's own /tmp/ray
    # session folder, seen from /tmp) as a namespace package: the one-line error still comes.
    (tmp_path / "ray").mkdir()
    script = (
        "import importlib.machinery, os, sys\n"
        "class OnlyTheFolder:\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name == 'ray':\n"
        "            return importlib.machinery.PathFinder.find_spec(name, [os.getcwd()])\n"
        "sys.meta_path.insert(0, OnlyTheFolder())\n"
        "from grasp_env.util import backends\n"
        "try:\n    backends.check_backend('ray', None)\n"
        "except ValueError as e:\n    print('REFUSED', e)\n")
    done = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, capture_output=True,
                          text=True, timeout=120)
    assert "REFUSED" in done.stdout, done.stderr
    assert backends.RAY_MISSING in done.stdout and str(tmp_path / "ray") in done.stdout
