"""Rerun a slice of a committed result and report what differs, run by run.

    python -m benchmarks.reproduce docs/compare_search
    python -m benchmarks.reproduce docs/compare_search --objects shovel --seeds 5
    python -m benchmarks.reproduce docs/compare_clutter_pile --seeds 0..3

Reads ``DIR/results.json`` (validated: :mod:`benchmarks.results`), runs its settings (scene
kind, objects, agents, depth noise, randomization, evaluator, round size) on the slice asked
for (default: everything the file's last command covered) into ``--out`` with compare_search's
runner, then compares every run both have: the rectangle (exactly), the evaluations, the
outcome (success and failure reason) and the score (beyond 1e-4); clutter rounds attempt by
attempt, and how each round ended. Timings are not compared. Prints the counts per object
and the first differences, writes ``reproduce.json`` into ``--out`` and exits 0 when no
rectangle, evaluation count or outcome differs, 1 otherwise. The recorded code digest and
package versions are compared too: a difference there is named first, since it may explain
the rest.
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Literal

import tyro

from benchmarks import compare_search, runner
from benchmarks.fingerprint import code_fingerprint, package_versions
from benchmarks.results import load
from grasp_env.cli import names, parse
from grasp_env.files import check_output_dir, write_atomically

SCORE_TOLERANCE = 1e-4
FIELDS = ("rectangle", "evaluations", "success", "failure", "score")
OUTCOMES = ("rectangle", "evaluations", "success", "failure")


@dataclass
class Config:
    """Rerun a committed result's slice and compare (python -m benchmarks.reproduce DIR)."""

    directory: tyro.conf.Positional[str]
    """A folder holding a results.json (e.g. docs/compare_search)."""
    objects: Annotated[tuple[str, ...] | None, names("the file's objects")] = None
    """Objects to rerun (single-object results)."""
    agents: Annotated[tuple[str, ...] | None, names("the file's agents", "SPEC [SPEC ...]")] = (
        None)
    """Agents to rerun."""
    seeds: Annotated[str | None, names("the file's seeds", "N|A..B")] = None
    """Seeds to rerun: a count N (0 to N - 1) or a range A..B."""
    out: Annotated[str | None, names("results/reproduce/<DIR's name>", "DIR")] = None
    """Where the rerun writes (a rerun with the same one resumes)."""
    workers: int = 1
    """Scenes run at once."""
    backend: Literal["local", "ray"] = "local"
    """Where the scenes run."""
    limit: int = 10
    """Differences printed (all are in reproduce.json)."""

    def __post_init__(self):
        if self.out is None:
            self.out = str(Path("results") / "reproduce" / Path(self.directory).resolve().name)

    def check(self) -> None:
        if not (Path(self.directory) / "results.json").is_file():
            raise ValueError(f"{self.directory} holds no results.json")
        if not self.out.strip():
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
    examples, largest = [], 0.0
    for key in common:
        a, b = old[key], new[key]
        for field in (("ended", "successes") if key[-1] == "round" else FIELDS):
            va, vb = a.get(field), b.get(field)
            if field == "score" and va is not None and vb is not None:
                largest = max(largest, abs(va - vb))
                same = abs(va - vb) <= SCORE_TOLERANCE
            else:
                same = va == vb
            if not same:
                name = "ended" if field == "successes" else field
                counts[name] += 1
                per_scene.setdefault(key[0], {}).setdefault(name, 0)
                per_scene[key[0]][name] += 1
                examples.append({"run": list(map(str, key)), "field": field,
                                 "committed": va, "rerun": vb})
    missing = [list(map(str, k)) for k in new if k not in old]
    return {"compared": len(common), "not_in_committed": missing, "differing": counts,
            "per_scene": per_scene, "largest_score_difference": largest,
            "differences": examples,
            "identical": not any(counts[f] for f in (*OUTCOMES, "ended")) and not missing}


def main(argv=None) -> int:
    args = parse(Config, argv)
    source = Path(args.directory) / "results.json"
    try:
        committed = load(source)
        config = rerun_config(committed["config"], args)
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    notes = []
    if committed["config"]["fingerprint"]["code"] != code_fingerprint():
        notes.append("the committed runs were made by other code or assets (code digest "
                     f"{committed['config']['fingerprint']['code'][:12]}, now "
                     f"{code_fingerprint()[:12]})")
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
    report = compare(committed["runs"], mine) | {"source": str(source), "notes": notes,
                                                 "rerun": str(Path(config.out))}
    write_atomically(Path(config.out) / "reproduce.json", json.dumps(report, indent=1))
    for note in notes:
        print(f"note: {note}")
    d = report["differing"]
    print(f"\n{report['compared']} runs compared with {source}: "
          + ", ".join(f"{d[f]} {f}" for f in (*FIELDS, "ended") if f != "ended"
                      or config.clutter)
          + f" differ (scores by up to {report['largest_score_difference']:.3g})")
    for scene, fields in sorted(report["per_scene"].items()):
        print(f"  {scene}: " + ", ".join(f"{n} {f}" for f, n in fields.items()))
    for example in report["differences"][:args.limit]:
        print(f"  {'/'.join(example['run'])} {example['field']}: {example['committed']} -> "
              f"{example['rerun']}")
    if report["not_in_committed"]:
        print(f"  {len(report['not_in_committed'])} rerun runs are not in the committed file")
    print("identical" if report["identical"] else "DIFFERENT", f"(details: "
          f"{Path(config.out) / 'reproduce.json'})")
    return 0 if report["identical"] else 1


if __name__ == "__main__":
    sys.exit(main())
