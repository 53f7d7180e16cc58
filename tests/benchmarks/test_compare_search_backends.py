"""benchmarks.compare_search --quick on a real local Ray instance, a worker killed on the way:
the local backend's rectangles, evaluations and outcomes (timings aside), each run once."""

import json

import pytest

from benchmarks import compare_search
from grasp_env.util import backends

pytestmark = pytest.mark.slow  # every test here takes seconds: the slow tier (-m slow)

# The digest seals every field, the timings too, so it differs with them.
TIMINGS = ("seconds", "agent_seconds", "digest")


def recorded_runs(out) -> list[dict]:
    """The runs of ``out/results.json`` without their timings, in a fixed order."""
    runs = json.loads((out / "results.json").read_text())["runs"]
    return sorted(({k: v for k, v in r.items() if k not in TIMINGS} for r in runs),
                  key=lambda r: (r["object"], r["agent"], r["seed"]))


def test_ray_comparison_equals_the_local_one(local_ray, tmp_path, monkeypatch):
    local, on_ray = tmp_path / "local", tmp_path / "ray"
    assert compare_search.main(["--quick", "--out", str(local)]) == 0
    marker = tmp_path / "killed"
    monkeypatch.setenv(backends.KILL_HOOK_ENV, str(marker))
    assert compare_search.main(["--quick", "--out", str(on_ray), "--backend", "ray",
                                "--workers", "2"]) == 0
    assert marker.exists()  # one scene's first attempt died and was run again
    runs = recorded_runs(on_ray)
    assert runs == recorded_runs(local)
    keys = [(r["object"], r["agent"], r["seed"]) for r in runs]
    assert len(keys) == len(set(keys)) == 2 * 2  # --quick: two objects x two agents, once each
    assert (on_ray / "rectangles_flashlight.png").stat().st_size > 1000  # the driver's report


@pytest.mark.slow
def test_ray_records_an_agent_error_per_run_and_keeps_the_others(local_ray, tmp_path):
    from benchmarks.results import load
    from tests.benchmarks.test_compare_search import NOTHING

    bad = tmp_path / "bad.py"
    bad.write_text("from tests.benchmarks.nothing_agent import NothingAgent\n\n\n"
                   "class Bad(NothingAgent):\n    def search(self, obs):\n"
                   "        return (1, 2, 3, 4)\n")
    out = tmp_path / "ray"
    assert compare_search.main(["--no-execute", "--objects", "cosmetic", "--seeds", "2",
                                "--agents", f"{bad}:Bad", NOTHING, "--backend", "ray",
                                "--workers", "2", "--out", str(out)]) == 0
    runs = load(out / "results.json")["runs"]
    failures = sorted((r["agent"], r["seed"], r["failure"]) for r in runs)
    assert failures == [(f"{bad}:Bad", 0, "agent_error"), (f"{bad}:Bad", 1, "agent_error"),
                        (NOTHING, 0, "nothing_found"), (NOTHING, 1, "nothing_found")]
    assert all("tuple" in r["error"] for r in runs if r["failure"] == "agent_error")
