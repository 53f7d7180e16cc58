"""The tables and figure of :mod:`benchmarks.robot_report`: the robots side by side.

Per part and agent, from each robot's results.json (validated on load, over the scenes
every agent ran; the figures are :func:`benchmarks.leaderboard.suite_rows`'s): success with
its Wilson 95% interval, the exact McNemar test of each robot against the first on the same
scenes (single objects: the lift; clutter: the first attempt of the round), the failures by
the env's reason, and the median search time. The env's own reset and step times come from
:func:`benchmarks.env_speed.measure`, the robots one after the other in this process.
"""

from __future__ import annotations

import json
from collections import Counter
from dataclasses import replace
from pathlib import Path

import numpy as np

from benchmarks import env_speed, protocol, runner
from benchmarks.leaderboard import suite_rows
from benchmarks.plots import OTHER_COLOURS, _pyplot
from benchmarks.results import invocation, load
from benchmarks.stats import mcnemar_exact
from benchmarks.tables import cell, rate, table
from grasp_env.tasks.base import Failure
from grasp_env.util.files import write_atomically

ALWAYS_COUNTED = (Failure.UNREACHABLE.value, Failure.ARM_COLLISION.value, Failure.TOO_WIDE.value)
"""Reasons given a column even at zero: what an arm adds, and what the hand-aware search
should never answer."""

PROTOCOL_SEEDS = {"paper": protocol.SUITES["paper"][0].seeds,
                  "unseen": protocol.SUITES["unseen"][0].seeds,
                  "unseen-randomized": protocol.SUITES["unseen"][1].seeds,
                  "pile": protocol.SUITES["pile"][0].seeds}


def _shown(config) -> list[dict]:
    """The runs the part's report covers: every agent's, on the scenes all of them ran."""
    payload = load(Path(config.out) / "results.json")
    keys = (config.scene,) if config.clutter else config.object_names()
    shown, _ = runner.select_runs(payload["runs"], keys, config.agents,
                                  range(*config.seed_range))
    return shown


def _outcomes(runs: list[dict], agent: str) -> dict:
    """``{(object, seed): lifted}`` of ``agent`` (clutter: the round's first attempt)."""
    return {(r.get("object"), r["seed"]): bool(r["attempts"][0]["success"] if "attempts" in r
                                               else r["success"])
            for r in runs if r["agent"] == agent}


def _failures(runs: list[dict], agent: str) -> Counter:
    """The failure reasons of ``agent``'s executed or refused grasps, counted."""
    found = Counter()
    for r in runs:
        if r["agent"] != agent:
            continue
        for attempt in r.get("attempts", [r]):
            if attempt["failure"] is not None:
                found[attempt["failure"]] += 1
    return found


def _per_object(runs: list[dict]) -> dict:
    """``{object: [lifts, runs]}`` over every agent's runs (single objects)."""
    found: dict = {}
    for r in runs:
        counts = found.setdefault(r["object"], [0, 0])
        counts[0] += bool(r["success"])
        counts[1] += 1
    return found


def gather(parts: list) -> dict:
    """``{part: {"robots": [...], "agents": [...], "rows": {robot: {agent: figures}},
    "failures": {robot: {agent: Counter}}, "versus": {robot: {agent: McNemar}}, "seeds",
    "clutter"}}`` from the parts' folders."""
    found: dict = {}
    for name, robot, config in parts:
        entry = found.setdefault(name, {"robots": [], "agents": list(config.agents),
                                        "rows": {}, "failures": {}, "runs": {},
                                        "seeds": config.seed_range, "clutter": config.clutter,
                                        "look": config.randomize,
                                        "objects": len(config.object_names())
                                        if not config.clutter else None})
        entry["robots"].append(robot)
        entry["rows"][robot], _ = suite_rows([replace(config, suite=name)])
        runs = _shown(config)
        entry["runs"][robot] = runs
        entry["failures"][robot] = {a: _failures(runs, a) for a in config.agents}
        if not config.clutter:
            entry.setdefault("objects_lifted", {})[robot] = _per_object(runs)
    for entry in found.values():
        first = entry["robots"][0]
        entry["versus"] = {}
        for robot in entry["robots"][1:]:
            entry["versus"][robot] = {}
            for agent in entry["agents"]:
                base = _outcomes(entry["runs"][first], agent)
                mine = _outcomes(entry["runs"][robot], agent)
                both = sorted(base.keys() & mine.keys(), key=str)
                entry["versus"][robot][agent] = mcnemar_exact([mine[k] for k in both],
                                                              [base[k] for k in both])
        del entry["runs"]
    return found


