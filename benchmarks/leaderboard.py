"""One row per agent over protocol v1's suites: the leaderboard.

    python -m benchmarks.leaderboard --agents global cascade pyramid-2 pyramid-3
    python -m benchmarks.leaderboard --agents pyramid-3 my_agent:MyAgent --suites paper
    python -m benchmarks.leaderboard --quick          # a smoke-size slice of every suite

Runs every part of the chosen suites (:mod:`benchmarks.protocol`) with compare_search's
runner into ``--out/<suite>/<part>/`` (its results.json, report.md and figures; resumable,
local or ``--backend ray``), then writes, into ``--out``:

* ``leaderboard.json``: per suite and agent the figures below, with the protocol version,
  the git commit, the command and the package versions;
* ``leaderboard.md``: a headline table (one row per agent) and one table per suite;
* ``leaderboard.png``: search time against success, a panel per suite.

Per agent and suite: single-object suites give lift success with its Wilson 95% interval,
clutter suites the grasp success rate (GSR) and declutter rate (DR) with theirs; the median
and interquartile range of search time (clutter: per executed attempt), the median
evaluations; the speed-up against global search (the ratio of median times over the same
scenes; clutter: of the first search of each round, the one every agent makes on the same
frame) with a bootstrap 95% interval (scenes resampled); and an exact McNemar test of its
lift outcomes against global search's on the same scenes (clutter: the first attempt's).
Global search is the reference, so it is always run (added if not named).

A rerun with the same ``--out`` resumes every part; a new agent runs only its own scenes
(each is reset from its seeds, so the others' records stand; its times are then taken in
another run than theirs). ``--quick`` runs the first two objects and one seed of every
single-object part and one 3-object round of every clutter part, into its own default
folder, and says so in the board.

Run time for the four shipped agents on the 2-core development VM: ``--quick`` 175 s (with
the machine shared; numba compiles in the first scene). The full board is 180 paper scenes
(about 4 minutes, as the default comparison), 300 unseen scenes (about 7-8 minutes) and 30
rounds each of pile and packed (about 10 minutes each): 35-45 minutes on a quiet machine.
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Literal

from benchmarks import compare_search, cornell, protocol, runner
from benchmarks.agent_calls import AGENT_FAILURES
from benchmarks.agent_specs import check_distinct, display_names, parse_agent_spec
from benchmarks.plots import speed_success_figure
from benchmarks.results import invocation, load
from benchmarks.stats import mcnemar_exact, median_iqr, speedup_interval, wilson_interval
from benchmarks.tables import cell, rate, table
from grasp_env.cli import names, parse, shared
from grasp_env.util.files import check_output_dir, write_atomically

REFERENCE = "global"
DEFAULT_OUT = "results/leaderboard"
QUICK_OUT = "results/leaderboard_quick"


@dataclass
class Config:
    """Every agent through protocol v1's suites, one row each (python -m benchmarks.leaderboard)."""

    agents: Annotated[tuple[str, ...], names("global cascade pyramid-2 pyramid-3",
                                             "SPEC [SPEC ...]")] = compare_search.DEFAULT_AGENTS
    """Agents: names, name:key=value,..., module:Class or path/to/file.py:Class (global
    search, the reference, is added if missing)."""
    suites: Annotated[tuple[str, ...], shared("suites", " ".join(protocol.SUITES))] = (
        tuple(protocol.SUITES))
    quick: bool = False
    """A smoke-size slice of every suite (not a result to cite)."""
    out: Annotated[Path | None, shared("out", f"{DEFAULT_OUT}; --quick: {QUICK_OUT}")] = None
    # --workers: on a busy or 2-core machine 1 is faster, and timings are fairest with 1.
    workers: Annotated[int, shared("workers", "1")] = 1
    search_timeout: Annotated[float, names(f"{compare_search.DEFAULT_SEARCH_TIMEOUT_S:g}",
                                           "SECONDS")] = compare_search.DEFAULT_SEARCH_TIMEOUT_S
    """A search that does not return within this is recorded as agent_timeout and the run
    stops (rerun to resume)."""
    backend: Annotated[Literal["local", "ray"], shared("backend", "local")] = "local"
    address: Annotated[str | None, shared("address", "a new local Ray instance")] = None
    evaluator: Annotated[str | None, names("paper", "SIZE|FILE|main=X,cascade=Y")] = None
    """The grid agents' evaluator (as compare_search's)."""
    robot: Annotated[str, shared("robot", "gantry")] = "gantry"  # in every suite

    def __post_init__(self):
        if self.out is None:
            self.out = Path(QUICK_OUT if self.quick else DEFAULT_OUT)
        if self.agents and REFERENCE not in self.agents:  # `--agents` alone: refused in check
            self.agents = (REFERENCE, *self.agents)

    def parts(self) -> list[tuple[str, protocol.Part, compare_search.Config]]:
        """``(suite, part, compare_search config)`` of every part to run, in order."""
        found = []
        for suite in protocol.suite_names(self.suites):
            for part in protocol.SUITES[suite]:
                options = {k: v for k, v in part.options(self.quick).items() if v is not None}
                config = compare_search.Config(
                    **options, agents=self.agents, suite=f"{suite}/{part.name}",
                    out=str(Path(self.out) / suite / part.name), workers=self.workers,
                    backend=self.backend, address=self.address, evaluator=self.evaluator,
                    search_timeout=self.search_timeout, robot=self.robot)
                found.append((suite, part, config))
        return found

    def check(self) -> None:
        if not str(self.out).strip():
            raise ValueError("--out must name a directory, got an empty string")
        if not self.suites:
            raise ValueError("--suites must name at least one suite")
        if not self.agents:
            raise ValueError("--agents names nothing: give at least one, or leave the option "
                             "out for the defaults")
        repeated = [s for i, s in enumerate(self.suites) if s in self.suites[:i]]
        if repeated:
            raise ValueError(f"--suites names {repeated[0]!r} twice")
        for spec in self.agents:
            parse_agent_spec(spec)
        check_distinct(self.agents)
        check_output_dir(self.out)
        for _, _, config in self.parts():
            config.check()


