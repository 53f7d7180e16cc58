"""Check generated objects: how long each takes to load and whether its reference grasp lifts it.

For each seed of ``--objects`` (a ``gen:<a>..<b>`` or ``gen-train:<a>..<b>`` spec, default
``gen:0..40``; with ``--families``, only the objects of those families, with
``--per-family K`` only the first K of each) the object is built
from scratch (in-process cache cleared) and timed, then ``PyramidGrasp-v0`` with it
plays ``--episodes`` episodes (reset seeds 0, 1, ...), each one step on the env's first
reference rectangle. Prints one line per object, then the lift rate (with its Wilson 95%
interval), the rate per family and the load times (median, max)::

    python tools/generated_objects.py [--objects gen:0..40] [--episodes 1] [--families ...]
        [--per-family K]
"""

from __future__ import annotations

import time
from collections import defaultdict
from dataclasses import dataclass
from typing import Annotated

import numpy as np
from tqdm import tqdm

from agents.learning.metrics import wilson_interval
from grasp_env.cli import parse, shared
from grasp_env.env import PyramidGraspEnv
from grasp_env.objects import catalogue, resolve_objects
from grasp_env.objects.generated import RANGES, family_of, range_of, seed_of


@dataclass
class Config:
    """Load time and reference-grasp lift rate of generated objects."""

    # --objects: generated ones only, gen:<seed> or gen:<a>..<b> (gen-train: the train range).
    objects: Annotated[tuple[str, ...], shared("objects", "gen:0..40")] = ("gen:0..40",)
    families: tuple[str, ...] = ()
    """Only the objects of these families (default: every object)."""
    per_family: int = 0
    """At most this many objects of each family, the first ones (0: all)."""
    episodes: int = 1
    """Episodes per object (reset seeds 0 to episodes - 1)."""

    def check(self) -> None:
        names = resolve_objects(self.objects)
        if any(seed_of(name) is None for name in names):
            raise ValueError(f"--objects must name generated objects (gen:..., "
                             f"gen-train:...), got {' '.join(self.objects)!r}")
        known = {family for seeds in RANGES for family in seeds.families}
        unknown = sorted(set(self.families) - known)
        if unknown:
            raise ValueError(f"--families: unknown family {unknown[0]!r}; families: "
                             f"{', '.join(sorted(known))}")
        if not 0 <= self.per_family <= 100_000:
            raise ValueError(f"--per-family must be 0-100000, got {self.per_family}")
        if not 1 <= self.episodes <= 100:
            raise ValueError(f"--episodes must be 1-100, got {self.episodes}")


def family_name(name: str) -> str:
    """The family of a generated object's name."""
    return family_of(seed_of(name), range_of(name))


def main(argv=None) -> dict:
    args = parse(Config, argv)
    loads, outcomes = [], defaultdict(list)
    names, taken = [], defaultdict(int)
    for name in resolve_objects(args.objects):
        family = family_name(name)
        if args.families and family not in args.families:
            continue
        if args.per_family and taken[family] >= args.per_family:
            continue
        taken[family] += 1
        names.append(name)
    if not names:
        raise SystemExit(f"--objects {' '.join(args.objects)} holds no object of --families "
                         f"{' '.join(args.families)}")
    for name in tqdm(names, desc="generated objects"):
        catalogue._load_catalogue.cache_clear()  # time the build itself
        start = time.perf_counter()
        catalogue.load_object(name)
        loads.append(time.perf_counter() - start)
        env = PyramidGraspEnv(object=name)
        results = []
        for episode in range(args.episodes):
            env.reset(seed=episode)
            _, _, _, _, info = env.step(env.reference_rectangles()[0])
            results.append(info["failure"] or "lifted")
        env.close()
        family = family_name(name)
        outcomes[family] += results
        tqdm.write(f"{name:>14} {family:<10} load {loads[-1]:.2f} s  {' '.join(results)}")
    n = sum(len(v) for v in outcomes.values())
    lifted = sum(v.count("lifted") for v in outcomes.values())
    low, high = wilson_interval(lifted, n)
    print(f"lifted by the reference grasp: {lifted}/{n} = {lifted / n:.0%} "
          f"[{low:.0%}, {high:.0%}]")
    for family, results in sorted(outcomes.items()):
        print(f"  {family:<10} {results.count('lifted')}/{len(results)}")
    print(f"load time: median {np.median(loads):.2f} s, max {max(loads):.2f} s "
          f"({len(loads)} objects)")
    return {"lifted": lifted, "episodes": n, "load_s": loads,
            "families": {family: results for family, results in outcomes.items()}}


if __name__ == "__main__":
    main()
