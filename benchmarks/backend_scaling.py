"""Throughput against workers, local processes and Ray, for the dataset and the comparison.

    python -m benchmarks.backend_scaling [--scenes 8] [--trials-per-scene 16] [--seeds 8]
        [--rounds 2]

For each backend (this machine's processes, and a local Ray instance with as many CPUs as
the machine) and each worker count (1, 2): the dataset's labelling (``python -m
agents.dataset``'s task, one scene per shard, the driver writing every shard and Cornell
scene) in trials/s, and the comparison's scenes (``benchmarks/compare_search.py``'s task,
every default agent on one (object, seed) scene, the driver rewriting results.json after
each) in scenes/s. Both go through :func:`grasp_env.util.backends.run_tasks` with the commands' own
task functions.

A rate is measured in steady state: from the moment every worker process has handed back its
first result (by then each has started, imported the project and built its env) to the last
result, counting the results that came in that window. The start-up (time to the first
result, in the first round) is printed beside it; it is paid once per run (the local pool)
or once per Ray worker (Ray keeps its workers between runs). Every run is made ``--rounds``
times, the backends taking turns in an order reversed every round, and a run's rate is its
best round (the ``timeit`` convention: the slower rounds measure the neighbours on a shared
machine). Goals: Ray within 10% of the local backend at the same worker count, and >= 1.8x
at 2 workers than at 1 (where the machine has 2 free cores: on a shared machine the figures
are noisy).
"""

from __future__ import annotations

import importlib
import json
import os
import tempfile
import time
from contextlib import closing
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

from agents.learning.dataset import DatasetConfig, label_shard_task, write_labelled_shard
from benchmarks import compare_search, single_object
from grasp_env.cli import parse, seed_range, shared
from grasp_env.util.backends import check_backend, run_tasks
from grasp_env.util.files import write_atomically

WORKERS = (1, 2)
BACKENDS = ("local", "ray")
RAY_WITHIN = 0.10
SCALING_GOAL = 1.8


@dataclass
class Config:
    """Throughput against workers and backend (python -m benchmarks.backend_scaling)."""

    scenes: int = 8
    """Dataset scenes per run (one per task)."""
    trials_per_scene: int = 16
    """Rectangles labelled per dataset scene."""
    # --seeds: the comparison's scenes per run (one per task).
    seeds: Annotated[str, shared("seeds", "8")] = "8"
    rounds: int = 2
    """Times every run is made; its rate is the best round's."""
    # Objects taken in turn (one keeps the tasks alike, so rates compare).
    objects: Annotated[tuple[str, ...], shared("objects", "flashlight")] = ("flashlight",)

    def check(self) -> None:
        """Raise ValueError on sizes with no steady state, or without Ray installed."""
        check_backend("ray", None)
        if self.rounds < 1:
            raise ValueError(f"--rounds must be >= 1, got {self.rounds}")
        sizes = {"scenes": self.scenes, "trials_per_scene": self.trials_per_scene,
                 "seeds": len(seed_range(self.seeds))}
        for name, size in sizes.items():
            if size <= max(WORKERS):
                raise ValueError(f"--{name.replace('_', '-')} must be > {max(WORKERS)} "
                                 "(the steady state starts after one task per worker)")


@dataclass
class Rate:
    """One run: work units done in steady state per second, and the time to a first result."""

    steady: float
    startup_s: float
    wall_s: float


def with_pid(payload):
    """Run a task function (by module and name) in a worker; return its pid with the result."""
    (module, name), inner = payload
    return os.getpid(), getattr(importlib.import_module(module), name)(inner)


def measure(function, payloads, backend: str, workers: int, units, write) -> Rate:
    """Run the tasks, handle each result as the commands do (``write``), time the results."""
    reference = (function.__module__, function.__name__)
    start = time.perf_counter()
    stamps, first_of = [], {}
    with closing(run_tasks(with_pid, [(reference, p) for p in payloads], backend,
                           workers)) as finished:
        for index, (pid, result) in finished:
            write(result)
            stamps.append((time.perf_counter(), units(index)))
            first_of.setdefault(pid, stamps[-1][0])
    warm = max(first_of.values())
    counted = sum(unit for stamp, unit in stamps if stamp > warm)
    if not counted:
        raise RuntimeError("no result came after every worker's first: use more tasks")
    return Rate(counted / (stamps[-1][0] - warm), stamps[0][0] - start, stamps[-1][0] - start)


