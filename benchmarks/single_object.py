"""The single-object protocol: every agent searches the same scene, its rectangle is executed
for lift success; and its report (the paper's Tables III-V, lift success, figures).

For every (object, seed) the env is reset once; every agent searches the *same* observation
and its rectangle is executed on the same settled scene (the simulator state is restored
between agents; a rectangle another agent already executed on the scene shares that
execution's outcome, the same bit for bit). A search that finds nothing
(``SearchResult.found`` false) is a failed lift, ``failure: "nothing_found"``, not executed.
Agents are built afresh for every scene (evaluators loaded and kernels compiled before the
clock starts) and reset with the scene's :func:`episode_seed`, so a resumed or multi-worker
run records what a fresh one does.
"""

from __future__ import annotations

import re
import statistics
import zlib
from pathlib import Path

import numpy as np

from benchmarks import agent_calls, plots
from benchmarks import paper_figures as paper
from benchmarks.cornell import cornell_correct, report_section
from benchmarks.results import sealed
from benchmarks.stats import wilson_interval
from benchmarks.tables import cell, rate, table


def episode_seed(key: str, seed: int) -> int:
    """The seed agents are reset with on scene ``(key, seed)`` (key: the object, or the
    clutter scene kind): a checksum of both, the same in every process (unlike ``hash``)."""
    return zlib.crc32(f"{key}/{seed}".encode())


def finite_or_none(value) -> float | None:
    """A score for results.json: JSON has no NaN, so an absent score is null."""
    value = float(value)
    return value if np.isfinite(value) else None


def video_path(out: Path, obj: str, spec: str, seed: int) -> Path:
    """Where ``--video`` writes a run: always inside ``out/videos``, even for an object given
    as a mesh path or an agent argument holding one (``/`` and the like become ``_``)."""
    return Path(out) / "videos" / re.sub(r"[^A-Za-z0-9._-]", "_", f"{obj}__{spec}__{seed}.mp4")


def run_scene(env, agents: dict, obj: str, seed: int, execute: bool, out: Path, video: bool,
              timeout: float | None = None) -> tuple[list[dict], dict, str | None]:
    """All agents on one scene; returns the run records, the image with rectangles and, if a
    search timed out, the line to stop the command with (the agents after it do not run:
    a resume runs them). ``agents``: :func:`benchmarks.agent_calls.build`'s."""
    obs, reset_info = env.reset(seed=seed)
    runs, drawn, stopped = [], {}, None
    # An execution is a function of the scene's restored state and the rectangle alone
    # (every agent's grasp starts from the frame's state), so an agent answering a
    # rectangle another has already executed on this scene shares its outcome, bit for
    # bit, instead of running the same physics again (a video still films every run).
    executed: dict[bytes, dict] = {}
    for spec, agent in agents.items():
        try:
            call = agent_calls.search(agent, obs, env.action_space, timeout,
                                      episode_seed(obj, seed), hand=reset_info["hand"])
        except agent_calls.SearchTimedOut as timeout_error:
            call = timeout_error.call
            stopped = f"agent {spec!r} on {obj}, seed {seed}: {call.error}"
        result = call.result
        found = result is not None and bool(result.found)
        rect = np.asarray(result.rectangle, dtype=np.float32) if found else None
        record = {
            "scene": "single",
            "object": obj,
            "agent": spec,
            "seed": seed,
            "seconds": call.seconds,
            "agent_seconds": call.agent_seconds,
            "evaluations": 0 if result is None else int(result.evaluations),
            "score": None if result is None else finite_or_none(result.score),
            "success": None,
            "lift_height": None,
            "rectangle": [float(v) for v in rect] if found else None,
            "failure": call.failure,
            "error": call.error,
            "cornell_correct": cornell_correct(env, rect) if found else None,
        }
        if result is None:  # the agent failed: a failed lift if lifts count, not executed
            record.update(success=False if execute else None)
        elif not found:
            # Its rectangle (NaN) means nothing: not executed, a failed lift if lifts count.
            record.update(success=False if execute else None, failure="nothing_found")
        elif execute:
            if video or rect.tobytes() not in executed:
                executed[rect.tobytes()] = env.unwrapped.execute_rectangle(rect)
            info = executed[rect.tobytes()]
            record.update(success=bool(info["success"]), lift_height=float(info["lift_height"]),
                          failure=info["failure"])
            if video:
                _save_video(env.render(), video_path(out, obj, spec, seed),
                            env.metadata["render_fps"])
        runs.append(sealed(record))
        if found:
            drawn[spec] = rect
        if stopped:
            break
    return runs, {"rgb": obs["rgb"], "rectangles": drawn}, stopped


