"""benchmarks.leaderboard: a quick board end to end with a plug-in from the current folder,
resumed; the rows' statistics on known records; bad options before any work."""

import json

import pytest

from benchmarks import leaderboard, results

MY_AGENT = '''"""A user's agent, as the README's plug-in section writes it."""

import numpy as np

from agents import SearchAgent, SearchResult


class MyAgent(SearchAgent):
    def search(self, obs):
        depth = obs["depth"]
        ys, xs = np.nonzero(depth < np.median(depth[depth > 0]) - 0.01)
        rect = np.array([xs.mean(), ys.mean(), 0.0, 50.0, 28.0], np.float32)
        return SearchResult(rect, 1.0, 1, 0.001)
'''


@pytest.fixture(scope="module")
def board(tmp_path_factory):
    folder = tmp_path_factory.mktemp("board")
    (folder / "my_agent.py").write_text(MY_AGENT)
    with pytest.MonkeyPatch.context() as patch:
        patch.chdir(folder)
        argv = ["--agents", "pyramid-3", "my_agent:MyAgent", "--suites", "paper", "--quick"]
        assert leaderboard.main(argv) == 0
        yield folder / "results" / "leaderboard_quick", argv, folder, patch


def test_the_board_has_a_row_per_agent_and_global_as_reference(board):
    out, _, _, _ = board
    data = json.loads((out / "leaderboard.json").read_text())
    assert data["agents"] == ["global", "pyramid-3", "my_agent:MyAgent"]
    assert data["quick"] is True and data["protocol_version"] == "1"
    rows = data["rows"]["paper"]
    for agent, row in rows.items():
        assert row["scenes"] == 2
        low, high = row["lift_success_ci"]
        assert 0 <= low <= row["lift_success"] <= high <= 1
        median, q1, q3 = row["seconds"]
        assert 0 < q1 <= median <= q3
        if agent == "global":
            assert row["speedup"] is None and row["mcnemar"] is None
        else:
            s = row["speedup"]
            assert s["low"] <= s["ratio"] <= s["high"] and s["ratio"] > 0
            assert row["mcnemar"]["scenes"] == 2 and 0 <= row["mcnemar"]["p_value"] <= 1
    text = (out / "leaderboard.md").read_text()
    # A plug-in by its name (its class's, as it keeps SearchAgent's), the spec in a legend.
    assert "| MyAgent |" in text and "`MyAgent` is `my_agent:MyAgent`" in text
    assert "--quick" in text
    assert "[plain](paper/plain/report.md)" in text
    assert (out / "leaderboard.png").stat().st_size > 10_000
    part = results.load(out / "paper" / "plain" / "results.json")
    assert part["config"]["suite"] == "paper/plain"
    assert list(part["config"]["fingerprint"]["agents"]) == ["my_agent:MyAgent"]
    assert "benchmarks.leaderboard" in part["invocations"][0]["command"] or (
        "leaderboard" in part["invocations"][0]["command"])


def test_a_rerun_resumes_without_new_runs(board):
    out, argv, folder, patch = board
    before = results.load(out / "paper" / "plain" / "results.json")["runs"]
    assert leaderboard.main(argv) == 0
    assert results.load(out / "paper" / "plain" / "results.json")["runs"] == before


def _round(agent, seed, first_success, seconds):
    attempt = {"seconds": seconds, "evaluations": 10, "score": 1.0, "executed": True,
               "success": first_success, "failure": None if first_success else "missed",
               "grasped_object": None, "rectangle": [1.0, 2.0, 0.0, 3.0, 4.0]}
    return {"scene": "pile", "agent": agent, "seed": seed, "objects": ["a", "b"],
            "n_objects": 2, "attempts": [attempt], "executed": 1,
            "successes": int(first_success), "removed": int(first_success), "fallen": 0,
            "ended": "truncated", "grasp_success_rate": float(first_success),
            "declutter_rate": first_success / 2}


def test_clutter_rows_pair_the_first_search_of_each_round():
    runs = [_round("global", s, s % 2 == 0, 1.0) for s in range(6)]
    runs += [_round("fast", s, True, 0.1) for s in range(6)]
    rows = leaderboard.clutter_rows(runs, ["global", "fast"])
    fast = rows["fast"]
    assert fast["grasp_success_rate"] == 1.0 and fast["declutter_rate"] == 0.5
    assert fast["speedup"]["ratio"] == pytest.approx(10.0)
    assert fast["mcnemar"] == {"scenes": 6, "agent_only": 3, "reference_only": 0,
                               "p_value": pytest.approx(0.25)}
    assert rows["global"]["grasp_success_rate"] == 0.5


@pytest.mark.parametrize("argv, message", [
    (["--suites", "kitchen"], "unknown suite 'kitchen'"),
    (["--out", ""], "--out must name a directory"),
    (["--agents", "pyramid-3", "pyramid-3"], "twice"),
])
def test_bad_options_are_one_line_before_any_work(tmp_path, capsys, monkeypatch, argv,
                                                  message):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as stop:
        leaderboard.main(argv)
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and message in err
    assert list(tmp_path.iterdir()) == []
