"""The paper's comparison on our simulator: global vs cascade vs pyramid search.

    python benchmarks/compare_search.py                 # the full default run
    python benchmarks/compare_search.py --quick         # a tiny smoke run

For every (object, seed) the env is reset once; every agent searches the *same*
observation, and its rectangle is executed on the same settled scene (the simulator
state is restored between agents) for lift success. Writes to ``--out``:

* ``results.json``: config (seeds, versions), one record per run, a summary;
* ``report.md``: the analogues of the paper's Tables III (time), IV (score) and
  V (2 vs 3 layers), lift success, evaluations, speed-ups against global search, with
  the paper's own figures in side columns;
* ``search_time.png``, ``score.png`` (the paper's Figs. 7 and 9) and
  ``rectangles_<object>.png`` (Figs. 6 and 8: each method's rectangle on the image);
* with ``--video``: ``videos/<object>__<agent>__<seed>.mp4`` of each execution (characters
  other than letters, digits, ``.-_`` made ``_``, so a mesh path's video stays in ``--out``).

A rerun with the same ``--out`` resumes, skipping recorded runs, if the package code and
assets are those that recorded them (a fingerprint in ``results.json``; plug-in agents'
own code is not covered); Ctrl-C leaves a valid ``results.json`` (it is rewritten
atomically after every scene). A rerun with other objects, agents or seeds adds its runs to
``results.json``, which keeps every run recorded there, while the summary and report cover
only what the command asks for, over the scenes every one of its agents has run. One run at
a time per ``--out``: a second one exits at once (``out/.lock``). A search that finds nothing
(``SearchResult.found`` false) is recorded as a failed lift, ``failure: "nothing_found"``,
without executing its rectangle. Agents are built afresh for every scene (evaluators
loaded and kernels compiled before the clock starts) and reset with the scene's
:func:`episode_seed`, so a resumed or multi-worker run records what a fresh one does, and a
seeded random agent draws its own numbers in every scene.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import re
import statistics
import sys
import time
import zlib
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Literal

import numpy as np

import grasp_env
from agents.backends import check_backend, run_tasks
from agents.threads import single_threaded_torch, thread_settings
from benchmarks import clutter_rounds
from grasp_env.cli import names, parse
from grasp_env.files import check_output_dir, exclusive_lock, write_atomically

DEFAULT_OBJECTS = grasp_env.PAPER_OBJECTS
DEFAULT_AGENTS = ("global", "cascade", "pyramid-2", "pyramid-3")
# 30 lifts per object and agent (Wilson 95% interval about +-10 points), 180 pooled (+-4).
DEFAULT_SEEDS = 30
QUICK = {"objects": ("flashlight", "cosmetic"), "agents": ("global", "pyramid-3"), "seeds": 1}
# Clutter (--scene pile|packed): rounds of n_objects drawn from the whole catalogue. 30 seeds
# keep a default run near 10 minutes here (see the README); --quick plays one 3-object round.
CLUTTER_OBJECTS = ("catalogue",)
CLUTTER_SEEDS = 30
CLUTTER_QUICK = {"objects": ("paper",), "agents": ("global", "pyramid-3"), "seeds": 1,
                 "n_objects": 3}


@dataclass
class Config:
    """Compare grasp-search methods on the simulator (python benchmarks/compare_search.py)."""

    scene: Literal["single", "pile", "packed"] = "single"
    """single: the paper's one-object scenes; pile or packed: clear-the-table rounds in clutter
    (PyramidGraspClutter-v0), every agent playing its own round from the same scene."""
    objects: Annotated[tuple[str, ...] | None, names(
        "the paper's six; --quick: flashlight cosmetic; clutter: catalogue")] = None
    """Objects: paper names, ycb:* names or mesh paths; in clutter what rounds draw from
    (catalogue, paper, ycb, or names and paths)."""
    n_objects: Annotated[int | None, names("5; clutter --quick: 3", "N")] = None
    """Objects at the start of a clutter round."""
    agents: Annotated[tuple[str, ...] | None, names(
        "global cascade pyramid-2 pyramid-3; --quick: global pyramid-3", "SPEC [SPEC ...]")] = None
    """Agents: names, name:key=value,... (e.g. pyramid:layers=2) or module:Class."""
    seeds: Annotated[int | None, names(f"{DEFAULT_SEEDS}; clutter: {CLUTTER_SEEDS}; --quick: 1",
                                       "N")] = None
    """Number of seeds; every agent sees the same scene for a given (object, seed)."""
    out: Path = Path("results/compare_search")
    """Output directory; a rerun with the same one resumes."""
    workers: int = 1
    """Scenes run at once: local worker processes, or Ray tasks (timings are fairest with 1)."""
    backend: Literal["local", "ray"] = "local"
    """Where the scenes run: this machine's processes, or Ray (pip install ".[ray]")."""
    address: Annotated[str | None, names("a new local Ray instance", "auto|HOST:PORT")] = None
    """With --backend ray: the cluster to join (auto: the one this machine is part of)."""
    quick: bool = False
    """A tiny run for smoke tests."""
    execute: bool = True
    """Execute each chosen rectangle in the env for lift success."""
    video: bool = False
    """Save a video of each execution."""
    depth_noise: str = "kinect"
    """The env's depth model (see grasp_env.sensors)."""
    randomize: Literal["none", "light", "full"] = "none"
    """The env's randomization preset (grasp_env.randomization), drawn from each scene's seed."""
    evaluator: Annotated[str | None, names("paper", "SIZE|FILE|main=X,cascade=Y")] = None
    """The grid agents' evaluator: paper, small, a weight file (the main evaluator; the
    cascade's first stage stays the paper one) or main=X,cascade=Y (sizes or files)."""

    def __post_init__(self):
        clutter = self.scene != "single"
        defaults = {"objects": CLUTTER_OBJECTS, "seeds": CLUTTER_SEEDS} if clutter else {
            "objects": DEFAULT_OBJECTS, "seeds": DEFAULT_SEEDS}
        if self.quick:
            defaults |= CLUTTER_QUICK if clutter else QUICK
        self.objects = tuple(self.objects or defaults["objects"])
        self.agents = tuple(self.agents or defaults.get("agents", DEFAULT_AGENTS))
        if self.seeds is None:
            self.seeds = defaults["seeds"]
        if self.n_objects is None:
            self.n_objects = defaults.get("n_objects", 5)

    @property
    def clutter(self) -> bool:
        return self.scene != "single"

    def scene_keys(self) -> tuple[str, ...]:
        """What a run record's ``object`` names: the object (single) or the scene kind."""
        return (self.scene,) if self.clutter else self.objects

    def record(self) -> dict:
        """What a run covers, as ``results.json`` records it (beside versions, fingerprint)."""
        return {"objects": list(self.objects), "agents": list(self.agents),
                "seeds": list(range(self.seeds)), "execute": self.execute,
                "depth_noise": self.depth_noise, "evaluator": evaluator_record(self.evaluator),
                "randomize": self.randomize,
                } | ({"scene": self.scene, "n_objects": self.n_objects} if self.clutter else {})

    def check(self) -> None:
        """Raise ValueError on options no run could use."""
        from grasp_env.sensors import available_depth_models

        if self.seeds < 1:
            raise ValueError(f"--seeds must be >= 1, got {self.seeds}")
        if self.workers < 1:
            raise ValueError(f"--workers must be >= 1, got {self.workers}")
        if self.n_objects < 1:
            raise ValueError(f"--n-objects must be >= 1, got {self.n_objects}")
        if self.clutter and not self.execute:
            raise ValueError("a clutter round is closed-loop: it needs --execute")
        check_backend(self.backend, self.address)
        if self.video and self.backend != "local":  # the driver alone writes files
            raise ValueError("--video is written by the process that runs the scene: "
                             "use it with --backend local")
        # The same agent twice would be one column twice (runs are keyed by spec); refused
        # rather than deduplicated, so the report's columns are always those asked for.
        specs = [(name, sorted(kwargs.items()))
                 for name, kwargs in map(parse_agent_spec, self.agents)]
        for option, items in (("--agents", specs), ("--objects", list(self.objects))):
            repeated = [value for i, value in enumerate(items) if value in items[:i]]
            if repeated:
                which = self.agents if option == "--agents" else self.objects
                raise ValueError(f"{option} names {which[items.index(repeated[0])]!r} twice")
        check_output_dir(self.out)
        evaluator_record(self.evaluator)  # a malformed --evaluator; files are checked later
        if self.depth_noise not in available_depth_models():
            raise ValueError(f"--depth-noise must be one of {available_depth_models()}, "
                             f"got {self.depth_noise!r}")


