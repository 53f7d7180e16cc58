"""The comparison in clutter: every agent clears its own copy of the same table.

``python benchmarks/compare_search.py --scene pile`` (or ``packed``) runs this instead of
the paper's single-object comparison. For every seed the clutter env
(``PyramidGraspClutter-v0``) is reset to the same initial scene once per agent, and the
agent plays a whole clear-the-table round on it, closed-loop: search the frame, grasp, look
again. As VGN does, a round also ends when the agent's search finds nothing. A run record
is one round (``scene`` is the layout, e.g. ``"pile"``; ``objects`` its initial objects), with
its attempts (:mod:`benchmarks.results`).

Per agent the report gives VGN's grasp success rate (GSR: successes / attempts) and
declutter rate (DR: objects removed by grasping / objects at the start), pooled over the
rounds with Wilson 95% intervals, the attempts per round, and the median search time and
evaluations per attempt with the speed-up against global search.
"""

from __future__ import annotations

import statistics
from pathlib import Path

import numpy as np

from benchmarks import agent_calls, plots
from benchmarks.cornell import cornell_correct
from benchmarks.results import ENDINGS, sealed
from benchmarks.single_object import episode_seed, finite_or_none
from benchmarks.stats import wilson_interval
from benchmarks.tables import cell, rate, table

CLUTTER_SCENES = ("pile", "packed")
# Why executed attempts failed, as the report counts them (the env's reasons; the rare
# others, no_depth, out_of_reach, too_wide, sim_unstable, stay in results.json only).
FAILURES = ("collision", "missed", "slipped")


def play_round(env, agent, seed: int, agent_seed: int, timeout: float | None = None
               ) -> tuple[dict, np.ndarray | None, dict, str | None]:
    """One agent's round on scene ``seed``; returns its record, its first rectangle, the
    round's first frame and, if a search timed out, why (the round then ends there, ended
    ``agent_timeout``; a search the agent failed ends it as ``agent_error``). ``agent``:
    one of :func:`benchmarks.agent_calls.build`'s."""
    obs, info = env.reset(seed=seed)
    first_frame = obs
    attempts, first, ended, stopped = [], None, None, None
    last = {}
    while ended is None:
        try:
            call = agent_calls.search(agent, obs, env.action_space, timeout, agent_seed,
                                      reset=not attempts, hand=info["hand"])
        except agent_calls.SearchTimedOut as timeout_error:
            call = timeout_error.call
            stopped = call.error
        result = call.result
        attempt = {"seconds": call.seconds, "agent_seconds": call.agent_seconds,
                   "evaluations": 0 if result is None else int(result.evaluations),
                   "score": None if result is None else finite_or_none(result.score),
                   "error": call.error}
        if result is None or not result.found:
            ended = call.failure or "nothing_found"
            attempts.append(attempt | {"executed": False, "success": False,
                                       "cornell_correct": None, "failure": ended,
                                       "grasped_object": None, "rectangle": None})
            break
        rect = np.asarray(result.rectangle, dtype=np.float32)
        first = rect if first is None else first
        verdict = cornell_correct(env, rect)  # on the frame the agent saw, before the grasp
        obs, _, terminated, truncated, last = env.step(rect)
        attempts.append(attempt | {"executed": True, "success": bool(last["success"]),
                                   "cornell_correct": verdict,
                                   "failure": last["failure"],
                                   "grasped_object": last["grasped_object"],
                                   "rectangle": [float(v) for v in rect]})
        if terminated:
            ended = "cleared"
        elif truncated:
            ended = "truncated"
    executed = [a for a in attempts if a["executed"]]
    successes = sum(a["success"] for a in executed)
    n_objects = info["objects_remaining"]  # on the table at the start (some may fall first)
    record = {
        "objects": info["objects"],
        "n_objects": n_objects,
        "attempts": attempts,
        "executed": len(executed),
        "successes": successes,
        "removed": successes,
        "fallen": last.get("objects_fallen", info["objects_fallen"]),
        "ended": ended,
        "grasp_success_rate": successes / len(executed) if executed else None,
        "declutter_rate": successes / n_objects if n_objects else None,
    }
    return record, first, first_frame, stopped


# Per process: the clutter env of the last configuration, reused for every round.
_WORKER_STATE: dict = {}


def clutter_objects(objects):
    """``--objects`` as the clutter env takes it: a set's name it knows, or the names and
    paths (splits such as ``test`` and ``gen:A..B`` spelled out)."""
    from grasp_env.objects.splits import resolve_objects

    if len(objects) == 1 and objects[0] in ("catalogue", "paper", "ycb"):
        return objects[0]
    return resolve_objects(list(objects))