def _save_video(frames, path: Path, fps: float) -> None:
    """Every frame of the grasp (the env records them during ``step``) as an H.264 MP4,
    which browsers play (the ``video`` extra)."""
    from grasp_env.video import write_video

    if frames:
        write_video(frames, path, fps=fps)


# Per process: one env per object, built once and reused for every scene (compiling a
# scene is far costlier than a search). Agents are built afresh and reset for every scene,
# so an agent with state (a random one) gives the same result whatever ran before it: a
# resumed or multi-worker run equals a fresh one.
_WORKER_STATE: dict = {}


def scene_task(payload):
    """Run agents on one (object, seed) scene: the worker entry point. ``payload`` is
    ``(config, (object, seed), out, video, specs)``: a compare_search ``Config`` and the agent
    specs (of ``config.agents``) the scene lacks runs of."""
    config, (obj, seed), out, video, specs = payload
    from grasp_env.env import PyramidGraspEnv

    key = (config.depth_noise, config.randomize, config.robot, video)
    if key not in _WORKER_STATE:
        _WORKER_STATE.clear()
        _WORKER_STATE[key] = {}
    envs = _WORKER_STATE[key]
    # Built and loaded before any clock starts.
    agents = agent_calls.build(specs, config.evaluator, config.search_timeout)
    if obj not in envs:
        envs[obj] = PyramidGraspEnv(object=obj, depth_noise=config.depth_noise,
                                    render_mode="rgb_array_list" if video else None,
                                    randomize=config.randomize, robot=config.robot)
    return run_scene(envs[obj], agents, obj, seed, config.execute, Path(out), video,
                     config.search_timeout)


def first_frame(obj: str, seed: int, depth_noise: str, randomize: str,
                robot: str = "gantry") -> np.ndarray:
    """Scene ``(obj, seed)``'s colour image re-rendered (no search), for a resumed run that
    did not play that scene itself."""
    from grasp_env.env import PyramidGraspEnv

    env = PyramidGraspEnv(object=obj, depth_noise=depth_noise, randomize=randomize, robot=robot)
    obs, _ = env.reset(seed=seed)
    env.close()
    return obs["rgb"]


def rectangles_at(runs: list[dict], obj: str, seed: int, agents) -> dict:
    """``{agent: rectangle}`` recorded on scene ``(obj, seed)`` (a search that found nothing
    drew nothing)."""
    return {r["agent"]: np.array(r["rectangle"]) for r in runs
            if r["object"] == obj and r["seed"] == seed and r["agent"] in agents
            and r["rectangle"] is not None}


# -- figures -------------------------------------------------------------------------------


