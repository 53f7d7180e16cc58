"""Plug-ins that fail or fool the benchmark: each failure is one run's record (or, for a
search that never returns, one line and a stop), no other run is lost, and the benchmark
times the search itself. The plug-ins are real modules written into tmp folders."""

import json
import textwrap
import time

import pytest

from benchmarks import compare_search, leaderboard
from benchmarks.results import load

GOOD = '''
import numpy as np
from agents import SearchAgent, SearchResult


class Good(SearchAgent):
    name = "good"

    def search(self, obs):
        return SearchResult(np.array([320, 240, 0, 50, 28], np.float32), 0.5, 7, 0.001)
'''

# Each hostile search body, by what it does wrong; the fragment its error message holds.
HOSTILE = {
    "raises": ("raise RuntimeError('boom in search')", "boom in search"),
    "tuple": ("return (1, 2, 3, 4, 5)", "tuple"),
    "four": ("return SearchResult(np.array([320, 240, 0, 50], np.float32), 0.5, 7, 0.1)",
             "shape (4,)"),
    "nan_found": ("return SearchResult(np.full(5, np.nan, np.float32), 0.5, 7, 0.1)",
                  "non-finite"),
    "far": ("return SearchResult(np.array([9e5, 240, 0, 50, 28], np.float32), 0.5, 7, 0.1)",
            "outside"),
    "nan_seconds": ("return SearchResult(np.array([320, 240, 0, 50, 28], np.float32), 0.5, 7,"
                    " float('nan'))", "seconds"),
    "negative_seconds": ("return SearchResult(np.array([320, 240, 0, 50, 28], np.float32), "
                         "0.5, 7, -1.0)", "seconds"),
    "negative_evaluations": ("return SearchResult(np.array([320, 240, 0, 50, 28], "
                             "np.float32), 0.5, -3, 0.1)", "evaluations"),
    "nan_evaluations": ("return SearchResult(np.array([320, 240, 0, 50, 28], np.float32), "
                        "0.5, float('nan'), 0.1)", "evaluations"),
}


def _plugin(folder, name, body, init="pass"):
    path = folder / f"{name}.py"
    path.write_text(textwrap.dedent(f'''
        import numpy as np
        from agents import SearchAgent, SearchResult


        class Agent(SearchAgent):
            name = "{name}"

            def __init__(self):
                {init}

            def search(self, obs):
                {body}
    '''))
    return f"{path}:Agent"


def _good(folder):
    (folder / "good.py").write_text(GOOD)
    return f"{folder / 'good.py'}:Good"


CHEAP = ["--no-execute", "--objects", "cosmetic", "--seeds", "1"]


@pytest.mark.parametrize("kind", sorted(HOSTILE))
def test_a_broken_answer_is_an_agent_error_run_and_the_others_are_kept(tmp_path, kind):
    body, fragment = HOSTILE[kind]
    bad, good = _plugin(tmp_path, kind, body), _good(tmp_path)
    out = tmp_path / "out"
    assert compare_search.main([*CHEAP, "--agents", bad, good, "--out", str(out)]) == 0
    runs = {r["agent"]: r for r in load(out / "results.json")["runs"]}
    assert runs[bad]["failure"] == "agent_error" and fragment in runs[bad]["error"]
    assert runs[bad]["rectangle"] is None and runs[bad]["agent_seconds"] is None
    assert runs[good]["failure"] is None and runs[good]["rectangle"] == [320, 240, 0, 50, 28]
    assert f"{kind}: 1" in (out / "report.md").read_text()  # by its name


def test_the_benchmark_times_the_search_not_the_agent(tmp_path):
    liar = _plugin(tmp_path, "liar", "import time; time.sleep(0.3); return SearchResult("
                   "np.array([320, 240, 0, 50, 28], np.float32), 0.5, 7, 0.001)")
    out = tmp_path / "out"
    assert compare_search.main([*CHEAP, "--agents", liar, "--out", str(out)]) == 0
    run = load(out / "results.json")["runs"][0]
    assert run["seconds"] >= 0.3 and run["agent_seconds"] == 0.001


def test_failing_on_the_fourth_scene_costs_that_run_only(tmp_path):
    counter = tmp_path / "calls"
    body = (f"p = __import__('pathlib').Path({str(counter)!r}); "
            "n = int(p.read_text()) + 1 if p.exists() else 1; p.write_text(str(n))\n"
            "                if n == 5: raise ValueError('the fourth')\n"  # 1: the warm-up
            "                return SearchResult(np.array([320, 240, 0, 50, 28], np.float32),"
            " 0.5, 7, 0.1)")
    flaky = _plugin(tmp_path, "flaky", body)
    out = tmp_path / "out"
    assert compare_search.main(["--no-execute", "--objects", "cosmetic", "--seeds", "6",
                                "--agents", flaky, "--out", str(out)]) == 0
    runs = sorted(load(out / "results.json")["runs"], key=lambda r: r["seed"])
    assert [r["failure"] for r in runs] == [None, None, None, "agent_error", None, None]
    assert "the fourth" in runs[3]["error"]