def parse_agent_spec(spec: str) -> tuple[str, dict]:
    """Split ``"pyramid:layers=2,window=2"`` into ``("pyramid", {...})``.

    Trailing ``:``-separated parts that contain ``=`` are keyword arguments; the rest is
    the agent name, which may itself be a ``module:Class`` import string.
    """
    parts = spec.split(":")
    kwargs: dict = {}
    while len(parts) > 1 and "=" in parts[-1]:
        for item in parts.pop().split(","):
            key, _, value = item.partition("=")
            if not key or not value:
                raise ValueError(f"agent {spec!r}: bad argument {item!r} (want key=value)")
            kwargs[key] = _literal(value)
    return ":".join(parts), kwargs


def _literal(text: str):
    for cast in (int, float):
        try:
            return cast(text)
        except ValueError:
            pass
    return {"true": True, "false": False}.get(text.lower(), text)


def build_agents(specs: list[str], evaluator: str | None = None) -> dict:
    """Instantiate every agent spec, the grid agents with ``--evaluator``'s evaluators unless
    the spec names its own (raises ValueError on a bad one)."""
    from agents.search import make
    from agents.search.registry import evaluator_kwargs

    agents = {}
    for spec in specs:
        name, kwargs = parse_agent_spec(spec)
        agents[spec] = make(name, **(evaluator_kwargs(name, evaluator) | kwargs))
    return agents