def _success(figures: dict, clutter: bool) -> tuple[float | None, tuple | None]:
    if clutter:
        return figures["grasp_success_rate"], figures["grasp_success_ci"]
    return figures["lift_success"], figures["lift_success_ci"]


def _seeds_text(name: str, entry: dict) -> str:
    low, high = entry["seeds"]
    count = high - low
    if entry["clutter"]:
        text = f"{count} rounds ({low}-{high - 1}) of 5 test-split objects"
    else:
        look = "plain" if entry["look"] == "none" else f"randomized ({entry['look']})"
        text = f"{count} seeds ({low}-{high - 1}) x {entry['objects']} objects, {look} look"
    full = PROTOCOL_SEEDS.get(name)
    if full is not None and count < full:
        text += f", fewer than protocol v1's {full}"
    return text


def markdown(board: dict, speed: dict, repeats: int, command: str, commit: str | None,
             machine: str, quick: bool = False) -> str:
    robots = list(dict.fromkeys(r for e in board.values() for r in e["robots"]))
    first = robots[0]
    lines = [f"# The robots side by side: {' and '.join(robots)}", "",
             "The same scenes for every robot (an object's pose is drawn from the scene's seed, "
             "whoever grasps it); success with Wilson 95% intervals; McNemar: scenes only this "
             f"robot lifted (+) and only the {first} lifted (-), exact two-sided p (clutter: "
             "the first attempt of each round). "
             f"Command `{command}`, git {(commit or '?')[:10]}, {machine}. "
             "Times are of one shared machine: compare them as ratios."
             + (" A --quick smoke slice, not a result to cite." if quick else ""), "",
             "![success by robot](robots.png)", "", "## Success", ""]
    header = ["part", "agent", *[f"{r} success" for r in robots],
              *[f"{r} - {first}" for r in robots[1:]],
              *[f"McNemar {r} vs {first}" for r in robots[1:]]]
    rows = []
    for name, entry in board.items():
        for agent in entry["agents"]:
            values = [_success(entry["rows"][r][agent], entry["clutter"]) for r in robots]
            base = values[0][0]
            deltas = ["n/a" if v is None or base is None else f"{100 * (v - base):+.1f} pts"
                      for v, _ in values[1:]]
            tests = [entry["versus"][r][agent] for r in robots[1:]]
            rows.append([name, agent, *[rate(v, ci) for v, ci in values], *deltas,
                         *[f"+{t['a_only']} / -{t['b_only']}, p = {t['p_value']:.2g}"
                           for t in tests]])
    lines += [table(rows, header), ""]
    lines += ["Scenes: " + "; ".join(
        f"{name}: {_seeds_text(name, e)}"
        + (" (grasp success rate over the executed attempts)" if e["clutter"] else "")
        for name, e in board.items()) + ".", ""]
    found = {k for e in board.values() for r in e["failures"].values() for c in r.values()
             for k in c}
    order = [f.value for f in Failure]  # the env's reasons in its order, then the runner's
    reasons = sorted(found | set(ALWAYS_COUNTED),
                     key=lambda k: (order.index(k) if k in order else len(order), k))
    lines += ["## Failures by reason", "",
              "Every failed attempt counted by the env's reason (`unreachable`: no joint "
              "configuration for the pose; `arm_collision`: a link other than the fingers "
              "touched the table or an object; clutter rounds count every attempt).", ""]
    rows = [[name, agent, robot, *[str(e["failures"][robot][agent].get(k, 0)) for k in reasons]]
            for name, e in board.items() for agent in e["agents"] for robot in e["robots"]]
    lines += [table(rows, ["part", "agent", "robot", *[f"`{k}`" for k in reasons]]), ""]
    clutter = [(name, e) for name, e in board.items() if e["clutter"]]
    if clutter:
        lines += ["## Clutter rounds", "", "Declutter rate: objects removed by grasping over "
                  "the objects on the table, with its Wilson 95% interval.", ""]
        rows = [[name, agent, robot, str(f["rounds"]), rate(f["declutter_rate"],
                                                             f["declutter_ci"])]
                for name, e in clutter for agent in e["agents"] for robot in e["robots"]
                for f in [e["rows"][robot][agent]]]
        lines += [table(rows, ["part", "agent", "robot", "rounds", "declutter rate"]), ""]
    lines += ["## Per object", "",
              "Lifts over runs of every agent of the part together (single-object parts):", ""]
    rows = [[name, f"`{obj}`", *[
        "{}/{}".format(*e["objects_lifted"][r][obj]) if obj in e["objects_lifted"][r] else "n/a"
        for r in robots]] for name, e in board.items() if "objects_lifted" in e
        for obj in e["objects_lifted"][first]]
    lines += [table(rows, ["part", "object", *robots]), ""]
    lines += ["## Time", "", "Search seconds, median [IQR] (clutter: per executed attempt):", ""]
    rows = []
    for name, e in board.items():
        for agent in e["agents"]:
            cells = []
            for robot in robots:
                s = e["rows"][robot][agent]["seconds"]
                cells.append("n/a" if s is None else
                             f"{s[0]:.3f} [{s[1]:.3f}, {s[2]:.3f}]")
            rows.append([name, agent, *cells])
    lines += [table(rows, ["part", "agent", *robots]), ""]
    if not speed:
        return "\n".join(lines)
    lines += [f"The env's own time, median of {repeats} episodes of the flashlight "
              "(benchmarks.env_speed, the robots one after the other; the step executes the "
              "reference grasp: approach, descent, close, lift):", ""]
    rows = [[label, *[cell(speed[r][key], "{:.0f} ms") for r in robots],
             *[cell(speed[r][key] / speed[first][key], "{:.1f}x") for r in robots[1:]]]
            for label, key in (("reset (settle + RGB-D)", "reset_ms"),
                               ("step (the grasp)", "step_ms"))]
    lines += [table(rows, ["figure", *robots, *[f"{r} / {first}" for r in robots[1:]]]), ""]
    return "\n".join(lines)


