"""How fast is each grasp search? Per object and agent, over several seeds, in one run.

    python -m benchmarks.search_speed [--objects ...] [--agents ...] [--seeds 5] [--repeats 3]
        [--evaluator paper|small|FILE|main=X,cascade=Y]

Prints, per object and agent, the median search seconds, evaluations and score, the
ratios against global search on the same evaluators (same scenes, same run; an agent spec
may name its own, ``--agents global:evaluator=cnn pyramid-3:evaluator=cnn``, which is
timed as the option's is) and where the time goes: the
evaluator network's share and the scoring share (patch features + network; the rest is
the search's own work: search area, pyramid, channel maps, bookkeeping).

The agents take turns on each scene, ``--repeats`` rounds, in an order rotated every round,
so a slow spell on this shared machine hits them all alike. A search's time is the fastest
of its repeats (the convention of ``timeit``: the slower runs measure the neighbours); the
median over all runs is printed beside it. The built-in agents are deterministic, so their
repeats differ only in time. Beside the wall clock, each search's CPU seconds (every thread
of the process: the search's own work, which other jobs on the cores move less than its
wall time) give a "x less CPU" ratio; the goals read the wall clock.

The first search of each agent after ``load()`` (the run's first scene, before anything
else searched in the process) is timed beside a second search of the same scene: ``load()``
compiles (or loads from numba's disk cache) every kernel, so the two should agree.

``--breakdown`` times each stage of every search (area fit, pyramid images, channel maps,
the clearance check's top view, candidate generation, the clearance check, patch features,
network, bookkeeping: the rest, e.g. the observation checks and the traces) through the
search's public stage hook (:mod:`agents.stages`); a stage's time excludes the stages it
calls.

Goals on 2 cores with the paper-size evaluator (the default): pyramid-3 evaluates >= 10x
fewer candidates and is >= 10x faster than global search with the finger-clearance check
(>= 12x without it, ``--no-clearance``; medians over the paper's six objects), one
pyramid-3 search takes <= 15 ms on a quiet machine, and the evaluator network's share of
its search time is at least 60%. With the CNN evaluator (``--evaluator cnn``, or
``pyramid-3:evaluator=cnn`` beside ``global:evaluator=cnn``): pyramid-3 is >= 10x faster
than global search on the CNN and takes <= 30 ms a search (on a quiet machine).
"""

import contextlib
import statistics
import threading
import time
from dataclasses import dataclass
from typing import Annotated

import numpy as np

from agents.evaluators import load
from agents.evaluators.features import score_observation_patches
from agents.perception.patches import warm_up
from agents.search import CascadeSearch, make
from agents.search.grid_agent import GridSearchAgent
from agents.search.registry import evaluator_choices
from agents.search.scoring import CNN
from agents.search.specs import parse_agent_spec
from agents.stages import STAGES as SEARCH_STAGES
from agents.stages import StageTimes, recording
from benchmarks.compare_search import DEFAULT_AGENTS, DEFAULT_OBJECTS
from grasp_env.cli import names, parse, seed_range, shared
from grasp_env.env import PyramidGraspEnv
from grasp_env.util.threads import single_threaded_torch, thread_settings


@dataclass
class Config:
    """How fast is each grasp search (python -m benchmarks.search_speed)?"""

    objects: Annotated[tuple[str, ...], shared("objects", "the paper's six")] = DEFAULT_OBJECTS
    agents: Annotated[tuple[str, ...], names("global cascade pyramid-2 pyramid-3",
                                             "SPEC [SPEC ...]")] = DEFAULT_AGENTS
    """Agents to time."""
    seeds: Annotated[str, shared("seeds", "5")] = "5"
    repeats: int = 3
    """Rounds over every scene; a search's time is its fastest round."""
    evaluator: Annotated[str | None, names("paper", "SIZE|FILE|main=X,cascade=Y")] = None
    """The grid agents' evaluator (as compare_search's --evaluator)."""
    clearance: bool = True
    """The grid agents' finger-clearance check (--no-clearance: the paper's search, which
    scores every candidate)."""
    breakdown: bool = False
    """Also time each stage of the searches (see the module doc)."""

    def check(self) -> None:
        seed_range(self.seeds)
        if self.repeats < 1:
            raise ValueError(f"--repeats must be >= 1, got {self.repeats}")
        evaluator_choices(self.evaluator)


