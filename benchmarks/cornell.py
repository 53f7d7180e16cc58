"""The Cornell rectangle metric held against lifts: does "metric-correct" predict "lifted"?

    python -m benchmarks.cornell DIR [DIR ...]

Every executed rectangle of a benchmark run is also judged by the rectangle metric of the
grasping literature (:mod:`grasp_env.geometry.metrics`: Jaccard index > 25 % and jaw angle
within 30 degrees of one of the env's reference rectangles, the known-good grasps of the
frame the agent saw): results.json records it as ``cornell_correct`` beside ``success``.
Per agent this module counts, over the executed rectangles with a verdict:

* *metric-correct*: the share the metric calls correct;
* *precision*: of those, the share that lifted;
* *recall*: of the lifted ones, the share the metric calls correct;
* *lifts called wrong*: of the lifted ones, the share the metric calls wrong (1 - recall);
* *agreement*: the share where the metric and the lift agree.

A results.json recorded before the field existed (single-object runs) is judged here: each
scene is made again from its seed (no search, no physics) and the recorded rectangle matched
against its reference rectangles.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import tyro

from benchmarks.tables import table
from grasp_env.cli import parse


def cornell_correct(env, rectangle) -> bool | None:
    """The metric's verdict on ``rectangle`` against ``env``'s reference rectangles of the
    current frame (call it before the grasp is executed); None for no rectangle. A frame
    with no reference rectangle calls every rectangle wrong (a miss, as in Cornell)."""
    from grasp_env.geometry.metrics import grasp_matches

    if rectangle is None or not np.all(np.isfinite(np.asarray(rectangle, dtype=np.float64))):
        return None
    references, _ = env.unwrapped.reference_rectangles(with_owners=True)  # any object's
    return bool(grasp_matches(rectangle, references))


def judged(runs: list[dict]) -> list[tuple[str, bool, bool]]:
    """``(agent, metric-correct, lifted)`` of every executed rectangle with a verdict: single
    runs and clutter attempts alike."""
    out = []
    for r in runs:
        for item in r.get("attempts", [r]):
            correct, lifted = item.get("cornell_correct"), item.get("success")
            if correct is not None and lifted is not None and item.get("rectangle"):
                out.append((r["agent"], bool(correct), bool(lifted)))
    return out


def agreement(runs: list[dict], agent: str) -> dict:
    """The figures of the module docstring for ``agent``'s runs (None where undefined)."""
    pairs = [(c, lifted) for a, c, lifted in judged(runs) if a == agent]
    n = len(pairs)
    correct = sum(c for c, _ in pairs)
    lifted = sum(lifted for _, lifted in pairs)
    both = sum(c and lifted for c, lifted in pairs)
    agree = sum(c == lifted for c, lifted in pairs)

    def share(part, whole):
        return part / whole if whole else None

    return {"rectangles": n, "metric_correct": share(correct, n), "lifted": share(lifted, n),
            "precision": share(both, correct), "recall": share(both, lifted),
            "lifts_called_wrong": share(lifted - both, lifted), "agreement": share(agree, n)}


def _cell(value) -> str:
    return "n/a" if value is None else f"{value:.0%}"


def markdown_rows(figures: dict[str, dict], label: str = "agent") -> str:
    """A table of :func:`agreement` figures, one row per key of ``figures``."""
    rows = [[key, str(f["rectangles"]), _cell(f["metric_correct"]), _cell(f["lifted"]),
             _cell(f["precision"]), _cell(f["recall"]), _cell(f["lifts_called_wrong"]),
             _cell(f["agreement"])] for key, f in figures.items()]
    return table(rows, [label, "rectangles", "metric-correct", "lifted", "precision",
                        "recall", "lifts called wrong", "agreement"])


def report_section(runs: list[dict], agents) -> list[str]:
    """The report's section on the metric (markdown lines); empty if no run has a verdict."""
    figures = {a: agreement(runs, a) for a in agents}
    if not any(f["rectangles"] for f in figures.values()):
        return []
    return ["## The Cornell rectangle metric against lift", "",
            "Each executed rectangle judged by the rectangle metric (Jaccard > 25 %, angle "
            "< 30 degrees against the env's reference rectangles of the frame): the share it "
            "calls correct, and how well that predicts a lift (precision and recall of "
            "metric-correct for lifted; lifts called wrong = 1 - recall).", "",
            markdown_rows(figures), ""]


def backfill(runs: list[dict], depth_noise: str, randomize: str) -> list[dict]:
    """``runs`` with ``cornell_correct`` judged where a single-object run lacks it (each
    scene made again from its seed; see the module docstring)."""
    from tqdm import tqdm

    from grasp_env.env import PyramidGraspEnv

    lacking = sorted({(r["object"], r["seed"]) for r in runs
                      if "cornell_correct" not in r and "attempts" not in r})
    verdicts, envs = {}, {}
    for obj, seed in tqdm(lacking, desc="scenes judged", unit="scene", disable=not lacking):
        if obj not in envs:
            envs[obj] = PyramidGraspEnv(object=obj, depth_noise=depth_noise,
                                        randomize=randomize)
        envs[obj].reset(seed=seed)
        for r in runs:
            if r.get("object") == obj and r["seed"] == seed and "cornell_correct" not in r:
                verdicts[id(r)] = cornell_correct(envs[obj], r["rectangle"])
    for env in envs.values():
        env.close()
    return [r | {"cornell_correct": verdicts[id(r)]} if id(r) in verdicts else r for r in runs]


@dataclass
class Config:
    """The Cornell metric against lift for results folders (python -m benchmarks.cornell)."""

    directories: tyro.conf.Positional[tuple[str, ...]]
    """Folders holding a results.json (e.g. docs/compare_search)."""

    def check(self) -> None:
        for folder in self.directories:
            if not (Path(folder) / "results.json").is_file():
                raise ValueError(f"{folder} holds no results.json")


def main(argv=None) -> int:
    from benchmarks.results import load

    args = parse(Config, argv)
    for folder in args.directories:
        try:
            payload = load(Path(folder) / "results.json")
        except ValueError as error:
            print(f"error: {error}", file=sys.stderr)
            return 2
        config = payload["config"]
        runs = backfill(payload["runs"], config["depth_noise"], config["randomize"])
        figures = {a: agreement(runs, a) for a in config["agents"]}
        objects = sorted({r["object"] for r in runs if "object" in r})
        by_object = {o: agreement([r | {"agent": "*"} for r in runs if r.get("object") == o],
                                  "*") for o in objects}
        print(f"{folder} ({config['suite'] or config['scene']}):\n")
        print(markdown_rows(figures))
        if len(objects) > 1:
            print()
            print(markdown_rows(by_object, "object (all agents)"))
        print()
    return 0


if __name__ == "__main__":
    sys.exit(main())
