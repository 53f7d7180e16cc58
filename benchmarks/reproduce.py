"""Rerun a slice of a committed result and report what differs, run by run.

    python -m benchmarks.reproduce docs/compare_search
    python -m benchmarks.reproduce docs/compare_search --objects shovel --seeds 5
    python -m benchmarks.reproduce docs/compare_clutter_pile --seeds 0..3

Reads ``DIR/results.json`` (validated: :mod:`benchmarks.results`), runs its settings (scene
kind, objects, agents, depth noise, randomization, evaluator, round size) on the slice asked
for (default: everything the file's last command covered) into ``--out`` with compare_search's
runner, then compares every run both have: the rectangle, the evaluations, the outcome
(success and failure reason) and the score; clutter rounds attempt by attempt, and how each
round ended. Timings are not compared. Prints the counts per object and the first
differences and writes ``reproduce.json`` into ``--out``. A slice the file does not hold
(an object, agent or seed it has no run of) is refused before anything runs.

One tolerance rule for every float compared (a rectangle's five numbers, a score):
``a`` and ``b`` are the same when ``|a - b| <= TOLERANCE * max(1, |a|, |b|)``
(:data:`TOLERANCE` = 1e-4: float32 noise on a pixel coordinate passes, a score moved by
0.001 does not). Integers, booleans and strings must be equal. The verdict is ``identical``
(every field bit for bit), ``identical within 1e-4`` (some float differs, below the rule)
or ``DIFFERENT`` (a field differs beyond it, or nothing could be compared); the exit code is
0 for the first two, 1 for the last.

The recorded package versions and code digest are compared too. When the code differs, the
commit the committed runs were made at is named with the files the runs depend on that
changed since (``git diff``): identical runs say those changes did not matter for the
slice, differing ones may come from them. Where ``DIR/scene_digest.json`` exists (made by
``python -m benchmarks.scene_digest`` on the machine of the committed runs), this machine's
digests of the slice's objects and seeds that it holds are compared with it, and for each
scene the first stage that differs is named (the loader's pieces and textures, the camera
pose, the reference rectangles, the colour image, the depth image); a run that differs
where every stage is identical differs in the search or the physics after the observation.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Literal

import tyro

from benchmarks import compare_search, runner, scene_digest
from benchmarks.fingerprint import RUN_RULES, code_fingerprint, package_versions
from benchmarks.results import load
from grasp_env.cli import names, parse, shared
from grasp_env.util.files import check_output_dir, write_atomically

TOLERANCE = 1e-4
"""The one tolerance of every float compared (see the module docstring)."""
FIELDS = ("rectangle", "evaluations", "success", "failure", "score")
DIGEST_FILE = "scene_digest.json"


def same(a, b) -> tuple[bool, bool]:
    """``(within the rule, bit for bit)`` for two recorded values: floats (or lists of them)
    by :data:`TOLERANCE`, anything else by equality."""
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        pairs = [same(x, y) for x, y in zip(a, b, strict=True)]
        return all(p[0] for p in pairs), all(p[1] for p in pairs)
    numbers = all(isinstance(v, int | float) and not isinstance(v, bool) for v in (a, b))
    if numbers and (isinstance(a, float) or isinstance(b, float)):
        if a == b or (math.isnan(a) and math.isnan(b)):
            return True, True
        return abs(a - b) <= TOLERANCE * max(1.0, abs(a), abs(b)), False
    return a == b, a == b


@dataclass
class Config:
    """Rerun a committed result's slice and compare (python -m benchmarks.reproduce DIR)."""

    directory: tyro.conf.Positional[str]
    """A folder holding a results.json (e.g. docs/compare_search)."""
    # The slice to rerun: --objects (single-object results), --agents, --seeds.
    objects: Annotated[tuple[str, ...] | None, shared("objects", "the file's objects")] = None
    agents: Annotated[tuple[str, ...] | None, names("the file's agents", "SPEC [SPEC ...]")] = (
        None)
    """Agents to rerun."""
    seeds: Annotated[str | None, shared("seeds", "the file's seeds")] = None
    out: Annotated[Path | None, shared("out", "results/reproduce/<DIR's name>")] = None
    workers: Annotated[int, shared("workers", "1")] = 1
    backend: Annotated[Literal["local", "ray"], shared("backend", "local")] = "local"
    limit: int = 10
    """Differences printed (all are in reproduce.json)."""

    def __post_init__(self):
        if self.out is None:
            self.out = (Path("results") / "reproduce" / Path(self.directory).resolve().name)

    def check(self) -> None:
        if not (Path(self.directory) / "results.json").is_file():
            raise ValueError(f"{self.directory} holds no results.json")
        if not str(self.out).strip():
            raise ValueError("--out must name a directory, got an empty string")
        if Path(self.out).resolve() == Path(self.directory).resolve():
            raise ValueError("--out must not be the directory being reproduced")
        check_output_dir(self.out)
        if self.seeds is not None:
            compare_search.parse_seeds(self.seeds)