class Clock:
    """Wall seconds during which at least one of the timed calls that share it ran.

    The scorers run the network on several threads at once (grasp_env.util.threads.score_rows), so
    overlapping calls count once: the clock runs while any of them is busy.
    """

    def __init__(self):
        self.seconds = 0.0
        self._busy = 0
        self._since = 0.0
        self._lock = threading.Lock()

    def timed(self, call, *args):
        with self._lock:
            if self._busy == 0:
                self._since = time.perf_counter()
            self._busy += 1
        try:
            return call(*args)
        finally:
            with self._lock:
                self._busy -= 1
                if self._busy == 0:
                    self.seconds += time.perf_counter() - self._since


class TimedEvaluator:
    """An evaluator whose ``score_rectangles`` calls are timed on ``scoring`` and whose
    network is timed on ``network``: a feature network's ``score`` calls (the patches cut
    through this wrapper, :func:`~agents.evaluators.features.score_observation_patches`), or
    an evaluator of rectangles' whole ``score_rectangles`` (e.g. the CNN: its crops and
    network)."""

    def __init__(self, evaluator, network: Clock, scoring: Clock):
        self.evaluator, self.network, self.scoring = evaluator, network, scoring
        self._patches = callable(getattr(evaluator, "score", None)) and \
            hasattr(evaluator, "input_dim")

    def score(self, features):
        return self.network.timed(self.evaluator.score, features)

    def score_rectangles(self, observation, rectangles):
        return self.scoring.timed(self._score_rectangles, observation, rectangles)

    def _score_rectangles(self, observation, rectangles):
        if self._patches:
            return score_observation_patches(self, observation, rectangles)
        return self.network.timed(self.evaluator.score_rectangles, observation, rectangles)

    def __getattr__(self, name):
        return getattr(self.evaluator, name)


STAGES = (*SEARCH_STAGES, "bookkeeping")
"""The stages of ``--breakdown``, in the order a search runs them: those the search reports
through :mod:`agents.stages`, and bookkeeping, the rest."""


def stage_shares(times: StageTimes, total: float) -> dict:
    """The seconds per stage of one search of ``total`` seconds recorded on ``times``;
    bookkeeping is what no stage holds."""
    seconds = dict(times.seconds)
    seconds["bookkeeping"] = total - times.total()
    return seconds


def build(spec: str, network: Clock, scoring: Clock, evaluators: dict | None = None,
          clearance: bool = True):
    """Agent ``spec``; the grid agents score with ``evaluators`` (``{stage: Evaluator}``,
    default: the default size's), timed on the two clocks, with or without
    their clearance check (other agents, plug-ins included, run as they are: their shares
    read 0)."""
    agent = make(spec)
    if not isinstance(agent, GridSearchAgent):
        return agent
    name, given = parse_agent_spec(spec)
    evaluators = dict(evaluators or load_evaluators(None))
    # An evaluator the spec names (pyramid-3:evaluator=cnn) replaces the option's, timed too.
    for stage, keyword in (("main", "evaluator"), ("cascade", "coarse_evaluator")):
        if keyword in given:
            evaluators[stage] = load(given.pop(keyword), stage)

    def timed(stage: str):
        return TimedEvaluator(evaluators[stage], network, scoring)

    kwargs = {"evaluator": timed("main"), "clearance": given.pop("clearance", clearance)}
    if isinstance(agent, CascadeSearch):
        kwargs["coarse_evaluator"] = timed("cascade")
    return make(name, **given, **kwargs)


