"""grasp_env._gl: a MUJOCO_GL that cannot render says "set MUJOCO_GL=egl" in one line, where
the first renderer is made and on the command lines (fresh interpreters: MuJoCo reads the
variable once, at import)."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
RESET = ("import gymnasium as gym, grasp_env\n"
         "env = gym.make('PyramidGrasp-v0', object='comb')\n"
         "env.reset(seed=0)\n")


def _run(backend, *args, cwd=ROOT):
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "PYOPENGL_PLATFORM")}
    return subprocess.run([sys.executable, *args], cwd=cwd, env=env | {"MUJOCO_GL": backend},
                          capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize("backend, cause", [
    ("glfw", "MuJoCo cannot render with MUJOCO_GL='glfw' \\(FatalError"),
    ("osmesa", "MuJoCo cannot render with MUJOCO_GL='osmesa'"),
    ("nope", "MUJOCO_GL='nope' is not a MuJoCo backend"),
])
def test_the_first_renderer_names_the_fix(backend, cause):
    import re

    done = _run(backend, "-c", RESET)
    last = done.stderr.strip().splitlines()[-1]
    assert re.match(f"grasp_env._gl.RendererUnavailable: {cause}.*set MUJOCO_GL=egl", last), \
        done.stderr[-2000:]


@pytest.mark.slow
def test_the_command_lines_say_it_in_one_line_before_any_work(tmp_path):
    done = _run("glfw", "benchmarks/compare_search.py", "--objects", "comb", "--seeds", "1",
                "--agents", "random", "--out", str(tmp_path / "bench"))
    assert done.returncode == 2 and done.stderr.strip().splitlines() == [
        line for line in done.stderr.strip().splitlines() if line.startswith("error: ")], \
        done.stderr[-2000:]
    assert "set MUJOCO_GL=egl" in done.stderr and not (tmp_path / "bench").exists()
    done = _run("nope", "-m", "agents.dataset", "--scenes", "1", "--trials-per-scene", "2",
                "--out", str(tmp_path / "data"))
    assert done.returncode == 2 and done.stderr.strip().splitlines()[-1].startswith(
        "error: MUJOCO_GL='nope' is not a MuJoCo backend"), done.stderr[-2000:]
    assert "set MUJOCO_GL=egl" in done.stderr and not (tmp_path / "data").exists()


def test_a_renderer_is_checked_once_a_process_and_a_fork_still_refuses(monkeypatch):
    from grasp_env import _gl

    _gl.check_renderer()  # makes one renderer (or has already)
    monkeypatch.setattr(_gl, "make_renderer", lambda *a: pytest.fail("checked again"))
    _gl.check_renderer()
    monkeypatch.setattr(_gl, "_forked_after_context", True)
    with pytest.raises(RuntimeError, match="forked"):
        _gl.check_renderer()