def evaluator_record(option: str | None) -> dict:
    """``--evaluator`` as results.json records it: the evaluator of each stage and the SHA-256
    of any weight file among them (the shipped ones are in the code fingerprint), so a
    resumed run refuses results scored by other weights."""
    from agents.search.registry import evaluator_choices

    choices = evaluator_choices(option)
    files = {c: hashlib.sha256(Path(c).read_bytes()).hexdigest()
             for c in choices.values() if Path(c).is_file()}
    return {**choices, "files": files}


def _versions() -> dict:
    import cv2
    import gymnasium
    import mujoco
    import numba
    import torch

    return {
        "python": platform.python_version(),
        "mujoco": mujoco.__version__,
        "gymnasium": gymnasium.__version__,
        "torch": torch.__version__,
        "numpy": np.__version__,
        "opencv": cv2.__version__,
        "numba": numba.__version__,
        "machine": f"{platform.machine()}, {os.cpu_count()} cpus, {platform.platform()}",
        "threads": thread_settings(),
    }


def code_fingerprint() -> str:
    """SHA-256 of the packages, assets and run rules (``compare_search.py``,
    ``clutter_rounds.py``) a run depends on (their files, by path and bytes).

    Any change there (code, evaluator weights, meshes, scene) can change a recorded run, so a
    resumed run refuses results with another fingerprint rather than mixing them.
    """
    import agents
    from grasp_env.paths import assets_dir

    digest = hashlib.sha256()
    folders = {"agents": Path(agents.__file__).resolve().parent,
               "grasp_env": Path(grasp_env.__file__).resolve().parent,
               "assets": assets_dir().resolve()}
    files = [(label, folder, path) for label, folder in folders.items()
             for path in sorted(folder.rglob("*"))]
    here = Path(__file__).resolve().parent  # the rules of a run: what a run does, records
    files += [("benchmarks", here, here / name) for name in ("compare_search.py",
                                                             "clutter_rounds.py")]
    for label, folder, path in files:
        if path.is_file() and "__pycache__" not in path.parts:
            name = f"{label}/{path.relative_to(folder).as_posix()}"
            digest.update(name.encode() + b"\0")
            digest.update(path.read_bytes())
    return digest.hexdigest()