def baseline(spec: str, agents) -> str | None:
    """The global search among ``agents`` that ``spec`` is compared with: the one with the
    same evaluators (``pyramid-3:evaluator=cnn`` against ``global:evaluator=cnn``)."""
    _, given = parse_agent_spec(spec)
    same = {key: given.get(key) for key in ("evaluator", "coarse_evaluator")}
    for other in agents:
        name, theirs = parse_agent_spec(other)
        if name == "global" and {key: theirs.get(key) for key in same} == same:
            return other
    return None


def load_evaluators(option: str | None) -> dict:
    """``{stage: Evaluator}`` of an ``--evaluator`` option (sizes or weight files)."""
    return {stage: load(choice, stage)
            for stage, choice in evaluator_choices(option).items()}


def run(objects, agents, seeds, repeats: int = 3, evaluator: str | None = None,
        clearance: bool = True, breakdown: bool = False) -> dict:
    """``{(object, agent): figures}``; see the module doc for how searches are timed.

    The first object's figures hold ``first_search`` and ``second_search``: the seconds of
    the first search after ``load()`` and of a second one of the same scene. With
    ``breakdown``, every object's hold ``stages`` (median seconds per stage). ``seeds``: the
    scenes' seeds, or a count of them from 0.
    """
    seeds = range(seeds) if isinstance(seeds, int) else seeds
    warm_up()
    network, scoring = Clock(), Clock()
    times = StageTimes()
    evaluators = load_evaluators(evaluator)
    built = {a: build(a, network, scoring, evaluators, clearance) for a in agents}
    for agent in built.values():
        agent.load()
    rows, first = {}, {}
    for obj in objects:
        env = PyramidGraspEnv(object=obj)
        observations = [env.reset(seed=s)[0] for s in seeds]
        env.close()
        for a, agent in built.items():
            # The first search after load(), then a second of the same scene: the two
            # agree when load() left nothing to compile. Later objects: a warm-up for
            # lazy allocations, not timed.
            for _ in range(2 if obj == objects[0] else 1):
                with single_threaded_torch():
                    seconds = agent.search(observations[0]).seconds
                if obj == objects[0]:
                    first.setdefault(a, []).append(seconds)
        runs = {(a, s): [] for a in agents for s in seeds}
        cpu = {(a, s): [] for a in agents for s in seeds}
        for round_ in range(repeats):
            turn = list(agents[round_ % len(agents):]) + list(agents[:round_ % len(agents)])
            for s, obs in zip(seeds, observations, strict=True):
                for a in turn:
                    network.seconds = scoring.seconds = 0.0
                    times.reset()
                    stage_hook = recording(times) if breakdown else contextlib.nullcontext()
                    started = time.process_time()  # every thread of the process
                    with single_threaded_torch(), stage_hook:  # as compare_search times them
                        result = built[a].search(obs)
                    cpu[a, s].append(time.process_time() - started)
                    parts = stage_shares(times, result.seconds) if breakdown else None
                    runs[a, s].append((result, network.seconds, scoring.seconds, parts))
        for a in agents:
            best = [min(runs[a, s], key=lambda r: r[0].seconds) for s in seeds]
            every = [r[0].seconds for s in seeds for r in runs[a, s]]
            rows[obj, a] = {
                "seconds": statistics.median(r.seconds for r, *_ in best),
                "seconds_all_runs": statistics.median(every),
                "evaluations": statistics.median(r.evaluations for r, *_ in best),
                "score": statistics.median(r.score for r, *_ in best),
                "evaluator_share": statistics.median(n / r.seconds for r, n, *_ in best),
                "scoring_share": statistics.median(c / r.seconds for r, _, c, _ in best),
                "cpu_seconds": statistics.median(min(cpu[a, s]) for s in seeds),
            }
            if breakdown:
                rows[obj, a]["stages"] = {
                    stage: statistics.median(p[stage] for *_, p in best) for stage in STAGES}
    for a, (one, two) in first.items():
        rows[objects[0], a].update(first_search=one, second_search=two)
    return rows