def summarize(runs: list[dict]) -> dict:
    """``{agent: {object: figures}}``: median seconds (and IQR) and evaluations, mean score,
    lifts (``successes`` of ``executed``, ``success_rate``), the number of runs ``n`` and of
    ``agent_failures`` (runs the agent failed or timed out on: failed lifts, left out of the
    time and evaluation figures, which are None when every run failed)."""
    summary: dict = {}
    for r in runs:
        summary.setdefault(r["agent"], {}).setdefault(r["object"], []).append(r)
    for per_object in summary.values():
        for obj, rs in per_object.items():
            executed = [x["success"] for x in rs if x["success"] is not None]
            scores = [x["score"] for x in rs if x["score"] is not None]
            answered = [x for x in rs if x["failure"] not in agent_calls.AGENT_FAILURES]
            seconds = [x["seconds"] for x in answered]
            if len(seconds) > 1:
                q1, _, q3 = statistics.quantiles(seconds, n=4)
            else:
                q1 = q3 = seconds[0] if seconds else None
            per_object[obj] = {
                "seconds_median": statistics.median(seconds) if seconds else None,
                "seconds_iqr": [q1, q3] if seconds else None,
                "successes": sum(bool(x) for x in executed),
                "executed": len(executed),
                "evaluations_median": (statistics.median(x["evaluations"] for x in answered)
                                       if answered else None),
                # Over the searches that scored their answer (nothing-found and unscored
                # plug-ins' answers have no score).
                "score_mean": statistics.fmean(scores) if scores else None,
                "score_sd": statistics.stdev(scores) if len(scores) > 1 else None,
                "success_rate": statistics.fmean(executed) if executed else None,
                "n": len(rs),
                "agent_failures": len(rs) - len(answered),
            }
    return summary


def _metric_table(summary, objects, agents, key, fmt, paper_table=None) -> str:
    header = ["object"] + agents
    paper_cols = ["global", "cascade", "pyramid-3"] if paper_table else []
    header += [f"paper {c}" for c in paper_cols]
    rows = []
    for obj in objects:
        row = [obj] + [cell(summary.get(a, {}).get(obj, {}).get(key), fmt) for a in agents]
        figures = paper_table.get(obj, {}) if paper_table else {}
        row += [cell(figures.get(c), fmt) for c in paper_cols]
        rows.append(row)
    return table(rows, header)


def _spread_table(summary, objects, agents, key, spread, fmt) -> str:
    """``key`` with its spread per object and agent: an IQR pair or a standard deviation."""
    rows = []
    for obj in objects:
        row = [obj]
        for a in agents:
            s = summary.get(a, {}).get(obj, {})
            value, extra = s.get(key), s.get(spread)
            if value is None:
                row.append("n/a")
            elif isinstance(extra, list):
                row.append(f"{fmt.format(value)} [{fmt.format(extra[0])}, "
                           f"{fmt.format(extra[1])}]")
            else:
                row.append(fmt.format(value) + (f" ± {fmt.format(extra)}" if extra else ""))
        rows.append(row)
    return table(rows, ["object", *agents])


def _lift_table(summary, objects, agents) -> str:
    """Lift success with Wilson intervals per object, and pooled over the objects."""
    rows = []
    for obj in [*objects, None]:
        row = [obj or "all objects"]
        for agent in agents:
            per = summary.get(agent, {})
            cells = [per.get(obj)] if obj else [per.get(o) for o in objects]
            cells = [c for c in cells if c and c.get("executed")]
            lifted = sum(c["successes"] for c in cells)
            executed = sum(c["executed"] for c in cells)
            interval = wilson_interval(lifted, executed)
            row.append(rate(lifted / executed if executed else None, interval))
        rows.append(row)
    return table(rows, ["object", *agents])


def _evaluator_text(record) -> str:
    if not record:
        return "paper"
    stages = {k: v for k, v in record.items() if k != "files"}
    return ", ".join(f"{k} {v}" for k, v in stages.items()) or "paper"


def _speedup_table(summary, objects, agents) -> str:
    base = "global" if "global" in agents else None
    if base is None:
        return "_(no `global` agent in this run: no speed-ups)_"
    others = [a for a in agents if a != base]
    rows, ratios = [], {a: [] for a in others}
    for obj in objects:
        ref = summary.get(base, {}).get(obj, {})
        row = [obj]
        for a in others:
            s = summary.get(a, {}).get(obj, {})
            if not s or not ref or not s["seconds_median"] or ref["seconds_median"] is None:
                row.append("n/a")
                continue
            t = ref["seconds_median"] / s["seconds_median"]
            e = ref["evaluations_median"] / max(s["evaluations_median"], 1)
            ratios[a].append((t, e))
            row.append(f"{t:.1f}x time, {e:.1f}x evals")
        figures = paper.SEARCH_SECONDS.get(obj)
        row.append(f"{figures['global'] / figures['pyramid-3']:.1f}x" if figures else "n/a")
        rows.append(row)
    med = ["**median**"]
    for a in others:
        if ratios[a]:
            t, e = np.median(np.array(ratios[a]), axis=0)
            med.append(f"**{t:.1f}x time, {e:.1f}x evals**")
        else:
            med.append("n/a")
    med.append("3.1x-12.2x")
    rows.append(med)
    return table(
        rows, ["object"] + [f"{a} vs global" for a in others] + ["paper pyramid-3 vs global (time)"]
    )


