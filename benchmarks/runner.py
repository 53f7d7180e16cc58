"""Running a comparison resumably: the scenes a results.json lacks, one task per scene on
local processes or Ray, the file rewritten atomically after every scene, the report at the
end. The protocols (:mod:`benchmarks.single_object`, :mod:`benchmarks.clutter_rounds`) say
what a scene is; this module only schedules, records and refuses.

A rerun with the same ``out`` resumes: it validates ``results.json`` whole
(:func:`benchmarks.results.load`) and refuses a file made under other settings, code,
object files, plug-in sources or package versions (:func:`benchmarks.results.check_resumable`)
before anything is written; then it runs only the scenes with a missing run. One run at a
time per ``out`` (``out/.lock``). Ctrl-C leaves a valid ``results.json``.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path

from benchmarks import clutter_rounds, single_object
from benchmarks.agent_calls import describe
from benchmarks.agent_specs import build_agents, display_names, evaluator_record
from benchmarks.fingerprint import (
    agent_inputs,
    ask_renderer,
    code_fingerprint,
    object_collision,
    object_digest,
    package_versions,
    plugin_sources,
)
from benchmarks.results import (
    SCHEMA_VERSION,
    ResultsWriter,
    check_resumable,
    invocation,
    load,
    record_key,
)
from grasp_env._gl import check_renderer
from grasp_env.util.backends import run_tasks
from grasp_env.util.files import exclusive_lock, write_atomically

LOADING_BAR_DELAY_S = 2.0
"""The objects' loading bar shows once loading has taken this long (many objects)."""

SECONDS_PER_RUN = 0.2
"""A run's rough cost on the 2-core development VM with the shipped agents (the default
comparison's 720 runs took 135 s in round 5, quiet), for the estimate printed before a run."""


@dataclass(frozen=True)
class Protocol:
    """What a scene kind's runs are: its worker task, its summary and its report."""

    task: Callable
    summarize: Callable
    report: Callable  # (out, config, invocation, summary, runs, images, scenes, cfg) -> None
    console: Callable  # (summary, agents, scene) -> str


def _shown(names: dict, summary: dict, config: dict) -> tuple[dict, dict]:
    """The summary and config as reports show them: agents by their display names."""
    return ({names.get(a, a): v for a, v in summary.items()},
            config | {"agents": [names.get(a, a) for a in config["agents"]]})


def _relabelled(names: dict, rectangles: dict) -> dict:
    return {names.get(a, a): v for a, v in rectangles.items()}


def _single_report(out, config, inv, summary, runs, images, scenes, cfg):
    first = cfg.seed_range[0]
    names = display_names(cfg.agents)
    frames = {}
    for obj in cfg.objects:
        rgb = images.get(obj)
        if rgb is None and any(r.get("object") == obj and r["seed"] == first for r in runs):
            rgb = single_object.first_frame(obj, first, cfg.depth_noise, cfg.randomize,
                                            cfg.robot)
        if rgb is not None:
            frames[obj] = {"rgb": rgb, "rectangles": _relabelled(names, single_object.rectangles_at(
                runs, obj, first, cfg.agents))}
    summary, config = _shown(names, summary, config)
    single_object.write_report(out, config, inv, summary, frames, scenes, runs)
    _write_legend(out, names)


def _clutter_report(out, config, inv, summary, runs, images, scenes, cfg):
    first = cfg.seed_range[0]
    names = display_names(cfg.agents)
    rgb = images.get(cfg.scene)
    if rgb is None and any(r["seed"] == first for r in runs):
        rgb = clutter_rounds.first_frame(cfg.scene, first, cfg.objects, cfg.n_objects,
                                         cfg.depth_noise, cfg.randomize, cfg.robot)
    image = None if rgb is None else {
        "rgb": rgb, "rectangles": _relabelled(names, clutter_rounds.first_rectangles(
            runs, first, cfg.agents))}
    summary, config = _shown(names, summary, config)
    clutter_rounds.write_report(out, config, inv, summary, image, scenes)
    _write_legend(out, names)


def _write_legend(out: Path, names: dict) -> None:
    """Say which spec each plug-in's display name stands for, under report.md."""
    renamed = [f"`{label}` is `{spec}`" for spec, label in names.items() if label != spec]
    if renamed:
        with open(out / "report.md", "a") as report:
            report.write(f"\nPlug-in agents: {'; '.join(renamed)}.\n")


PROTOCOLS = {
    "single": Protocol(single_object.scene_task, single_object.summarize, _single_report,
                       lambda summary, agents, scene: single_object.console_table(summary,
                                                                                  agents)),
    "clutter": Protocol(clutter_rounds.clutter_task, clutter_rounds.summarize, _clutter_report,
                        clutter_rounds.console_table),
}


def scene_of(record: dict) -> str:
    """The scene a record belongs to besides its seed: its object, or its clutter layout."""
    return record.get("object") or record["scene"]