def figure(path: Path, board: dict) -> None:
    """Success per part and agent, a bar per robot with its Wilson interval."""
    plt = _pyplot()
    groups = [(name, agent) for name, e in board.items() for agent in e["agents"]]
    robots = list(dict.fromkeys(r for e in board.values() for r in e["robots"]))
    fig, ax = plt.subplots(figsize=(max(6.0, 0.75 * len(groups)) + 1.6, 3.8))
    width = 0.8 / len(robots)
    x = np.arange(len(groups))
    for i, robot in enumerate(robots):
        values, low, high = [], [], []
        for name, agent in groups:
            rate_, ci = _success(board[name]["rows"][robot][agent], board[name]["clutter"])
            values.append(np.nan if rate_ is None else rate_)
            low.append(0.0 if ci is None else max(0.0, rate_ - ci[0]))
            high.append(0.0 if ci is None else max(0.0, ci[1] - rate_))
        ax.bar(x + (i - (len(robots) - 1) / 2) * width, values, width, label=robot,
               yerr=[low, high], capsize=2, color=np.array(OTHER_COLOURS[i % 4]) / 255,
               edgecolor="black", linewidth=0.4, error_kw={"linewidth": 0.8})
    ax.set_xticks(x, [f"{name}\n{agent.replace(':evaluator=', ' ')}" for name, agent in groups],
                  fontsize=7, rotation=30, ha="right")
    ax.set_ylabel("lift success (pile: GSR), Wilson 95%", fontsize=8)
    ax.set_ylim(0, 1.05)
    ax.grid(True, axis="y", alpha=0.3)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_report(config, parts: list, argv) -> None:
    """report.md, robots.json and robots.png of ``parts`` into ``config.doc``."""
    board = gather(parts)
    speed = {robot: env_speed.measure("flashlight", config.speed_repeats, robot=robot)
             for robot in config.robots} if config.speed_repeats else {}
    this = invocation("benchmarks.robot_report", None if argv is None else list(argv))
    doc = Path(config.doc)
    doc.mkdir(parents=True, exist_ok=True)
    text = markdown(board, speed, config.speed_repeats, this["command"], this["git_commit"],
                    this["machine"], config.quick)
    write_atomically(doc / "report.md", text)
    payload = {"command": this["command"], "git_commit": this["git_commit"],
               "machine": this["machine"], "quick": config.quick, "speed": speed,
               "parts": board}
    write_atomically(doc / "robots.json", json.dumps(payload, indent=1, default=list))
    figure(doc / "robots.png", board)
    print(text.split("## Failures", 1)[0])
    print(f"wrote {doc / 'report.md'}, {doc / 'robots.json'} and {doc / 'robots.png'}")