def _paired(runs: list[dict], key, value) -> dict:
    """``{agent: {key(run): value(run)}}``."""
    paired: dict = {}
    for r in runs:
        paired.setdefault(r["agent"], {})[key(r)] = value(r)
    return paired


def _versus(figures: dict, agent: str, times: dict, outcomes: dict) -> None:
    """Add the speed-up and McNemar test of ``agent`` against the reference to ``figures``,
    over the scenes both have."""
    base, mine = times.get(REFERENCE, {}), times.get(agent, {})
    shared = sorted(base.keys() & mine.keys(), key=str)
    if agent == REFERENCE or not shared:
        figures["speedup"] = None
        figures["mcnemar"] = None
        return
    interval = speedup_interval([base[k] for k in shared], [mine[k] for k in shared])
    figures["speedup"] = None if interval is None else dict(zip(("ratio", "low", "high"),
                                                                interval, strict=True))
    ref, own = outcomes.get(REFERENCE, {}), outcomes.get(agent, {})
    both = sorted(ref.keys() & own.keys(), key=str)
    test = mcnemar_exact([own[k] for k in both], [ref[k] for k in both])
    figures["mcnemar"] = {"scenes": test["pairs"], "agent_only": test["a_only"],
                          "reference_only": test["b_only"], "p_value": test["p_value"]}


def single_rows(runs: list[dict], agents) -> dict:
    """Per agent: lift success, time, evaluations, speed-up and McNemar (single objects)."""
    def scene(r):
        return r["object"], r["seed"]

    # Times are the benchmark's clock; runs an agent failed have none (they are failed lifts).
    answered = [r for r in runs if r["failure"] not in AGENT_FAILURES]
    times = _paired(answered, scene, lambda r: r["seconds"])
    outcomes = _paired(runs, scene, lambda r: bool(r["success"]))
    rows = {}
    for agent in agents:
        mine = [r for r in runs if r["agent"] == agent]
        timed = [r for r in mine if r["failure"] not in AGENT_FAILURES]
        executed = [r["success"] for r in mine if r["success"] is not None]
        lifted = sum(executed)
        figures = {
            "scenes": len(mine),
            "lift_success": lifted / len(executed) if executed else None,
            "lift_success_ci": wilson_interval(lifted, len(executed)),
            "seconds": median_iqr([r["seconds"] for r in timed]),
            "evaluations_median": (median_iqr([r["evaluations"] for r in timed]) or [None])[0],
            "agent_failures": len(mine) - len(timed),
        }
        _versus(figures, agent, times, outcomes)
        rows[agent] = figures
    return rows