def episode_seed(obj: str, seed: int) -> int:
    """The seed agents are reset with on scene ``(obj, seed)``: a checksum of both, the same in
    every process (unlike ``hash``)."""
    return zlib.crc32(f"{obj}/{seed}".encode())


def video_path(out: Path, obj: str, spec: str, seed: int) -> Path:
    """Where ``--video`` writes a run: always inside ``out/videos``, even for an object given
    as a mesh path or an agent argument holding one (``/`` and the like become ``_``)."""
    return Path(out) / "videos" / re.sub(r"[^A-Za-z0-9._-]", "_", f"{obj}__{spec}__{seed}.mp4")


def run_scene(
    env, agents: dict, obj: str, seed: int, execute: bool, out: Path, video: bool
) -> tuple[list[dict], dict]:
    """All agents on one scene; returns the run records and the image with rectangles."""
    obs, _ = env.reset(seed=seed)
    runs, drawn = [], {}
    for spec, agent in agents.items():
        agent.reset(seed=episode_seed(obj, seed))
        with single_threaded_torch():  # plug-ins' torch too: see agents.threads
            result = agent.search(obs)
        rect = np.asarray(result.rectangle, dtype=np.float32)
        found = bool(result.found)
        record = {
            "object": obj,
            "agent": spec,
            "seed": seed,
            "seconds": float(result.seconds),
            "evaluations": int(result.evaluations),
            "score": _finite_or_none(result.score),
            "success": None,
            "lift_height": None,
            "rectangle": [float(v) for v in rect] if found else None,
            "failure": None,
        }
        if not found:
            # Its rectangle (NaN) means nothing: not executed, a failed lift if lifts count.
            record.update(success=False if execute else None, failure="nothing_found")
        elif execute:
            info = env.unwrapped.execute_rectangle(rect)
            record.update(
                success=bool(info["success"]),
                lift_height=float(info["lift_height"]),
                failure=info["failure"],
            )
            if video:
                _save_video(env.render(), video_path(out, obj, spec, seed))
        runs.append(record)
        if found:
            drawn[spec] = rect
    return runs, {"rgb": obs["rgb"], "rectangles": drawn}