def clutter_task(payload):
    """Agents' clear-the-table rounds on one seed's scene: the worker entry point. ``payload``
    is ``(config, (scene, seed), out, video, specs)``: a compare_search ``Config`` and the
    agent specs (of ``config.agents``) the scene lacks rounds of."""
    config, (scene, seed), out, video, specs = payload
    from grasp_env.clutter_env import PyramidGraspClutterEnv

    key = ("clutter", config.depth_noise, config.randomize, config.robot, scene,
           config.n_objects, config.objects, video)
    if key not in _WORKER_STATE:
        _WORKER_STATE.clear()
        _WORKER_STATE[key] = PyramidGraspClutterEnv(
            layout=scene, n_objects=config.n_objects, objects=clutter_objects(config.objects),
            depth_noise=config.depth_noise, randomize=config.randomize, robot=config.robot,
            render_mode="rgb_array_list" if video else None)
    env = _WORKER_STATE[key]
    # Built and loaded before any clock starts.
    agents = agent_calls.build(specs, config.evaluator, config.search_timeout)
    runs, frame, stopped = [], None, None
    for spec, agent in agents.items():
        record, _, frame, stopped = play_round(env, agent, seed, episode_seed(scene, seed),
                                               config.search_timeout)
        runs.append(sealed({"scene": scene, "agent": spec, "seed": seed} | record))
        if stopped:  # the agents after it do not run (a resume runs them)
            stopped = f"agent {spec!r} on {scene}, seed {seed}: {stopped}"
            break
    # The figure shows the first seed only: other seeds send no image back.
    return runs, {"rgb": frame["rgb"]} if seed == config.seed_range[0] else None, stopped


def first_frame(scene: str, seed: int, objects, n_objects: int, depth_noise: str,
                randomize: str, robot: str = "gantry") -> np.ndarray:
    """Round ``seed``'s initial colour image re-rendered (no search), for a resumed run that
    did not play that round itself."""
    from grasp_env.clutter_env import PyramidGraspClutterEnv

    env = PyramidGraspClutterEnv(layout=scene, n_objects=n_objects,
                                 objects=clutter_objects(objects), depth_noise=depth_noise,
                                 randomize=randomize, robot=robot)
    obs, _ = env.reset(seed=seed)
    env.close()
    return obs["rgb"]


def first_rectangles(runs: list[dict], seed: int, agents) -> dict:
    """``{agent: its first executed rectangle}`` in round ``seed``."""
    rects = {}
    for r in runs:
        executed = [a for a in r["attempts"] if a["rectangle"] is not None]
        if r["seed"] == seed and r["agent"] in agents and executed:
            rects[r["agent"]] = np.array(executed[0]["rectangle"])
    return rects


def summarize(runs: list[dict]) -> dict:
    """``{agent: {scene: figures}}`` pooled over the rounds (see the module docstring)."""
    summary: dict = {}
    for r in runs:
        summary.setdefault(r["agent"], {}).setdefault(r["scene"], []).append(r)
    for per_scene in summary.values():
        for scene, rounds in per_scene.items():
            # Search figures over the searches whose rectangle was executed: a search of a
            # table with nothing left answers at once and would flatter the medians.
            # Searches the agent failed have no figures of their own.
            answered = [a for r in rounds for a in r["attempts"]
                        if a["failure"] not in agent_calls.AGENT_FAILURES]
            attempts = [a for a in answered if a["executed"]] or answered
            executed = sum(r["executed"] for r in rounds)
            successes = sum(r["successes"] for r in rounds)
            objects = sum(r["n_objects"] for r in rounds)
            per_scene[scene] = {
                "rounds": len(rounds),
                "attempts_mean": statistics.fmean(r["executed"] for r in rounds),
                "grasp_success_rate": successes / executed if executed else None,
                "grasp_success_ci": wilson_interval(successes, executed),
                "declutter_rate": successes / objects if objects else None,
                "declutter_ci": wilson_interval(successes, objects),
                "seconds_median": (statistics.median(a["seconds"] for a in attempts)
                                   if attempts else None),
                "first_seconds": {r["seed"]: r["attempts"][0]["seconds"] for r in rounds
                                  if r["attempts"][0]["failure"]
                                  not in agent_calls.AGENT_FAILURES},
                "evaluations_median": (statistics.median(a["evaluations"] for a in attempts)
                                       if attempts else None),
                "fallen": sum(r["fallen"] for r in rounds),
                "failures": {f: sum(a["failure"] == f for r in rounds for a in r["attempts"]
                                    if a["executed"]) for f in FAILURES},
                "ended": {e: sum(r["ended"] == e for r in rounds) for e in ENDINGS},
            }
    return summary