def rerun_config(recorded: dict, args: Config) -> compare_search.Config:
    """compare_search's config for the slice of ``recorded`` (a results.json's config)."""
    stages = {k: v for k, v in recorded["evaluator"].items() if k != "files"}
    start, stop = recorded["seeds"]
    config = compare_search.Config(
        scene=recorded["scene"], objects=args.objects or tuple(recorded["objects"]),
        n_objects=recorded["n_objects"], agents=args.agents or tuple(recorded["agents"]),
        seeds=args.seeds or f"{start}..{stop}", out=args.out, workers=args.workers,
        backend=args.backend, execute=recorded["execute"],
        depth_noise=recorded["depth_noise"], randomize=recorded["randomize"],
        robot=recorded["robot"],
        evaluator=",".join(f"{k}={v}" for k, v in stages.items()), suite=recorded["suite"])
    config.check()
    unknown = [a for a in config.agents if a not in recorded["agents"]]
    if unknown:
        raise ValueError(f"{args.directory} has no runs of agent {unknown[0]!r}")
    return config


def _flat(runs: list[dict]) -> dict:
    """``{(scene or object, agent, seed[, attempt]): record}``; a round's attempts apart."""
    flat = {}
    for r in runs:
        key = (runner.scene_of(r), r["agent"], r["seed"])
        if "attempts" in r:
            flat[(*key, "round")] = {"ended": r["ended"], "successes": r["successes"]}
            for i, attempt in enumerate(r["attempts"]):
                flat[(*key, i)] = attempt
        else:
            flat[key] = r
    return flat


def compare(committed: list[dict], rerun: list[dict]) -> dict:
    """Run-by-run differences of the runs both lists have (see the module docstring)."""
    old, new = _flat(committed), _flat(rerun)
    common = [k for k in new if k in old]
    counts = {f: 0 for f in (*FIELDS, "ended")}
    per_scene: dict = {}
    examples, largest, below = [], 0.0, 0
    for key in common:
        a, b = old[key], new[key]
        for field in (("ended", "successes") if key[-1] == "round" else FIELDS):
            va, vb = a.get(field), b.get(field)
            if field == "score" and va is not None and vb is not None:
                largest = max(largest, abs(va - vb))
            within, exact = same(va, vb)
            below += within and not exact
            if not within:
                name = "ended" if field == "successes" else field
                counts[name] += 1
                per_scene.setdefault(key[0], {}).setdefault(name, 0)
                per_scene[key[0]][name] += 1
                examples.append({"run": list(map(str, key)), "field": field,
                                 "committed": va, "rerun": vb})
    missing = [list(map(str, k)) for k in new if k not in old]
    identical = bool(common) and not any(counts.values()) and not missing
    verdict = ("DIFFERENT" if not identical else "identical" if not below
               else f"identical within {TOLERANCE:g}")
    return {"compared": len(common), "not_in_committed": missing, "differing": counts,
            "per_scene": per_scene, "largest_score_difference": largest,
            "below_tolerance": below, "tolerance": TOLERANCE, "differences": examples,
            "identical": identical, "verdict": verdict}


def missing_from(committed: list[dict], config: compare_search.Config) -> str | None:
    """What of ``config``'s slice ``committed`` holds no run of (one phrase), or None."""
    held = {(runner.scene_of(r), r["agent"], r["seed"]) for r in committed}
    scenes = (config.scene,) if config.clutter else config.object_names()
    for scene in scenes:
        if not any(k[0] == scene for k in held):
            return f"no runs of {scene!r}"
    for agent in config.agents:
        lacking = [(scene, s) for s in range(*config.seed_range) for scene in scenes
                   if (scene, agent, s) not in held]
        if lacking:
            have = sorted({k[2] for k in held if k[1] == agent})
            span = f"{have[0]}..{have[-1] + 1}" if have else "none"
            return (f"no run of {agent!r} on {lacking[0][0]} seed {lacking[0][1]} "
                    f"({len(lacking)} runs of the slice missing; its seeds: {span})")
    return None


def code_note(committed: dict) -> str | None:
    """Whether the committed runs were made by other code, and if so what changed since
    (the files the runs depend on, from git), as one note; None when the code is the same."""
    recorded, now = committed["config"]["fingerprint"]["code"], code_fingerprint()
    if recorded == now:
        return None
    commits = [i.get("git_commit") for i in committed["invocations"] if i.get("git_commit")]
    head = (f"the committed runs were made by other code or assets (code digest "
            f"{recorded[:12]}, now {now[:12]}")
    if not commits:
        return head + "; no git commit recorded)"
    root = Path(__file__).resolve().parents[1]
    paths = ["grasp_env", "agents", "assets", *(f"benchmarks/{f}" for f in RUN_RULES)]
    try:
        done = subprocess.run(["git", "diff", "--name-only", commits[-1], "--", *paths],
                              cwd=root, capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.SubprocessError):
        done = None
    if done is None or done.returncode != 0:
        return head + f"; made at commit {commits[-1][:12]}, which this checkout lacks)"
    changed = done.stdout.split()
    more = f" and {len(changed) - 8} more" if changed[8:] else ""
    listed = f": {', '.join(changed[:8])}{more}" if changed else ""
    return (head + f"; made at commit {commits[-1][:12]}): {len(changed)} files the runs "
            f"depend on changed since{listed}. Identical runs below mean those changes did "
            "not matter for this slice; differing ones may come from them")