def _save_video(frames, path: Path) -> None:
    import cv2

    if not frames:
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    h, w = frames[0].shape[:2]
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 25, (w, h))
    for frame in frames:
        writer.write(cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
    writer.release()


def select_runs(runs: list[dict], objects, agents, seeds) -> tuple[list[dict], int]:
    """The runs a command reports: its objects, agents and seeds only, on the scenes
    ``(object, seed)`` that every one of its agents has run (so that no agent's figures
    cover scenes another's lack); returns them and the number of such scenes.

    ``results.json`` may hold more (a resumed ``--out`` keeps earlier runs of other agents
    or seeds); they stay there but are not summarised.
    """
    objects, agents, seeds = set(objects), list(agents), set(seeds)
    wanted = [r for r in runs
              if r["object"] in objects and r["agent"] in agents and r["seed"] in seeds]
    by_scene: dict = {}
    for r in wanted:
        by_scene.setdefault((r["object"], r["seed"]), set()).add(r["agent"])
    complete = {scene for scene, have in by_scene.items() if have >= set(agents)}
    return [r for r in wanted if (r["object"], r["seed"]) in complete], len(complete)


def _finite_or_none(value) -> float | None:
    """A score for results.json: JSON has no NaN, so an absent score is null."""
    value = float(value)
    return value if np.isfinite(value) else None


def summarize(runs: list[dict]) -> dict:
    """``{agent: {object: figures}}``: median seconds and evaluations, mean score, lifts
    (``successes`` of ``executed``, ``success_rate``) and the number of runs ``n``."""
    summary: dict = {}
    for r in runs:
        summary.setdefault(r["agent"], {}).setdefault(r["object"], []).append(r)
    for per_object in summary.values():
        for obj, rs in per_object.items():
            executed = [x["success"] for x in rs if x["success"] is not None]
            scores = [x["score"] for x in rs if x["score"] is not None]
            per_object[obj] = {
                "seconds_median": statistics.median(x["seconds"] for x in rs),
                "successes": sum(bool(x) for x in executed),
                "executed": len(executed),
                "evaluations_median": statistics.median(x["evaluations"] for x in rs),
                # Over the searches that scored their answer (nothing-found and unscored
                # plug-ins' answers have no score).
                "score_mean": statistics.fmean(scores) if scores else None,
                "success_rate": statistics.fmean(executed) if executed else None,
                "n": len(rs),
            }
    return summary


def load_previous(path: Path, config: dict) -> list[dict]:
    """Runs already recorded in ``path`` that ``config`` (as results.json records it) would
    repeat."""
    if not path.exists():
        return []
    try:
        old = json.loads(path.read_text())
        runs = old["runs"]
    except (OSError, ValueError, KeyError, TypeError) as error:
        raise ValueError(
            f"{path} exists but is not a results file ({error}); use another --out"
        ) from None
    recorded = old.get("config") or {}
    if recorded.get("execute") != config["execute"]:
        raise ValueError(f"{path} was made with execute={not config['execute']}; "
                         "use another --out")
    if recorded.get("evaluator") != config["evaluator"]:
        raise ValueError(f"{path} was made with evaluator {recorded.get('evaluator')}, not "
                         f"{config['evaluator']}; use another --out")
    for key in ("scene", "n_objects", "randomize"):
        if recorded.get(key) != config.get(key):
            raise ValueError(f"{path} was made with {key}={recorded.get(key)!r}, not "
                             f"{config.get(key)!r}; use another --out")
    if recorded.get("depth_noise") != config["depth_noise"]:
        raise ValueError(f"{path} was made with depth_noise={recorded.get('depth_noise')!r}, "
                         f"not {config['depth_noise']!r}; use another --out")
    if recorded.get("fingerprint") != config["fingerprint"]:
        raise ValueError(f"{path} was recorded by other code or assets (fingerprint "
                         f"{(recorded.get('fingerprint') or 'none')[:12]}, now "
                         f"{config['fingerprint'][:12]}); use another --out")
    return runs


def _fill_missing_images(images: dict, runs: list[dict], config: Config) -> None:
    """Re-render (no search) the first scene of objects that a resumed run skipped."""
    from grasp_env.env import PyramidGraspEnv

    for obj in config.objects:
        if obj in images:
            continue
        seed = 0  # the first seed of every run
        rects = {
            r["agent"]: np.array(r["rectangle"])
            for r in runs
            if r["object"] == obj and r["seed"] == seed and r["agent"] in config.agents
            and r["rectangle"] is not None  # a search that found nothing drew nothing
        }
        env = PyramidGraspEnv(object=obj, depth_noise=config.depth_noise,
                              randomize=config.randomize)
        obs, _ = env.reset(seed=seed)
        env.close()
        images[obj] = {"rgb": obs["rgb"], "rectangles": rects}


def _first_clutter_frame(runs: list[dict], config: Config) -> dict | None:
    """Seed 0's initial frame and every agent's first rectangle there, re-rendered (no search)
    for a resumed run that did not play seed 0 itself."""
    from grasp_env.clutter_env import PyramidGraspClutterEnv

    rounds = [r for r in runs if r["object"] == config.scene and r["seed"] == 0
              and r["agent"] in config.agents]
    if not rounds:
        return None
    rects = {}
    for r in rounds:
        executed = [a for a in r["attempts"] if a["rectangle"] is not None]
        if executed:
            rects[r["agent"]] = np.array(executed[0]["rectangle"])
    env = PyramidGraspClutterEnv(layout=config.scene, n_objects=config.n_objects,
                                 objects=clutter_objects(config), depth_noise=config.depth_noise,
                                 randomize=config.randomize)
    obs, _ = env.reset(seed=0)
    env.close()
    return {"rgb": obs["rgb"], "rectangles": rects}


# Per process: one env per object, built once and reused for every scene (compiling a
# scene is far costlier than a search). Agents are built afresh and reset for every scene,
# so an agent with state (a random one) gives the same result whatever ran before it: a
# resumed or multi-worker run equals a fresh one.
_WORKER_STATE: dict = {}


def _scene_task(payload):
    """Run every agent on one (object, seed) scene; the worker entry point."""
    config, (obj, seed), out, video = payload
    from grasp_env.env import PyramidGraspEnv

    key = (config.depth_noise, config.randomize, video)
    if key not in _WORKER_STATE:
        _WORKER_STATE.clear()
        _WORKER_STATE[key] = {}
    envs = _WORKER_STATE[key]
    agents = build_agents(config.agents, config.evaluator)
    for agent in agents.values():
        agent.load()  # weights and compiled kernels, before any clock starts
    if obj not in envs:
        envs[obj] = PyramidGraspEnv(
            object=obj,
            depth_noise=config.depth_noise,
            render_mode="rgb_array_list" if video else None,
            randomize=config.randomize,
        )
    return run_scene(envs[obj], agents, obj, seed, config.execute, Path(out), video)


def _clutter_task(payload):
    """Every agent's clear-the-table round on one seed's scene; the worker entry point."""
    config, (scene, seed), out, video = payload
    from grasp_env.clutter_env import PyramidGraspClutterEnv

    key = ("clutter", config.depth_noise, config.randomize, scene, config.n_objects,
           config.objects, video)
    if key not in _WORKER_STATE:
        _WORKER_STATE.clear()
        _WORKER_STATE[key] = PyramidGraspClutterEnv(
            layout=scene, n_objects=config.n_objects, objects=clutter_objects(config),
            depth_noise=config.depth_noise, randomize=config.randomize,
            render_mode="rgb_array_list" if video else None)
    env = _WORKER_STATE[key]
    agents = build_agents(config.agents, config.evaluator)
    for agent in agents.values():
        agent.load()
    runs, first, frame = [], {}, None
    for spec, agent in agents.items():
        record, rect, frame = clutter_rounds.play_round(env, agent, seed,
                                                        episode_seed(scene, seed))
        runs.append({"object": scene, "agent": spec, "seed": seed} | record)
        if rect is not None:
            first[spec] = rect
    # The figure shows seed 0 only: other seeds send no image back.
    return runs, ({"rgb": frame["rgb"], "rectangles": first} if seed == 0 else None)


def clutter_objects(config: Config):
    """``--objects`` as the clutter env takes it: a set's name, or the names and paths."""
    if len(config.objects) == 1 and config.objects[0] in ("catalogue", "paper", "ycb"):
        return config.objects[0]
    return list(config.objects)


def main(argv=None) -> int:
    config = parse(Config, argv)
    out = Path(config.out)
    recorded = config.record() | {"fingerprint": code_fingerprint()}
    with ExitStack() as held:
        try:
            if config.clutter:  # fail fast, before anything is written
                from grasp_env.clutter_env import PyramidGraspClutterEnv

                PyramidGraspClutterEnv(layout=config.scene, n_objects=config.n_objects,
                                       objects=clutter_objects(config)).close()
            else:
                for obj in config.objects:
                    grasp_env.load_object(obj)
            build_agents(config.agents, config.evaluator)
            load_previous(out / "results.json", recorded)  # refuse stale results, writing nothing
            # One run per --out: a second one would rewrite results.json without the first's
            # runs. Held until the report is written; the kernel releases it if we are killed.
            held.enter_context(exclusive_lock(out / ".lock", "another compare_search run"))
            runs = load_previous(out / "results.json", recorded)  # now nobody else writes it
        except ValueError as error:
            print(f"error: {error}", file=sys.stderr)
            return 2
        return _run(config, out, recorded, runs)


def _run(config: Config, out: Path, recorded: dict, runs: list[dict]) -> int:
    """Run the scenes ``runs`` lacks, then write results.json and the report."""
    from tqdm import tqdm

    from benchmarks import report

    recorded["versions"] = _versions()
    done = {(r["object"], r["agent"], r["seed"]) for r in runs}
    todo = [
        (o, s)
        for o in config.scene_keys()
        for s in range(config.seeds)
        if any((o, a, s) not in done for a in config.agents)
    ]
    images: dict = {}
    summarize_runs = clutter_rounds.summarize if config.clutter else summarize

    def reported() -> tuple[list[dict], int]:
        return select_runs(runs, config.scene_keys(), config.agents, range(config.seeds))

    def save():
        payload = {"config": recorded, "runs": runs, "summary": summarize_runs(reported()[0])}
        write_atomically(out / "results.json", json.dumps(payload, indent=1))

    t0 = time.perf_counter()
    bar = tqdm(total=len(todo), desc="scenes", unit="scene")
    # One task per scene, every agent inside it (side by side on one core), results in the
    # order scenes finish; a scene retried after a lost worker is recorded once (`done`).
    task = _clutter_task if config.clutter else _scene_task
    outcomes = run_tasks(task, [(config, scene, out, config.video) for scene in todo],
                         config.backend, config.workers, config.address)
    try:
        for _, (scene_runs, image) in outcomes:
            fresh = [r for r in scene_runs if (r["object"], r["agent"], r["seed"]) not in done]
            runs.extend(fresh)
            done.update((r["object"], r["agent"], r["seed"]) for r in fresh)
            obj, seed = scene_runs[0]["object"], scene_runs[0]["seed"]
            if seed == 0:  # the figures show seed 0, whichever scene finishes first
                images.setdefault(obj, image)
            save()
            bar.update()
    except KeyboardInterrupt:
        save()
        print(f"\ninterrupted: {len(runs)} runs saved in {out / 'results.json'}; rerun to resume")
        return 130
    finally:
        outcomes.close()  # cancels the scenes not finished, stops the workers started
        bar.close()
    save()
    shown, scenes = reported()
    summary = summarize_runs(shown)
    if config.clutter:
        image = images.get(config.scene) or _first_clutter_frame(runs, config)
        clutter_rounds.write_report(out, recorded | {"agents": list(config.agents)}, summary,
                                    image, scenes=scenes)
        print(clutter_rounds.console_table(summary, config.agents, config.scene))
    else:
        _fill_missing_images(images, runs, config)
        report.write_report(out, recorded, summary, images, scenes=scenes)
        print(report.console_table(summary, config.agents))
    others = len(runs) - len(shown)
    print(
        f"\n{len(shown)} runs on {scenes} scenes in {time.perf_counter() - t0:.0f} s"
        + (f" ({others} more in results.json, of other objects, agents or seeds)" if others
           else "")
        + f"; wrote {out / 'results.json'}, {out / 'report.md'} and figures"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