def dataset_rate(args: Config, backend: str, workers: int, folder: Path) -> Rate:
    config = DatasetConfig(scenes=args.scenes, trials_per_scene=args.trials_per_scene,
                           objects=args.objects, scenes_per_shard=1, out=folder,
                           workers=workers, backend=backend)
    payloads = [(config, i) for i in range(args.scenes)]
    return measure(label_shard_task, payloads, backend, workers, lambda i: args.trials_per_scene,
                   lambda shard: write_labelled_shard(folder, shard))


def comparison_rate(args: Config, backend: str, workers: int, folder: Path) -> Rate:
    seeds = seed_range(args.seeds)
    config = compare_search.Config(objects=args.objects, seeds=args.seeds, out=folder)
    scenes = [(o, s) for s in seeds for o in config.objects][:len(seeds)]
    runs: list[dict] = []

    def write(outcome):  # as compare_search's driver does after every scene
        runs.extend(outcome[0])
        write_atomically(folder / "results.json", json.dumps({"runs": runs}, indent=1))

    payloads = [(config, scene, folder, False, config.agents) for scene in scenes]
    return measure(single_object.scene_task, payloads, backend, workers, lambda i: 1, write)


def main(argv=None) -> int:
    args = parse(Config, argv)
    import ray

    rows: dict = {}  # (job, backend, workers) -> the Rate of every round
    load_before = os.getloadavg()[0]
    t0 = time.perf_counter()
    ray.init(num_cpus=os.cpu_count(), include_dashboard=False, logging_level="warning")
    print(f"ray.init: {time.perf_counter() - t0:.1f} s")
    with tempfile.TemporaryDirectory() as scratch:
        # Backends take turns on each job and worker count, so a busy spell on a shared
        # machine falls on both rather than on whichever ran last.
        for round_ in range(args.rounds):
            backends = BACKENDS if round_ % 2 == 0 else BACKENDS[::-1]
            for workers in WORKERS:
                for job, rate_of in (("dataset", dataset_rate),
                                     ("comparison", comparison_rate)):
                    for backend in backends:
                        folder = Path(scratch) / f"{job}-{backend}-{workers}-{round_}"
                        rate = rate_of(args, backend, workers, folder)
                        rows.setdefault((job, backend, workers), []).append(rate)
                        print(f"round {round_ + 1}: {job} {backend} x{workers}: "
                              f"{rate.steady:.2f}/s steady, first result after "
                              f"{rate.startup_s:.1f} s, all after {rate.wall_s:.1f} s", flush=True)
    ray.shutdown()
    best = {key: max(rate.steady for rate in rates) for key, rates in rows.items()}

    units = {"dataset": "trials/s", "comparison": "scenes/s"}
    print(f"\n{os.cpu_count()} cpus, load average {load_before:.1f} before, "
          f"{os.getloadavg()[0]:.1f} after (the scaling goal presumes free cores); "
          f"dataset {args.scenes} scenes x {args.trials_per_scene} trials, comparison "
          f"{len(seed_range(args.seeds))} scenes x {len(compare_search.DEFAULT_AGENTS)} agents, "
          f"{args.objects}, "
          f"best of {args.rounds} round(s)\n")
    print("| job | backend | workers | steady rate | x vs 1 worker | first result after |")
    print("|---|---|---|---|---|---|")
    for (job, backend, workers), rates in sorted(rows.items()):
        scaling = best[job, backend, workers] / best[job, backend, 1]
        print(f"| {job} | {backend} | {workers} | {best[job, backend, workers]:.2f} "
              f"{units[job]} | {scaling:.2f} | {rates[0].startup_s:.1f} s |")
    print()
    for job in units:
        for workers in WORKERS:
            ratio = best[job, "ray", workers] / best[job, "local", workers]
            print(f"{job}, {workers} worker(s): Ray at {ratio:.2f}x local "
                  f"(goal >= {1 - RAY_WITHIN:.2f}x): {verdict(ratio >= 1 - RAY_WITHIN)}")
        for backend in BACKENDS:
            scaling = best[job, backend, 2] / best[job, backend, 1]
            print(f"{job}, {backend}: {scaling:.2f}x at 2 workers (goal >= {SCALING_GOAL}x): "
                  f"{verdict(scaling >= SCALING_GOAL)}")
    return 0


def verdict(met: bool) -> str:
    return "MET" if met else "NOT MET"


if __name__ == "__main__":
    raise SystemExit(main())
