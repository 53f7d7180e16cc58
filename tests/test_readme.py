"""The front door works as written: README's code blocks run verbatim, its plug-in command
runs verbatim from a user's directory, its tables match the reports the benchmarks wrote,
and every relative link in README.md, CONTRIBUTING.md and docs/*.md names a file that
exists."""

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()
PAGES = [ROOT / "README.md", ROOT / "CONTRIBUTING.md", ROOT / "CHANGELOG.md",
         *sorted((ROOT / "docs").glob("*.md"))]


def blocks(text: str, language: str) -> list[str]:
    return re.findall(rf"```{language}\n(.*?)```", text, re.DOTALL)


def command_argv(line: str) -> list[str] | None:
    """A README command line as this interpreter runs it (``.venv/bin/python`` is
    ``sys.executable``, ``.venv/bin/pyramid-grasp`` the console script beside it), or None
    for a line that is neither (``./setup.sh``, a comment)."""
    argv = line.split("#")[0].split()
    if argv and argv[0].endswith("python"):
        return [sys.executable, *argv[1:]]
    if argv and argv[0].endswith("pyramid-grasp"):
        return [str(Path(sys.executable).parent / "pyramid-grasp"), *argv[1:]]
    return None


def run_python(code: str, cwd: Path, timeout: int = 600) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], cwd=cwd, capture_output=True,
                          text=True, timeout=timeout, env={"MUJOCO_GL": "egl",
                                                           "PATH": "/usr/bin:/bin"})


def test_the_tables_match_the_reports_they_come_from():
    sys.path.insert(0, str(ROOT / "tools"))
    try:
        import sync_readme
    finally:
        sys.path.remove(str(ROOT / "tools"))
    assert "<!-- table:" in README
    assert sync_readme.synced(README) == README, "run python tools/sync_readme.py"


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_relative_links_name_files_that_exist(page):
    for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", page.read_text()):
        if re.match(r"[a-z]+://", target):
            continue
        assert (page.parent / target).exists(), f"{page.name} links {target!r}, not a file"


@pytest.mark.slow  # a subprocess
def test_the_environment_block_runs_verbatim(tmp_path):
    code = next(b for b in blocks(README, "python") if "gym.make" in b)
    done = run_python(code, tmp_path)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip(), "the block prints the outcome"


@pytest.mark.slow(first=True)  # a leaderboard run in a subprocess (minutes): start it first
def test_the_plugin_command_runs_verbatim_from_a_users_directory(tmp_path):
    agent = next(b for b in blocks(README, "python") if "class MyAgent" in b)
    (tmp_path / "my_agent.py").write_text(agent)
    command = next(line for b in blocks(README, "bash") for line in b.splitlines()
                   if "my_agent:MyAgent" in line)
    argv = command_argv(command)
    assert argv is not None, command
    done = subprocess.run(argv, cwd=tmp_path, capture_output=True,
                          text=True, timeout=900,
                          env={"MUJOCO_GL": "egl", "PATH": "/usr/bin:/bin"})
    assert done.returncode == 0, done.stderr[-3000:]
    board = next(tmp_path.glob("results/*/leaderboard.md")).read_text()
    assert "my_agent:MyAgent" in board and "pyramid-3" in board


@pytest.mark.slow  # a subprocess per command (seconds each)
def test_every_python_command_of_the_readme_exists():
    for block in blocks(README, "bash"):
        for line in block.splitlines():
            argv = command_argv(line)
            if argv is None or "pytest" in argv:
                continue
            target = argv[:3] if argv[1] == "-m" else argv[:2]
            done = subprocess.run([*target, "--help"], cwd=ROOT,
                                  capture_output=True, text=True, timeout=300,
                                  env={"MUJOCO_GL": "egl", "PATH": "/usr/bin:/bin"})
            assert done.returncode == 0 and "usage:" in done.stdout, (line, done.stderr[-500:])


@pytest.mark.parametrize("tilt", [(0.02, -0.01), (0.3, 0.2), (0.0, 0.7)])
def test_the_readme_agent_finds_the_object_under_a_tilted_camera(tilt):
    # "Depth below the median minus 1 cm" picked a strip of the table nearest the camera.
    from tests.agents.search.synthetic import KINECT, table_depth

    code = next(b for b in blocks(README, "python") if "class MyAgent" in b)
    namespace = {}
    exec(compile(code, "README.md", "exec"), namespace)  # the block, verbatim
    rng = np.random.default_rng(0)
    depth = table_depth(0.8, tilt)
    depth[300:351, 400:461] -= 0.04  # a 4 cm high box, its centre at (430, 325)
    depth += rng.normal(0.0, 0.0015, depth.shape).astype(np.float32)
    depth[rng.random(depth.shape) < 0.02] = 0.0  # Kinect-like holes
    obs = {"rgb": np.zeros((*depth.shape, 3), np.uint8), "depth": depth,
           "intrinsics": KINECT.copy()}
    rect = namespace["MyAgent"]().act(obs)
    assert np.hypot(rect[0] - 430, rect[1] - 325) < 3, rect
