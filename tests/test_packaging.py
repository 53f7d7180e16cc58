"""A normal (non-editable) install ships assets/ and finds it through the package."""

import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

CHECK = """
import pathlib, grasp_env, agents.search
from grasp_env.paths import asset_path
from agents.evaluators.sae import default_weights_path
here = pathlib.Path(grasp_env.__file__).resolve().parent
assert str(here).startswith({target!r}), here
for part in ("scene.xml", "robots/gantry/gantry.xml"):
    assert asset_path(part).is_file(), part
assert default_weights_path("main").is_file()
assert grasp_env.load_object("ycb:037_scissors").hulls
print("ok")
"""


@pytest.mark.slow
def test_wheel_installs_with_its_assets(tmp_path):
    wheels = tmp_path / "wheels"
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation",
         "-w", str(wheels), str(ROOT)],
        check=True, capture_output=True, timeout=300,
    )
    (wheel,) = wheels.glob("pyramid_grasp-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    assert "grasp_env/assets/scene.xml" in names
    assert "grasp_env/assets/weights/evaluator_paper_main.pt" in names
    target = tmp_path / "site"
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(target),
         str(wheel)],
        check=True, capture_output=True, timeout=300,
    )
    # Run from an unrelated directory, so nothing can be found through the current one.
    done = subprocess.run(
        [sys.executable, "-c", CHECK.format(target=str(target.resolve()))],
        cwd=tmp_path, env={"PYTHONPATH": str(target), "MUJOCO_GL": "egl", "PATH": "/usr/bin"},
        capture_output=True, text=True, timeout=300,
    )
    assert done.returncode == 0 and "ok" in done.stdout, done.stderr[-3000:]