def stage_report(directory: Path, config: compare_search.Config) -> tuple[list[str], dict]:
    """This machine's scene digests against ``directory``'s :data:`DIGEST_FILE`, for the
    slice's objects and seeds the file holds: lines naming each scene's first differing
    stage, and the report's ``stages`` entry ({} when there is no file or no overlap)."""
    path = directory / DIGEST_FILE
    if config.clutter or not path.is_file():
        return [], {}
    try:
        recorded = scene_digest.read_digests(path)
    except ValueError as error:
        return [f"scene digests: {error}"], {}
    objects = [o for o in config.object_names() if o in recorded["objects"]]
    held = sorted({int(k.split("/")[0]) for o in objects
                   for k in recorded["objects"][o]["scenes"]} & set(range(*config.seed_range)))
    if not objects or not held:
        return [f"scene digests: {path} holds none of this slice's objects and seeds"], {}
    mine = scene_digest.digests(objects, held, progress=False)
    firsts = {}
    for name in objects:
        loader = scene_digest.first_difference(recorded["objects"][name]["object"],
                                               mine["objects"][name]["object"])
        for key, scene in recorded["objects"][name]["scenes"].items():
            if key in mine["objects"][name]["scenes"]:
                details = [f"the loader's {loader[0]}"] if loader else []
                details += scene_digest.scene_difference(scene,
                                                         mine["objects"][name]["scenes"][key])
                firsts[f"{name} seed {key}"] = details[0] if details else None
    differing = {k: v for k, v in firsts.items() if v}
    lines = [f"scene digests ({path}, made on {scene_digest.cpu_line(recorded.get('cpu'))}): "
             f"{len(firsts) - len(differing)} of {len(firsts)} scenes identical at every stage"
             + ("" if differing else "; a run that differs does so in the search or the "
                "physics, after the observation")]
    lines += [f"  {scene}: first differs at {stage}" for scene, stage in differing.items()]
    return lines, {"file": str(path), "first_differing": firsts}


def main(argv=None) -> int:
    args = parse(Config, argv)
    source = Path(args.directory) / "results.json"
    try:
        committed = load(source)
        config = rerun_config(committed["config"], args)
        lacking = missing_from(committed["runs"], config)
        if lacking:
            raise ValueError(f"{args.directory} holds {lacking}; reproduce reruns only what "
                             "the file holds (choose --objects, --agents, --seeds within it)")
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    notes = [note] if (note := code_note(committed)) else []
    versions = {k: (v, package_versions().get(k)) for k, v in
                committed["config"]["versions"].items() if package_versions().get(k) != v}
    if versions:
        notes.append("other versions: " + ", ".join(f"{k} {a} (now {b})"
                                                   for k, (a, b) in versions.items()))
    status = runner.run(config, argv, module="benchmarks.reproduce")
    if status != 0:
        return status
    rerun = load(Path(config.out) / "results.json")
    keys = (config.scene,) if config.clutter else config.object_names()
    mine, _ = runner.select_runs(rerun["runs"], keys, config.agents, range(*config.seed_range))
    stage_lines, stages = stage_report(Path(args.directory), config)
    report = compare(committed["runs"], mine) | {"source": str(source), "notes": notes,
                                                 "stages": stages,
                                                 "rerun": str(Path(config.out))}
    write_atomically(Path(config.out) / "reproduce.json", json.dumps(report, indent=1))
    for note in notes:
        print(f"note: {note}")
    d = report["differing"]
    print(f"\n{report['compared']} runs compared with {source}: "
          + ", ".join(f"{d[f]} {f}" for f in (*FIELDS, "ended") if f != "ended"
                      or config.clutter)
          + f" differ beyond the tolerance (scores by up to "
            f"{report['largest_score_difference']:.3g}; {report['below_tolerance']} values "
            f"differ below it)")
    for scene, fields in sorted(report["per_scene"].items()):
        print(f"  {scene}: " + ", ".join(f"{n} {f}" for f, n in fields.items()))
    for example in report["differences"][:args.limit]:
        print(f"  {'/'.join(example['run'])} {example['field']}: {example['committed']} -> "
              f"{example['rerun']}")
    if report["not_in_committed"]:
        print(f"  {len(report['not_in_committed'])} rerun runs are not in the committed file")
    for line in stage_lines:
        print(line)
    print(report["verdict"], f"(details: {Path(config.out) / 'reproduce.json'})")
    return 0 if report["identical"] else 1


if __name__ == "__main__":
    sys.exit(main())
