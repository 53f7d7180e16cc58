"""How fast is each grasp search? Per object and agent, over several seeds, in one run.

    python benchmarks/search_speed.py [--objects ...] [--agents ...] [--seeds 5]

Prints, per object and agent, the median search seconds, evaluations and score, the
ratios against global search (same scenes, same run) and the evaluator's share of the
search time. Goals on 2 cores: pyramid-3 evaluates >= 10x fewer candidates and is >= 8x
faster than global search (median over the paper's six objects), one pyramid-3 search
takes <= 100 ms, and the evaluator's share of search time is at least half.
"""

import argparse
import statistics
import time

import numpy as np

import grasp_env
from agents.evaluator import load_default
from agents.search import make
from grasp_env.env import PyramidGraspEnv

DEFAULT_AGENTS = ("global", "cascade", "pyramid-2", "pyramid-3")


class TimedEvaluator:
    """Wraps an evaluator and adds up the wall time spent in ``score``."""

    def __init__(self, evaluator):
        self.evaluator = evaluator
        self.seconds = 0.0

    def score(self, features):
        start = time.perf_counter()
        try:
            return self.evaluator.score(features)
        finally:
            self.seconds += time.perf_counter() - start

    def __getattr__(self, name):
        return getattr(self.evaluator, name)


def build(spec: str, main: TimedEvaluator, coarse: TimedEvaluator):
    kwargs = {"evaluator": main}
    if spec == "cascade":
        kwargs["coarse_evaluator"] = coarse
    if spec == "random":
        kwargs = {}
    return make(spec, **kwargs)


def run(objects, agents, seeds: int) -> dict:
    main, coarse = TimedEvaluator(load_default("main")), TimedEvaluator(load_default("cascade"))
    built = {a: build(a, main, coarse) for a in agents}
    rows = {}
    for obj in objects:
        env = PyramidGraspEnv(object=obj)
        observations = [env.reset(seed=s)[0] for s in range(seeds)]
        env.close()
        for a, agent in built.items():
            agent.search(observations[0])  # warm-up (lazy loads, allocations): not timed
            secs, evals, scores, share = [], [], [], []
            for obs in observations:
                main.seconds = coarse.seconds = 0.0
                result = agent.search(obs)
                secs.append(result.seconds)
                evals.append(result.evaluations)
                scores.append(result.score)
                share.append((main.seconds + coarse.seconds) / result.seconds)
            rows[obj, a] = {
                "seconds": statistics.median(secs),
                "evaluations": statistics.median(evals),
                "score": statistics.median(scores),
                "evaluator_share": statistics.median(share),
            }
    return rows


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--objects", nargs="+", default=list(grasp_env.PAPER_OBJECTS))
    p.add_argument("--agents", nargs="+", default=list(DEFAULT_AGENTS))
    p.add_argument("--seeds", type=int, default=5)
    args = p.parse_args(argv)
    if args.seeds < 1:
        p.error("--seeds must be >= 1")
    rows = run(args.objects, args.agents, args.seeds)
    print(f"median of {args.seeds} seeds per object; ratios against global search, same scenes")
    print("| object | agent | seconds | evaluations | score | evaluator share | "
          "x faster | x fewer evals |")
    print("|---|---|---|---|---|---|---|---|")
    speedups = {a: [] for a in args.agents}
    for obj in args.objects:
        base = rows.get((obj, "global"))
        for a in args.agents:
            r = rows[obj, a]
            fast = base["seconds"] / r["seconds"] if base else float("nan")
            fewer = base["evaluations"] / max(r["evaluations"], 1) if base else float("nan")
            speedups[a].append((fast, fewer, r["seconds"], r["evaluator_share"]))
            print(f"| {obj} | {a} | {r['seconds']:.4f} | {r['evaluations']:.0f} | "
                  f"{r['score']:.2f} | {r['evaluator_share']:.0%} | {fast:.1f} | {fewer:.1f} |")
    print("\n| agent | median x faster | median x fewer evals | median seconds | "
          "median evaluator share |")
    print("|---|---|---|---|---|")
    medians = {}
    for a, values in speedups.items():
        fast, fewer, secs, share = medians[a] = np.median(np.array(values), axis=0)
        print(f"| {a} | {fast:.1f} | {fewer:.1f} | {secs:.4f} | {share:.0%} |")
    if "pyramid-3" in medians and "global" in args.agents:
        print_goals(*medians["pyramid-3"])
    return rows


def print_goals(fast: float, fewer: float, seconds: float, share: float) -> None:
    """The issue's goals for pyramid-3 (medians over the objects), met or not."""
    goals = [
        ("evaluates >= 10x fewer candidates than global search", f"{fewer:.1f}x", fewer >= 10),
        ("is >= 8x faster than global search", f"{fast:.1f}x", fast >= 8),
        ("one search takes <= 100 ms", f"{seconds * 1e3:.0f} ms", seconds <= 0.1),
        ("the evaluator takes at least half the search time", f"{share:.0%}", share >= 0.5),
    ]
    print("\nGoals for pyramid-3 (2 cores):")
    for text, value, met in goals:
        print(f"- {text}: {value}, {'MET' if met else 'NOT MET'}")


if __name__ == "__main__":
    main()