def _layers_table(summary, objects, agents) -> str:
    two = next((a for a in agents if plots.paper_key(a) == "pyramid-2"), None)
    three = next((a for a in agents if plots.paper_key(a) == "pyramid-3"), None)
    if not (two and three):
        return "_(needs both pyramid-2 and pyramid-3 in the run)_"
    rows = []
    for obj in objects:
        s2, s3 = summary.get(two, {}).get(obj, {}), summary.get(three, {}).get(obj, {})
        p = paper.LAYERS.get(obj)
        rows.append([
            obj,
            cell(s2.get("seconds_median"), "{:.4f}"),
            cell(s3.get("seconds_median"), "{:.4f}"),
            cell(s2.get("score_mean"), "{:.2f}"),
            cell(s3.get("score_mean"), "{:.2f}"),
            cell(s2.get("success_rate"), "{:.0%}"),
            cell(s3.get("success_rate"), "{:.0%}"),
            f"{p['time'][0]:.2f} / {p['time'][1]:.2f}" if p else "n/a",
            f"{p['score'][0]:.2f} / {p['score'][1]:.2f}" if p else "n/a",
        ])
    return table(rows, ["object", "time 2-layer (s)", "time 3-layer (s)", "score 2-layer",
                        "score 3-layer", "lift 2-layer", "lift 3-layer", "paper time 2/3 (s)",
                        "paper score 2/3"])