def select_runs(runs: list[dict], scenes, agents, seeds) -> tuple[list[dict], int]:
    """The runs a command reports: its scenes (objects, or the clutter layout), agents and
    seeds only, on the (scene, seed) pairs that every one of its agents has run (so that no
    agent's figures cover scenes another's lack); returns them and the number of such pairs.

    ``results.json`` may hold more (a resumed ``out`` keeps earlier runs of other agents or
    seeds); they stay there but are not summarised.
    """
    scenes, agents, seeds = set(scenes), list(agents), set(seeds)
    wanted = [r for r in runs
              if scene_of(r) in scenes and r["agent"] in agents and r["seed"] in seeds]
    by_scene: dict = {}
    for r in wanted:
        by_scene.setdefault((scene_of(r), r["seed"]), set()).add(r["agent"])
    complete = {scene for scene, have in by_scene.items() if have >= set(agents)}
    return [r for r in wanted if (scene_of(r), r["seed"]) in complete], len(complete)


def config_record(cfg, built: dict | None = None) -> dict:
    """The ``config`` section (:data:`benchmarks.results.CONFIG`) of a run of ``cfg``;
    ``built``: the agents :func:`prepare` built (for their declared dependencies)."""
    from benchmarks.protocol import PROTOCOL_VERSION
    from grasp_env.robots import make_robot

    objects = {o: object_digest(o) for o in cfg.object_names()}
    inputs = {s: agent_inputs(s, (built or {}).get(s)) for s in cfg.agents}
    agents = {s: files for s, (files, _) in inputs.items()}
    unfollowed = {s: missed for s, (_, missed) in inputs.items() if missed}
    return {
        "protocol_version": PROTOCOL_VERSION, "suite": cfg.suite, "scene": cfg.scene,
        "objects": list(cfg.objects), "n_objects": cfg.n_objects if cfg.clutter else None,
        "agents": list(cfg.agents), "seeds": list(cfg.seed_range), "execute": cfg.execute,
        "depth_noise": cfg.depth_noise, "randomize": cfg.randomize,
        "robot": cfg.robot, "hand": make_robot(cfg.robot).hand.as_dict(),
        "evaluator": evaluator_record(cfg.evaluator),
        "fingerprint": {"code": code_fingerprint(),
                        "objects": {k: v for k, v in objects.items() if v},
                        "agents": {k: v for k, v in agents.items() if v},
                        "collision": {o: c for o in objects if (c := object_collision(o))},
                        "unfollowed": unfollowed},
        "versions": package_versions(),
    }


def previous_results(path: Path, config: dict) -> tuple[dict, list[dict], list[dict]]:
    """The config to record (merged with the file's), the file's invocations and its runs;
    ValueError if the file may not be resumed by ``config``."""
    if not path.exists():
        return config, [], []
    previous = load(path)
    return (check_resumable(previous, config, str(path)), previous["invocations"],
            previous["runs"])


def prepare(cfg) -> dict:
    """Fail fast, before anything is written: every object loads (with progress: many
    generated objects take minutes), every agent builds and loads its weights; returns the
    agents built."""
    from tqdm import tqdm

    import grasp_env

    if cfg.clutter:
        from grasp_env.clutter_env import PyramidGraspClutterEnv

        PyramidGraspClutterEnv(layout=cfg.scene, n_objects=cfg.n_objects,
                               objects=clutter_rounds.clutter_objects(cfg.objects)).close()
    else:
        for obj in tqdm(cfg.objects, desc="loading objects", unit="object",
                        delay=LOADING_BAR_DELAY_S):
            grasp_env.load_object(obj)
    agents = {}
    for spec in cfg.agents:
        try:
            agents[spec] = build_agents([spec], cfg.evaluator)[spec]
            if not plugin_sources(type(agents[spec])):
                # The project's agents: a weight file without what a setting needs
                # (threshold=calibrated) is a configuration error, refused here. A plug-in's
                # load() is its runs' business (benchmarks.agent_calls).
                agents[spec].load()
        except ValueError as error:
            text = str(error)
            raise ValueError(text if text.startswith("agent ") else f"agent {spec!r}: {text}"
                             ) from None
        except Exception as error:  # noqa: BLE001 (a plug-in that cannot even be built)
            raise ValueError(f"agent {spec!r} cannot be built: {describe(error)}") from None
    return agents