def test_a_plugin_raising_in_init_on_a_later_scene_is_that_runs_error(tmp_path):
    counter = tmp_path / "built"
    init = (f"import pathlib; p = pathlib.Path({str(counter)!r}); n = int(p.read_text()) + 1 "
            "if p.exists() else 1; p.write_text(str(n))\n"
            "                if n == 3: raise RuntimeError('no third')")
    bad = _plugin(tmp_path, "late", "return SearchResult(np.array([320, 240, 0, 50, 28], "
                  "np.float32), 0.5, 7, 0.1)", init=init)
    out = tmp_path / "out"
    # Built once by the up-front check, then once per scene: the third build is seed 1's.
    assert compare_search.main(["--no-execute", "--objects", "cosmetic", "--seeds", "3",
                                "--agents", bad, "--out", str(out)]) == 0
    runs = sorted(load(out / "results.json")["runs"], key=lambda r: r["seed"])
    assert [r["failure"] for r in runs] == [None, "agent_error", None]
    assert "no third" in runs[1]["error"] and "building the agent" in runs[1]["error"]


@pytest.mark.parametrize("init, fragment", [("raise RuntimeError('never built')",
                                             "never built"),
                                            ("x = (", "never closed")])
def test_a_plugin_that_cannot_be_built_at_all_is_one_line(tmp_path, capsys, init, fragment):
    bad = _plugin(tmp_path, "broken", "return None", init=init)
    out = tmp_path / "out"
    assert compare_search.main([*CHEAP, "--agents", bad, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error:") and fragment in err and "Traceback" not in err
    assert len(err.splitlines()) == 1 and not out.exists()


def test_a_load_that_never_returns_stops_with_one_line(tmp_path, capsys):
    good = _good(tmp_path)
    hang = _plugin(tmp_path, "hang", "import time; time.sleep(30)")  # the warm-up hangs
    out = tmp_path / "out"
    t0 = time.perf_counter()
    assert compare_search.main([*CHEAP, "--seeds", "2", "--agents", good, hang,
                                "--search-timeout", "1", "--out", str(out)]) == 1
    assert time.perf_counter() - t0 < 25
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith("error:") and "hang.py" in err and "cosmetic, seed 0" in err
    assert "load()" in err and "--search-timeout" in err
    runs = load(out / "results.json")["runs"]
    # Nothing ran beside the abandoned thread; the good agent's runs are left for a resume.
    assert [(r["agent"], r["failure"], r["seconds"]) for r in runs] == [
        (hang, "agent_timeout", 1.0)]


def test_a_search_that_never_returns_stops_and_loses_no_other_run(tmp_path, capsys):
    (tmp_path / "state").mkdir()
    counter = tmp_path / "state" / "searches"  # not beside the plug-ins: their data
    body = (f"p = __import__('pathlib').Path({str(counter)!r}); "
            "n = int(p.read_text()) + 1 if p.exists() else 1; p.write_text(str(n))\n"
            "                if n > 1: __import__('time').sleep(30)  # 1: the warm-up\n"
            "                return SearchResult(np.array([320, 240, 0, 50, 28], np.float32),"
            " 0.5, 7, 0.1)")
    hang, good = _plugin(tmp_path, "stuck", body), _good(tmp_path)
    out = tmp_path / "out"
    argv = [*CHEAP, "--seeds", "2", "--search-timeout", "1", "--out", str(out)]
    assert compare_search.main([*argv, "--agents", hang, good]) == 1
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert "stuck.py" in err and "seed 0" in err and "search() did not return" in err
    runs = load(out / "results.json")["runs"]
    assert [(r["agent"], r["failure"]) for r in runs] == [(hang, "agent_timeout")]
    # A resume without it runs the good agent's every scene: none was lost.
    assert compare_search.main([*argv, "--agents", good]) == 0
    runs = load(out / "results.json")["runs"]
    assert sorted((r["agent"] == good, r["seed"]) for r in runs) == [
        (False, 0), (True, 0), (True, 1)]


@pytest.mark.slow
def test_clutter_rounds_record_an_agent_error_and_keep_the_others(tmp_path):
    bad, good = _plugin(tmp_path, "tuple", HOSTILE["tuple"][0]), _good(tmp_path)
    out = tmp_path / "out"
    assert compare_search.main(["--scene", "pile", "--quick", "--agents", bad, good,
                                "--out", str(out)]) == 0
    runs = {r["agent"]: r for r in load(out / "results.json")["runs"]}
    assert runs[bad]["ended"] == "agent_error" and runs[bad]["executed"] == 0
    assert "tuple" in runs[bad]["attempts"][0]["error"]
    assert runs[good]["ended"] != "agent_error" and runs[good]["executed"] >= 1


@pytest.mark.slow(first=True)  # a leaderboard run: start it before the short tests
def test_the_leaderboard_records_an_agent_error_and_ranks_by_the_benchmarks_clock(tmp_path):
    bad = _plugin(tmp_path, "nan_seconds", HOSTILE["nan_seconds"][0])
    out = tmp_path / "board"
    assert leaderboard.main(["--quick", "--suites", "paper", "--agents", bad,
                             "--out", str(out)]) == 0
    board = json.loads((out / "leaderboard.json").read_text())
    assert board["rows"]["paper"][bad]["agent_failures"] == 2
    runs = load(out / "paper" / "plain" / "results.json")["runs"]
    assert {r["failure"] for r in runs if r["agent"] == bad} == {"agent_error"}
    assert all(r["failure"] != "agent_error" for r in runs if r["agent"] == "global")