def write_report(out: Path, config: dict, invocation: dict, summary: dict, images: dict,
                 scenes: int, runs: list[dict] = ()) -> None:
    """Write report.md and the PNG figures into ``out``; ``config`` and ``invocation`` as
    results.json has them. ``summary`` covers the runs of ``config``'s objects, agents and
    seeds on the ``scenes`` scenes (object, seed) that every agent has run, ``runs`` (the
    same runs) give the Cornell metric's section (:mod:`benchmarks.cornell`)."""
    objects, agents = config["objects"], config["agents"]
    start, stop = config["seeds"]
    n = stop - start
    total = len(objects) * n
    threads = invocation.get("threads", {})
    text = [
        "# Grasp search comparison on PyramidGrasp-v0",
        "",
        f"{len(objects)} objects x {len(agents)} agents x {n} seeds ({start}-{stop - 1}); "
        "every agent sees the same scene per (object, seed); the figures cover the "
        f"{scenes} of these {total} scenes that every agent has run. Depth noise: "
        f"{config['depth_noise']}; randomization: {config['randomize']}; evaluator: "
        f"{_evaluator_text(config['evaluator'])}. Machine: {invocation.get('machine', '?')}; "
        f"MuJoCo {config['versions'].get('mujoco', '?')}, torch "
        f"{config['versions'].get('torch', '?')} (scoring on "
        f"{threads.get('scoring_workers', '?')} worker threads of "
        f"{threads.get('torch_threads_while_scoring', '?')} torch thread each), numba "
        f"{threads.get('numba_threads', '?')} threads; protocol "
        f"{config['protocol_version']}, git {(invocation.get('git_commit') or '?')[:10]}"
        f"{' (modified)' if invocation.get('git_dirty') else ''}; command "
        f"`{invocation.get('command', '?')}`. All figures are from this run; columns headed "
        "*paper* are the paper's own (MATLAB, AMD A8 1.6 GHz, Cornell images), shown for "
        "comparison only: absolute times are not comparable, ratios are.",
        "",
        "## Search time, median seconds (cf. the paper's Table III)",
        "",
        _metric_table(summary, objects, agents, "seconds_median", "{:.4f}", paper.SEARCH_SECONDS),
        "",
        "With the interquartile range over the seeds:",
        "",
        _spread_table(summary, objects, agents, "seconds_median", "seconds_iqr", "{:.4f}"),
        "",
        "## Speed-up against global search (same run)",
        "",
        _speedup_table(summary, objects, agents),
        "",
        "## Evaluations per search, median",
        "",
        _metric_table(summary, objects, agents, "evaluations_median", "{:.0f}"),
        "",
        "## Score phi of the chosen rectangle, mean (cf. Table IV)",
        "",
        _metric_table(summary, objects, agents, "score_mean", "{:.2f}", paper.SCORES),
        "",
        "Mean ± standard deviation over the seeds:",
        "",
        _spread_table(summary, objects, agents, "score_mean", "score_sd", "{:.2f}"),
        "",
        "Our evaluator is trained on simulator labels, so its phi scale is its own: compare "
        "methods within a row, not with the paper's numbers.",
        "",
        "## Lift success rate (executed in the simulator)",
        "",
        "With Wilson 95% intervals; the last row pools every object's runs.",
        "",
        _lift_table(summary, objects, agents),
        "",
        "A search that found nothing to grasp counts as a failed lift (`failure: "
        "\"nothing_found\"` in results.json; its rectangle is not executed).",
        "",
        *_agent_failures_text(summary, agents),
        "## 2-layer vs 3-layer pyramid (cf. Table V)",
        "",
        _layers_table(summary, objects, agents),
        "",
        *report_section(list(runs), agents),
        "## Figures",
        "",
        "![search time](search_time.png) ![score](score.png)",
        "",
    ]
    text += [f"![{o}](rectangles_{_safe(o)}.png)" for o in objects if o in images]
    out.mkdir(parents=True, exist_ok=True)
    (out / "report.md").write_text("\n".join(text) + "\n")

    def values(key):
        return {a: {o: s.get(key) for o, s in per.items()} for a, per in summary.items()}

    plots.bar_figure(out / "search_time.png", values("seconds_median"), objects, agents,
                     "search time (s, median, log scale)", log=True)
    plots.bar_figure(out / "score.png", values("score_mean"), objects, agents,
                     "score phi (mean)")
    for obj, image in images.items():
        plots.draw_rectangles(out / f"rectangles_{_safe(obj)}.png", image, agents)


def _agent_failures_text(summary, agents) -> list[str]:
    """A paragraph on the runs agents failed, if any (benchmarks.agent_calls)."""
    counts = {a: sum(s.get("agent_failures", 0) for s in summary.get(a, {}).values())
              for a in agents}
    failed = [f"{a}: {n}" for a, n in counts.items() if n]
    if not failed:
        return []
    return ["Runs the agent failed (it raised, broke the SearchResult contract or timed out; "
            "`failure: \"agent_error\"` or `\"agent_timeout\"` with its `error` in "
            "results.json): failed lifts, left out of the time and evaluation figures: "
            + ", ".join(failed) + ".", ""]


def _safe(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in Path(name).name)


def console_table(summary: dict, agents: list[str]) -> str:
    """A compact per-agent summary for the terminal."""
    rows = []
    for a in agents:
        per = summary.get(a, {})
        if not per:
            continue
        timed = [s for s in per.values() if s["seconds_median"] is not None]
        secs = np.median([s["seconds_median"] for s in timed]) if timed else None
        evals = np.median([s["evaluations_median"] for s in timed]) if timed else None
        scores = [s["score_mean"] for s in per.values() if s["score_mean"] is not None]
        lifts = [s["success_rate"] for s in per.values() if s["success_rate"] is not None]
        rows.append([a, cell(secs, "{:.4f}"), cell(evals, "{:.0f}"),
                     f"{np.mean(scores):.2f}" if scores else "n/a",
                     f"{np.mean(lifts):.0%}" if lifts else "n/a"])
    return table(rows, ["agent", "median s", "median evals", "mean score", "lift success"])