def _ratio(base, value) -> float:
    return base / value if base is not None and value > 0 else float("nan")


def main(argv=None):
    args = parse(Config, argv)
    seeds = seed_range(args.seeds)
    rows = run(args.objects, args.agents, seeds, args.repeats, args.evaluator,
               args.clearance, args.breakdown)
    print(f"median of {len(seeds)} seeds per object, each the fastest of {args.repeats} "
          "interleaved runs; ratios against global search, same scenes; evaluators "
          f"{evaluator_choices(args.evaluator)}; finger-clearance check "
          f"{'on' if args.clearance else 'off (the paper search)'}")
    print(f"thread settings: {thread_settings()}")
    print("| object | agent | seconds | seconds (all runs) | evaluations | score | "
          "evaluator share | scoring share | x faster | x fewer evals |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    columns = ("fast", "fast_all", "fewer", "seconds", "evaluator_share", "scoring_share",
               "less_cpu")
    per_agent = {a: [] for a in args.agents}
    for obj in args.objects:
        for a in args.agents:
            r = rows[obj, a]
            base = rows.get((obj, baseline(a, args.agents)))
            fast = _ratio(base and base["seconds"], r["seconds"])
            fast_all = _ratio(base and base["seconds_all_runs"], r["seconds_all_runs"])
            fewer = _ratio(base and base["evaluations"], max(r["evaluations"], 1))
            less_cpu = _ratio(base and base["cpu_seconds"], r["cpu_seconds"])
            per_agent[a].append((fast, fast_all, fewer, r["seconds"], r["evaluator_share"],
                                 r["scoring_share"], less_cpu))
            print(f"| {obj} | {a} | {r['seconds']:.4f} | {r['seconds_all_runs']:.4f} | "
                  f"{r['evaluations']:.0f} | {r['score']:.2f} | {r['evaluator_share']:.0%} | "
                  f"{r['scoring_share']:.0%} | {fast:.1f} | {fewer:.1f} |")
    print("\n| agent | median x faster | (all runs) | median x fewer evals | median seconds | "
          "median evaluator share | median scoring share | median x less CPU |")
    print("|---|---|---|---|---|---|---|---|")
    medians = {}
    for a, values in per_agent.items():
        m = medians[a] = dict(zip(columns, np.median(np.array(values), axis=0), strict=True))
        print(f"| {a} | {m['fast']:.1f} | {m['fast_all']:.1f} | {m['fewer']:.1f} | "
              f"{m['seconds']:.4f} | {m['evaluator_share']:.0%} | {m['scoring_share']:.0%} | "
              f"{m['less_cpu']:.1f} |")
    print("(x less CPU: the CPU seconds of every thread of the process during a search, the "
          "least of its repeats: less moved by other jobs on the cores than the wall clock, "
          "which the goals read)")
    print(f"\nThe first search after load() in this process, and a second one of the same "
          f"scene ({args.objects[0]}, seed 0):")
    print("| agent | first search (s) | second search (s) | first / second |")
    print("|---|---|---|---|")
    for a in args.agents:
        r = rows[args.objects[0], a]
        print(f"| {a} | {r['first_search']:.4f} | {r['second_search']:.4f} | "
              f"{_ratio(r['first_search'], r['second_search']):.2f} |")
    if args.breakdown:
        print_breakdown(rows, args.objects, args.agents)
    main_evaluator = evaluator_choices(args.evaluator)["main"]
    for a in args.agents:
        name, given = parse_agent_spec(a)
        if name != "pyramid-3" or baseline(a, args.agents) is None:
            continue
        m = medians[a]
        if given.get("evaluator", main_evaluator) == CNN:
            print_cnn_goals(a, m["fast"], m["seconds"], fast_all_runs=m["fast_all"])
        else:
            print_goals(m["fast"], m["fewer"], m["seconds"], m["evaluator_share"],
                        fast_all_runs=m["fast_all"], clearance=args.clearance)
    return rows


