"""python -m agents.warm_up (setup.sh's last step) fills numba's disk cache: a later
process's first searches, on real env frames, compile nothing (numba's own compile events,
not timing)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

# A first run after the warm-up: the main job's agents and the CNN and dense ones, each
# loaded and searching two env frames, while numba's compile events are recorded.
_FIRST_RUN = """
import json
from numba.core import event
from agents.search import make
from grasp_env.env import PyramidGraspEnv

compiled = []
class Recorder(event.Listener):
    def on_start(self, ev):
        compiled.append(ev.data["dispatcher"].py_func.__qualname__)
    def on_end(self, ev):
        pass

env = PyramidGraspEnv(object="comb")
frames = [env.reset(seed=s)[0] for s in range(2)]
with event.install_listener("numba:compile", Recorder()):
    agents = [make(name, **kwargs) for name, kwargs in (
        ("global", {}), ("cascade", {}), ("pyramid-2", {}), ("pyramid-3", {}),
        ("pyramid-3", {"evaluator": "cnn"}), ("dense", {}), ("global", {"clearance": False}))]
    evaluations = []
    for agent in agents:
        agent.load()
        evaluations += [agent.search(frame).evaluations for frame in frames]
print(json.dumps({"compiled": compiled, "evaluations": evaluations}))
"""


@pytest.mark.slow(first=True)  # numba's whole compile, in two subprocesses: start it first
def test_after_the_warm_up_a_first_run_compiles_no_kernel(tmp_path):
    env = dict(os.environ, MUJOCO_GL="egl", PYTHONPATH=str(ROOT),
               NUMBA_CACHE_DIR=str(tmp_path / "numba"))  # an empty cache, as a fresh clone's
    warm = subprocess.run([sys.executable, "-m", "agents.warm_up"], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=900)
    assert warm.returncode == 0, warm.stderr[-3000:]
    assert "numba kernels compiled into the cache" in warm.stdout
    assert int(warm.stdout.split("warm-up: ")[1].split()[0]) > 0  # the cache was empty
    first = subprocess.run([sys.executable, "-c", _FIRST_RUN], cwd=ROOT, env=env,
                           capture_output=True, text=True, timeout=900)
    assert first.returncode == 0, first.stderr[-3000:]
    report = json.loads(first.stdout.strip().splitlines()[-1])
    assert min(report["evaluations"]) > 0  # every search scored candidates
    assert report["compiled"] == []