def write_report(out: Path, config: dict, invocation: dict, summary: dict, image: dict | None,
                 scenes: int) -> None:
    """``report.md`` and ``clutter_<scene>.png`` (the first round's first frame with every
    agent's first rectangle); ``config`` and ``invocation`` as results.json has them."""
    scene, agents = config["scene"], config["agents"]
    start, stop = config["seeds"]
    out.mkdir(parents=True, exist_ok=True)
    lines = [
        f"# Clear-the-table comparison: {scene}",
        "",
        f"{scenes} rounds of {config['n_objects']} objects drawn from "
        f"{', '.join(config['objects'])} (`PyramidGraspClutter-v0`, layout `{scene}`, seeds "
        f"{start}-{stop - 1}); every agent plays its own round from the same initial scene. "
        "A round ends when the table is clear, after n_objects + 2 attempts, after 2 failed "
        "attempts in a row, or when the search finds nothing (VGN's rules). GSR = successes / "
        "attempts, DR = objects removed by grasping / objects at the start, pooled over the "
        "rounds, with Wilson 95% intervals (they treat the attempts of a round as independent, "
        "so they are somewhat narrow). Search time and evaluations are medians over the "
        "executed attempts; the speed-up divides global's median by the agent's, and the first "
        "search, made on the same frame by every agent, gives a matched ratio (median over "
        f"seeds). Randomization: {config['randomize']}. Protocol {config['protocol_version']}, "
        f"git {(invocation.get('git_commit') or '?')[:10]}"
        f"{' (modified)' if invocation.get('git_dirty') else ''}, MuJoCo "
        f"{config['versions'].get('mujoco', '?')}, machine {invocation.get('machine', '?')}; "
        f"command `{invocation.get('command', '?')}`.",
        "",
    ]
    base = summary.get("global", {}).get(scene)
    rows = []
    for agent in agents:
        s = summary.get(agent, {}).get(scene)
        if s is None:
            continue
        speed = (base["seconds_median"] / s["seconds_median"]
                 if base and base["seconds_median"] and s["seconds_median"] else None)
        first = _first_attempt_speedup(base, s)
        rows.append([
            agent,
            rate(s["grasp_success_rate"], s["grasp_success_ci"]),
            rate(s["declutter_rate"], s["declutter_ci"]),
            f"{s['attempts_mean']:.1f}",
            cell(s["seconds_median"], "{:.4f}"),
            cell(s["evaluations_median"], "{:.0f}"),
            cell(speed, "{:.1f}x"),
            cell(first, "{:.1f}x"),
            f"{s['ended']['cleared']}/{s['ended']['truncated']}/{s['ended']['nothing_found']}",
            "/".join(str(s["failures"][f]) for f in FAILURES),
            str(s["fallen"]),
            str(sum(s["ended"][e] for e in agent_calls.AGENT_FAILURES)),
        ])
    lines.append(table(rows, [
        "agent", "GSR", "DR", "attempts / round", "median s / search",
        "median evaluations / search", "speed-up vs global", "first search vs global",
        "cleared/truncated/nothing found", "failed attempts: " + "/".join(FAILURES),
        "fallen", "rounds ended by an agent failure"]))
    if image is not None:
        name = f"clutter_{scene}.png"
        plots.draw_rectangles(out / name, image, agents)
        lines += ["", f"Seed {start}'s first frame with each agent's first rectangle:", "",
                  f"![{scene}]({name})"]
    (out / "report.md").write_text("\n".join(lines) + "\n")


def _first_attempt_speedup(base: dict | None, figures: dict) -> float | None:
    """Median over the seeds of global's first search time over the agent's: the one search
    every agent makes on the same frame (later ones see the scene its own grasps left)."""
    if not base:
        return None
    ratios = [base["first_seconds"][seed] / t for seed, t in figures["first_seconds"].items()
              if seed in base["first_seconds"] and t > 0]
    return statistics.median(ratios) if ratios else None


def console_table(summary: dict, agents: list[str], scene: str) -> str:
    rows = []
    for agent in agents:
        s = summary.get(agent, {}).get(scene)
        if s is None:
            continue
        rows.append([agent, rate(s["grasp_success_rate"], s["grasp_success_ci"]),
                     rate(s["declutter_rate"], s["declutter_ci"]),
                     cell(s["seconds_median"], "{:.4f}"), cell(s["evaluations_median"], "{:.0f}")])
    return table(rows, ["agent", "GSR", "DR", "median s / search", "median evals"])