def clutter_rows(runs: list[dict], agents) -> dict:
    """Per agent: GSR, DR, time per attempt, evaluations, first-search speed-up, McNemar."""
    def first(r):
        return r["attempts"][0]

    def answered(attempt):
        return attempt["failure"] not in AGENT_FAILURES

    times = _paired([r for r in runs if answered(first(r))], lambda r: r["seed"],
                    lambda r: first(r)["seconds"])
    outcomes = _paired(runs, lambda r: r["seed"], lambda r: bool(first(r)["success"]))
    rows = {}
    for agent in agents:
        mine = [r for r in runs if r["agent"] == agent]
        timed = [a for r in mine for a in r["attempts"] if answered(a)]
        attempts = [a for a in timed if a["executed"]] or timed
        executed = sum(r["executed"] for r in mine)
        successes = sum(r["successes"] for r in mine)
        objects = sum(r["n_objects"] for r in mine)
        figures = {
            "rounds": len(mine),
            "grasp_success_rate": successes / executed if executed else None,
            "grasp_success_ci": wilson_interval(successes, executed),
            "declutter_rate": successes / objects if objects else None,
            "declutter_ci": wilson_interval(successes, objects),
            "seconds": median_iqr([a["seconds"] for a in attempts]),
            "evaluations_median": (median_iqr([a["evaluations"] for a in attempts])
                                   or [None])[0],
            "agent_failures": sum(r["ended"] in AGENT_FAILURES for r in mine),
        }
        _versus(figures, agent, times, outcomes)
        rows[agent] = figures
    return rows


def suite_rows(parts: list[compare_search.Config]) -> tuple[dict, list[dict]]:
    """One suite's rows from its parts' results.json (each validated on load), over the
    scenes every agent has run, and the parts' invocations."""
    pooled, invocations = [], []
    for config in parts:
        payload = load(Path(config.out) / "results.json")
        keys = (config.scene,) if config.clutter else config.object_names()
        shown, _ = runner.select_runs(payload["runs"], keys, config.agents,
                                      range(*config.seed_range))
        pooled += [r | {"object": f"{config.suite}|{r.get('object')}"} if not config.clutter
                   else r | {"seed": (config.suite, r["seed"])} for r in shown]
        invocations.append(payload["invocations"][-1] | {"versions": payload["config"][
            "versions"], "suite": config.suite})
    rows = (clutter_rows if parts[0].clutter else single_rows)(pooled, parts[0].agents)
    for agent in parts[0].agents:
        rows[agent]["cornell"] = cornell.agreement(pooled, agent)
    return rows, invocations


def _speedup_text(figures, agent: str = REFERENCE) -> str:
    s = figures.get("speedup")
    if s is None:  # the reference, or an agent with no timed scene in common with it
        return "ref." if agent == REFERENCE else "n/a"
    return f"{s['ratio']:.1f}x [{s['low']:.1f}, {s['high']:.1f}]"


def _mcnemar_text(figures, agent: str = REFERENCE) -> str:
    m = figures.get("mcnemar")
    if m is None:
        return "ref." if agent == REFERENCE else "n/a"
    return f"+{m['agent_only']} / -{m['reference_only']}, p = {m['p_value']:.2g}"


def _success(figures) -> str:
    if "lift_success" in figures:
        return rate(figures["lift_success"], figures["lift_success_ci"])
    return (f"{rate(figures['grasp_success_rate'], figures['grasp_success_ci'])} / "
            f"{rate(figures['declutter_rate'], figures['declutter_ci'])}")