def run(cfg, argv: list[str] | None = None, module: str = "benchmarks.compare_search") -> int:
    """Run ``cfg`` (a compare_search ``Config``) into ``cfg.out``; 0 on success, 2 on a
    refused configuration (one ``error:`` line), 130 when interrupted. ``argv`` and
    ``module``: the command recorded, when called from Python (default: this process's)."""
    out = Path(cfg.out)
    ask_renderer()  # the versions' renderer question runs beside the loading below
    with ExitStack() as held:
        try:
            if not cfg.clutter:  # splits and gen:A..B spelled out: the scenes are objects
                cfg.objects = tuple(cfg.object_names())
            if cfg.backend == "local":  # a bad MUJOCO_GL: one line, not a worker's traceback
                check_renderer()
            config = config_record(cfg, prepare(cfg))
            for spec, missed in config["fingerprint"]["unfollowed"].items():
                print(f"warning: agent {spec!r} may depend on what the fingerprint does not "
                      f"follow: {'; '.join(missed)} (recorded in results.json; declare files "
                      "in its dependencies())", file=sys.stderr)
            previous_results(out / "results.json", config)  # refuse, writing nothing
            # One run per out: a second would rewrite results.json without the first's runs.
            # Held until the report is written; the kernel releases it if we are killed.
            held.enter_context(exclusive_lock(out / ".lock", "another compare_search run"))
            config, invocations, runs = previous_results(out / "results.json", config)
        except ValueError as error:
            text = str(error)  # named by the flag (grasp_env.objects.splits says "objects")
            text = "--" + text if text.startswith("objects: ") else text
            print(f"error: {text}", file=sys.stderr)
            return 2
        this = invocation(module, argv)
        return _run(cfg, out, config, [*invocations, this], runs)


def _duration(seconds: float) -> str:
    return f"{seconds / 3600:.1f} h" if seconds >= 3600 else f"{max(seconds / 60, 1):.0f} min"


def _run(cfg, out: Path, config: dict, invocations: list[dict], runs: list[dict]) -> int:
    from tqdm import tqdm

    protocol = PROTOCOLS["clutter" if cfg.clutter else "single"]
    seeds = range(*cfg.seed_range)
    done = {record_key(r) for r in runs}
    scene_keys = (cfg.scene,) if cfg.clutter else tuple(cfg.objects)

    def key(scene, agent, seed):  # as benchmarks.results.record_key
        return cfg.scene, None if cfg.clutter else scene, agent, seed

    # Per scene only the agents it lacks runs of (every agent's scene is reset from its
    # seeds, so what one records does not depend on which others ran beside it).
    todo = [((s, seed), missing) for s in scene_keys for seed in seeds
            if (missing := tuple(a for a in cfg.agents if key(s, a, seed) not in done))]
    images: dict = {}

    def reported() -> tuple[list[dict], int]:
        return select_runs(runs, scene_keys, cfg.agents, seeds)

    writer = ResultsWriter()  # runs only grow: each is encoded once, not once a scene

    def save():
        payload = {"schema_version": SCHEMA_VERSION, "config": config,
                   "invocations": invocations, "runs": runs,
                   "summary": protocol.summarize(reported()[0])}
        write_atomically(out / "results.json", writer.text(payload))

    planned = sum(len(missing) for _, missing in todo)
    estimate = (f", about {_duration(planned * SECONDS_PER_RUN)} at ~{SECONDS_PER_RUN:g} s a "
                "run (the development VM, shipped agents)") if planned else ""
    print(f"{planned:,} runs to do ({len(todo):,} scenes; {len(runs):,} runs already in "
          f"{out / 'results.json'}){estimate}", flush=True)
    t0 = time.perf_counter()
    bar = tqdm(total=len(todo), desc="scenes", unit="scene")
    # One task per scene, its agents inside it (side by side on one core), results in the
    # order scenes finish; a scene retried after a lost worker is recorded once (`done`).
    outcomes = run_tasks(protocol.task, [(cfg, scene, out, cfg.video, missing)
                                         for scene, missing in todo],
                         cfg.backend, cfg.workers, cfg.address)
    try:
        for _, (scene_runs, image, stopped) in outcomes:
            fresh = [r for r in scene_runs if record_key(r) not in done]
            runs.extend(fresh)
            done.update(record_key(r) for r in fresh)
            if scene_runs[0]["seed"] == cfg.seed_range[0] and image is not None:
                images.setdefault(scene_of(scene_runs[0]), image["rgb"])  # the first seed's
            save()
            bar.update()
            if stopped:  # a search timed out (benchmarks.agent_calls): its thread lives on
                bar.close()
                print(f"error: {stopped}; recorded as agent_timeout and stopped, since the "
                      "search's thread cannot be stopped and would skew later times; "
                      f"{len(runs)} runs saved in {out / 'results.json'}, rerun to resume",
                      file=sys.stderr)
                return 1
    except KeyboardInterrupt:
        save()
        print(f"\ninterrupted: {len(runs)} runs saved in {out / 'results.json'}; rerun to resume")
        return 130
    finally:
        outcomes.close()  # cancels the scenes not finished, stops the workers started
        bar.close()
    save()
    shown, scenes = reported()
    summary = protocol.summarize(shown)
    protocol.report(out, config, invocations[-1], summary, runs, images, scenes, cfg)
    names = display_names(cfg.agents)
    print(protocol.console(_shown(names, summary, config)[0], [names[a] for a in cfg.agents],
                           cfg.scene))
    others = len(runs) - len(shown)
    print(f"\n{len(shown)} runs on {scenes} scenes in {time.perf_counter() - t0:.0f} s"
          + (f" ({others} more in results.json, of other objects, agents or seeds)" if others
             else "")
          + f"; wrote {out / 'results.json'}, {out / 'report.md'} and figures")
    return 0
