"""load() leaves nothing to compile: the first real search after it compiles no numba kernel
(numba's own records, not timing), in a fresh process."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from agents.search import make
from agents.search.base import validate_observation
from agents.search.warm_up import warm_up_observation

ROOT = Path(__file__).resolve().parents[3]

# Runs in a fresh process: builds agents, load()s them, then searches real env frames while
# recording numba's compile events and every agents kernel's compiled signatures.
_FIRST_SEARCH = """
import json, sys
import numba
from numba.core import event
from agents.search import make
from agents.search.registry import make as make_spec
from grasp_env.env import PyramidGraspEnv

def kernels():
    found = {}
    for name, module in list(sys.modules.items()):
        if name.split(".")[0] not in ("agents", "tests"):
            continue
        for attr, value in vars(module).items():
            if isinstance(value, numba.core.registry.CPUDispatcher):
                found[f"{name}.{attr}"] = len(value.overloads)
    return found

class Recorder(event.Listener):
    def __init__(self):
        self.names = []
    def on_start(self, ev):
        self.names.append(ev.data["dispatcher"].py_func.__qualname__)
    def on_end(self, ev):
        pass

env = PyramidGraspEnv(object=sys.argv[1])
frames = [env.reset(seed=s)[0] for s in range(2)]
agents = [make(spec, clearance=c) for spec in ("global", "cascade", "pyramid-3")
          for c in (True, False)]
agents.append(make_spec("tests.agents.search.custom_agent:TinyNetAgent"))
for agent in agents:
    agent.load()
before = kernels()
recorder = Recorder()
with event.install_listener("numba:compile", recorder):
    evaluations = [agent.search(frame).evaluations for agent in agents for frame in frames]
after = kernels()
print(json.dumps({"compiled": recorder.names, "evaluations": evaluations,
                  "loaded": {k: (before.get(k, 0), v) for k, v in after.items()
                             if v != before.get(k, 0)}}))
"""


@pytest.mark.slow
def test_first_search_after_load_compiles_nothing():
    env = dict(os.environ, MUJOCO_GL="egl", PYTHONPATH=str(ROOT))
    done = subprocess.run([sys.executable, "-c", _FIRST_SEARCH, "flashlight"], cwd=ROOT,
                          env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    report = json.loads(done.stdout.strip().splitlines()[-1])
    assert min(report["evaluations"]) > 0  # the searches did score candidates
    assert report["compiled"] == []
    assert report["loaded"] == {}  # not even a kernel loaded from numba's disk cache


def test_warm_up_observation_is_a_valid_graspable_scene():
    obs = warm_up_observation()
    validate_observation(obs)
    assert obs["depth"].dtype == np.float32 and obs["rgb"].dtype == np.uint8
    assert np.array_equal(obs["depth"], warm_up_observation()["depth"])  # no randomness
    result = make("pyramid-3").search(obs)  # a search of it reaches the network
    assert result.found and result.evaluations > 0


def test_random_agent_load_keeps_its_sequence():
    obs = warm_up_observation()
    loaded, fresh = make("random"), make("random")
    loaded.load()
    assert np.array_equal(loaded.search(obs).rectangle, fresh.search(obs).rectangle)