def markdown(board: dict) -> str:
    """leaderboard.md from leaderboard.json's content."""
    suites, agents = board["suites"], board["agents"]
    lines = [f"# Leaderboard, protocol v{board['protocol_version']}"
             + (" (--quick: a smoke-size slice, not a result)" if board["quick"] else ""), "",
             "Every agent on the same scenes of each suite (`benchmarks/protocol.py`); success "
             "with Wilson 95% intervals (single objects: lift success; clutter: GSR / DR); "
             "speed-up against global search with a bootstrap 95% interval (clutter: the "
             "first search of each round); McNemar: scenes only this agent lifted (+) and only "
             "global search lifted (-), exact two-sided p (clutter: the first attempt). "
             f"Command `{board['command']}`, git {(board['git_commit'] or '?')[:10]}, "
             f"MuJoCo {board['versions'].get('mujoco', '?')}, torch "
             f"{board['versions'].get('torch', '?')}, {board['machine']}.", "",
             "## Headline", ""]
    header = ["agent", *[f"{s} success" for s in suites], *[f"{s} speed-up" for s in suites]]
    names = board.get("names", {})
    rows = [[names.get(agent, agent), *[_success(board["rows"][s][agent]) for s in suites],
             *[_speedup_text(board["rows"][s][agent], agent) for s in suites]]
            for agent in agents]
    lines += [table(rows, header), "", "![search time against success](leaderboard.png)", ""]
    for suite in suites:
        parts = ", ".join(f"[{p}]({suite}/{p}/report.md)" for p in board["parts"][suite])
        lines += [f"## {suite}", "", f"Parts: {parts}.", ""]
        rows = []
        for agent in agents:
            f = board["rows"][suite][agent]
            seconds = f["seconds"]
            rows.append([names.get(agent, agent), str(f.get("scenes", f.get("rounds"))),
                         _success(f),
                         "n/a" if seconds is None else
                         f"{seconds[0]:.4f} [{seconds[1]:.4f}, {seconds[2]:.4f}]",
                         cell(f["evaluations_median"], "{:,.0f}"), _speedup_text(f, agent),
                         _mcnemar_text(f, agent), str(f.get("agent_failures", 0))])
        clutter = "grasp_success_rate" in board["rows"][suite][agents[0]]
        lines += [table(rows, ["agent", "rounds" if clutter else "scenes",
                               "GSR / DR" if clutter else "lift success",
                               "search s, median [IQR]" + (" per attempt" if clutter else ""),
                               "evaluations, median", "speed-up vs global",
                               "McNemar vs global", "runs the agent failed"]), ""]
    renamed = [f"`{label}` is `{spec}`" for spec, label in names.items() if label != spec]
    if renamed:
        lines += [f"Plug-in agents: {'; '.join(renamed)}. A run the agent failed (it raised, "
                  "broke the SearchResult contract or timed out) is a failed grasp with no "
                  "time: times are the benchmark's clock around search().", ""]
    lines += ["## The Cornell rectangle metric against lift", "",
              "Each executed rectangle judged by the rectangle metric (Jaccard > 25 %, angle < "
              "30 degrees against the env's reference rectangles of the frame): the share it "
              "calls correct, and how well that predicts a lift (precision and recall of "
              "metric-correct for lifted; lifts called wrong = 1 - recall). Clutter: every "
              "executed attempt.", ""]
    lines += [cornell.markdown_rows({f"{suite}: {agent}": board["rows"][suite][agent].get(
        "cornell", cornell.agreement([], agent)) for suite in suites for agent in agents},
        "suite: agent"), ""]
    return "\n".join(lines)


def figure_panels(board: dict) -> dict:
    """The speed-versus-success plot's points, a panel per suite."""
    panels = {}
    for suite in board["suites"]:
        points = []
        for agent in board["agents"]:
            f = board["rows"][suite][agent]
            key = "lift_success" if "lift_success" in f else "grasp_success_rate"
            interval = f["lift_success_ci" if key == "lift_success" else "grasp_success_ci"]
            if f["seconds"] is None or f[key] is None:
                continue
            points.append({"agent": board.get("names", {}).get(agent, agent),
                           "seconds": f["seconds"],
                           "success": (f[key], *interval),
                           "label": "lift success" if key == "lift_success" else "GSR"})
        panels[suite] = points
    return panels


def main(argv=None) -> int:
    config = parse(Config, argv)
    parts = config.parts()
    for _, _, part_config in parts:
        status = runner.run(part_config, argv, module="benchmarks.leaderboard")
        if status != 0:
            return status
    rows, invocations = {}, {}
    for suite in config.suites:
        rows[suite], invocations[suite] = suite_rows([c for s, _, c in parts if s == suite])
    this = invocation("benchmarks.leaderboard", None if argv is None else list(argv))
    board = {"protocol_version": protocol.PROTOCOL_VERSION, "quick": config.quick,
             "suites": list(config.suites), "agents": list(config.agents),
             "names": display_names(config.agents),
             "parts": {s: [p.name for t, p, _ in parts if t == s] for s in config.suites},
             "command": this["command"], "git_commit": this["git_commit"],
             "git_dirty": this["git_dirty"], "machine": this["machine"],
             "versions": invocations[config.suites[0]][0]["versions"], "rows": rows,
             "part_invocations": invocations}
    out = Path(config.out)
    write_atomically(out / "leaderboard.json", json.dumps(board, indent=1))
    text = markdown(board)
    write_atomically(out / "leaderboard.md", text)
    speed_success_figure(out / "leaderboard.png", figure_panels(board),
                         f"protocol v{protocol.PROTOCOL_VERSION}"
                         + (" (--quick slice)" if config.quick else ""))
    print(text.split("## Headline", 1)[1].split("![", 1)[0].strip())
    print(f"\nwrote {out / 'leaderboard.json'}, {out / 'leaderboard.md'} and "
          f"{out / 'leaderboard.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
