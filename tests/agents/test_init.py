"""Tests of agents/__init__.py: the OpenMP wait policy and the warning when it comes too late."""

import os
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def run(code: str, **env) -> subprocess.CompletedProcess:
    environment = {k: v for k, v in os.environ.items() if k != "OMP_WAIT_POLICY"} | env
    return subprocess.run([sys.executable, "-W", "error::RuntimeWarning", "-c", code],
                          capture_output=True, text=True, cwd=ROOT, env=environment)


def test_importing_agents_first_sets_passive_waiting_silently():
    done = run("import agents, os, torch; print(os.environ['OMP_WAIT_POLICY'])")
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "PASSIVE"


@pytest.mark.parametrize("env, warns", [({}, True), ({"OMP_WAIT_POLICY": "ACTIVE"}, False)])
def test_importing_agents_after_torch_warns_unless_the_policy_was_chosen(env, warns):
    done = run("import torch; import agents", **env)
    assert (done.returncode != 0) == warns, done.stderr
    if warns:
        assert "import agents first" in done.stderr