def print_breakdown(rows: dict, objects, agents) -> None:
    """Milliseconds per stage, per agent: medians over the objects of each object's median
    (the fastest run of each scene), and each stage's share of the search time."""
    print("\nWhere the time goes (ms; medians over the objects; share of the search time):")
    print("| agent | search | " + " | ".join(STAGES) + " |")
    print("|---|---|" + "---|" * len(STAGES))
    for a in agents:
        total = statistics.median(rows[o, a]["seconds"] for o in objects)
        cells = []
        for stage in STAGES:
            ms = statistics.median(rows[o, a]["stages"][stage] for o in objects) * 1e3
            share = statistics.median(rows[o, a]["stages"][stage] / rows[o, a]["seconds"]
                                      for o in objects)
            cells.append(f"{ms:.2f} ({share:.0%})")
        print(f"| {a} | {total * 1e3:.2f} | " + " | ".join(cells) + " |")


# The goals for pyramid-3 (2 cores, paper-size evaluator): speed-up against global search
# with the clearance check and without it, the longest search, the network's least share.
GOAL_SPEEDUP = 10.0
GOAL_SPEEDUP_WITHOUT_CLEARANCE = 12.0
GOAL_SEARCH_SECONDS = 0.015  # issue 32: on a quiet machine
GOAL_NETWORK_SHARE = 0.6


def print_goals(fast: float, fewer: float, seconds: float, share: float,
                fast_all_runs: float | None = None, clearance: bool = True) -> None:
    """The issue's goals for pyramid-3 (medians over the objects), met or not."""
    speed = f"{fast:.1f}x" + ("" if fast_all_runs is None else
                              f" ({fast_all_runs:.1f}x by the median of all runs)")
    speedup = GOAL_SPEEDUP if clearance else GOAL_SPEEDUP_WITHOUT_CLEARANCE
    check = "with" if clearance else "without"
    goals = [
        ("evaluates >= 10x fewer candidates than global search", f"{fewer:.1f}x", fewer >= 10),
        (f"is >= {speedup:g}x faster than global search ({check} the clearance check)", speed,
         fast >= speedup),
        (f"one search takes <= {GOAL_SEARCH_SECONDS * 1e3:g} ms", f"{seconds * 1e3:.1f} ms",
         seconds <= GOAL_SEARCH_SECONDS),
        (f"the evaluator network takes at least {GOAL_NETWORK_SHARE:.0%} of the search time",
         f"{share:.0%}", share >= GOAL_NETWORK_SHARE),
    ]
    print("\nGoals for pyramid-3 (2 cores, paper-size evaluator):")
    for text, value, met in goals:
        print(f"- {text}: {value}, {'MET' if met else 'NOT MET'}")


# The goals for pyramid-3 on the CNN evaluator: speed-up against global search on the CNN
# (with the clearance check), the longest search.
GOAL_CNN_SPEEDUP = 10.0
GOAL_CNN_SEARCH_SECONDS = 0.030


def print_cnn_goals(agent: str, fast: float, seconds: float,
                    fast_all_runs: float | None = None) -> None:
    """The issue's goals for pyramid-3 on the CNN evaluator (medians over the objects)."""
    speed = f"{fast:.1f}x" + ("" if fast_all_runs is None else
                              f" ({fast_all_runs:.1f}x by the median of all runs)")
    goals = [
        (f"is >= {GOAL_CNN_SPEEDUP:g}x faster than global search on the CNN", speed,
         fast >= GOAL_CNN_SPEEDUP),
        (f"one search takes <= {GOAL_CNN_SEARCH_SECONDS * 1e3:g} ms (on a quiet machine)",
         f"{seconds * 1e3:.1f} ms", seconds <= GOAL_CNN_SEARCH_SECONDS),
    ]
    print(f"\nGoals for {agent} (2 cores, the CNN evaluator):")
    for text, value, met in goals:
        print(f"- {text}: {value}, {'MET' if met else 'NOT MET'}")


if __name__ == "__main__":
    main()
