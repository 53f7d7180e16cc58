"""What does the pyramid save as the evaluator grows? Speed-up against evaluator cost.

    python benchmarks/evaluator_cost.py [--objects ...] [--seeds 1] [--repeats 2] [--quick]

In one run, on the same scenes, global, cascade, pyramid-2 and pyramid-3 search with
evaluators of increasing cost per candidate (:func:`evaluators`):

* ``small``: the shipped 4,032-64-32-1 SAE (cascade first stage: its 16-8),
* ``paper``: the shipped 4,032-200-200-1 SAE (first stage: its 50-50),
* ``wide``: an untrained 4,032-1000-500-1 SAE (first stage: the paper's 50-50),
* ``patch cnn``: an untrained small CNN on the 7 x 24 x 24 patch (:class:`PatchCNN`; first
  stage: the paper's 50-50),
* ``cnn``: the shipped CNN on grasp-aligned crops (:mod:`agents.evaluators.cnn`; first
  stage: the paper's 50-50), when its weights exist; its cost per candidate is the crops'
  and the network's (it takes no patch features).

Only cost matters here, and an untrained network costs what a trained one of its shape
does; its scores still steer the pyramid's windows and the cascade's pruning, so the
evaluation counts differ a little between evaluators. The cascade keeps Lenz et al.'s
small first stage while its second stage grows.

Figures, per evaluator: its cost per candidate (the network's seconds per evaluation inside
global search; the median over scenes), and per agent the speed-up against global search
(median seconds per object, each search the fastest of ``--repeats`` interleaved rounds;
then the median of the per-object ratios, as ``benchmarks.search_speed`` computes them) and
the evaluation ratio (global's evaluations over the agent's): for the pyramids the ceiling,
the speed-up a search would reach if the network were all that cost anything (the plot draws
none for the cascade, whose evaluations are mostly its cheap first stage's). Prints a
markdown table, writes ``evaluator_cost.json`` and the plot (``--plot``, default
``results/evaluator_cost/evaluator_cost.png``; the committed figure is made with
``--plot docs/evaluator_cost.png``).

The searches take turns (scene by scene, every evaluator and agent per round, the order
rotated every round), so a slow spell on this shared machine hits them all alike.
"""

from __future__ import annotations

import json
import statistics
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

import numpy as np
import torch
from torch import nn
from tqdm.auto import tqdm

from agents.evaluators import GraspEvaluator, StackedSparseAutoencoder, load_default
from agents.perception.patches import warm_up
from agents.perception.spec import FEATURE_CHANNELS, FEATURE_DIM, PATCH_SIZE
from benchmarks.compare_search import DEFAULT_AGENTS, DEFAULT_OBJECTS
from benchmarks.plots import log_ticks
from benchmarks.search_speed import Clock, build
from grasp_env.cli import names, parse, seed_range, shared
from grasp_env.env import PyramidGraspEnv
from grasp_env.util.threads import single_threaded_torch

WIDE_HIDDEN = (1000, 500)
QUICK = {"objects": ("cosmetic",), "seeds": "1", "repeats": 1}
DEFAULT_PLOT = Path("results/evaluator_cost/evaluator_cost.png")  # never a tracked file


class PatchCNN:
    """An untrained CNN on the 7 x 24 x 24 patches (an :class:`~agents.evaluators.Evaluator`
    through the patch-feature adapter, here :class:`~benchmarks.search_speed.TimedEvaluator`).

    conv 3x3 7->16, ReLU, max-pool 2 (12 x 12), conv 3x3 16->32, ReLU, max-pool 2 (6 x 6),
    linear 1,152->64, ReLU, linear 64->1: about 2.6 MFLOP a candidate, against 1.7 for the
    paper's SAE. Weights drawn from ``seed`` (torch's global generator is left as it was).
    """

    input_dim = FEATURE_DIM
    rows_per_call = 512
    """Rows per forward pass: bounds the activations (16 x 24 x 24 floats a row)."""

    def __init__(self, seed: int = 0):
        channels = len(FEATURE_CHANNELS)
        with torch.random.fork_rng():
            torch.manual_seed(seed)
            self.net = nn.Sequential(
                nn.Conv2d(channels, 16, 3, padding=1), nn.ReLU(), nn.MaxPool2d(2),
                nn.Conv2d(16, 32, 3, padding=1), nn.ReLU(), nn.MaxPool2d(2),
                nn.Flatten(), nn.Linear(32 * (PATCH_SIZE // 4) ** 2, 64), nn.ReLU(),
                nn.Linear(64, 1),
            ).eval()

    def score(self, features: np.ndarray) -> np.ndarray:
        """Scores of ``(N, 4032)`` features (channel-major 7 x 24 x 24 patches)."""
        x = torch.from_numpy(np.ascontiguousarray(features, dtype=np.float32))
        x = x.reshape(-1, len(FEATURE_CHANNELS), PATCH_SIZE, PATCH_SIZE)
        out = np.empty(len(x), dtype=np.float32)
        with torch.inference_mode():
            for start in range(0, len(x), self.rows_per_call):
                part = x[start : start + self.rows_per_call]
                out[start : start + len(part)] = self.net(part).squeeze(1).numpy()
        return out


def untrained_sae(hidden: tuple[int, int], seed: int = 0) -> GraspEvaluator:
    """A randomly initialised SAE evaluator of ``hidden`` sizes (for its cost only)."""
    generator = torch.Generator().manual_seed(seed)
    return GraspEvaluator(StackedSparseAutoencoder(FEATURE_DIM, hidden, generator=generator))


class TimedRectangles:
    """An evaluator of rectangles whose ``score_rectangles`` calls (crops and network) are
    timed on ``clock``: its whole cost, as ``TimedEvaluator`` times a feature network's."""

    def __init__(self, evaluator, clock: Clock):
        self.evaluator, self.clock = evaluator, clock

    def score_rectangles(self, observation, rectangles):
        return self.clock.timed(self.evaluator.score_rectangles, observation, rectangles)

    def __getattr__(self, name):
        return getattr(self.evaluator, name)


def evaluators(clock: Clock | None = None) -> dict[str, dict]:
    """``{name: {stage: Evaluator}}``, cheapest first by design (the measured cost decides
    the plot's order); the shipped CNN's calls timed on ``clock``."""
    from agents.evaluators.cnn import default_cnn_path, load_default_cnn

    paper_first = load_default("cascade", "paper")
    out = {
        "small": {"main": load_default("main", "small"),
                  "cascade": load_default("cascade", "small")},
        "paper": {"main": load_default("main", "paper"), "cascade": paper_first},
        "wide": {"main": untrained_sae(WIDE_HIDDEN), "cascade": paper_first},
        "patch cnn": {"main": PatchCNN(), "cascade": paper_first},
    }
    if clock is not None and default_cnn_path().is_file():
        out["cnn"] = {"main": TimedRectangles(load_default_cnn(), clock), "cascade": paper_first}
    return out


@dataclass
class Config:
    """Speed-up of each search against evaluator cost (python benchmarks/evaluator_cost.py)."""

    objects: Annotated[tuple[str, ...] | None, shared(
        "objects", "the paper's six; --quick: cosmetic")] = None
    seeds: Annotated[str | None, shared("seeds", "1")] = None
    repeats: Annotated[int | None, names("2; --quick: 1", "N")] = None
    """Rounds over every scene; a search's time is its fastest round."""
    plot: Annotated[Path | None, names(f"{DEFAULT_PLOT}; --quick: none", "PATH")] = None
    """The figure to write (evaluator_cost.json goes beside it)."""
    quick: bool = False
    """One scene, one round (the test suite's run)."""

    def __post_init__(self):
        quick = QUICK if self.quick else {}
        self.objects = tuple(self.objects or quick.get("objects", DEFAULT_OBJECTS))
        if self.seeds is None:
            self.seeds = quick.get("seeds", "1")
        if self.repeats is None:
            self.repeats = quick.get("repeats", 2)
        if self.plot is None and not self.quick:
            self.plot = DEFAULT_PLOT

    def check(self) -> None:
        seed_range(self.seeds)
        if self.repeats < 1:
            raise ValueError(f"--repeats must be >= 1, got {self.repeats}")
        if self.plot is not None and self.plot.suffix.lower() not in (".png", ".svg", ".pdf"):
            raise ValueError(f"--plot must end in .png, .svg or .pdf, got {self.plot}")


def _rotated(items, by: int) -> list:
    by %= len(items)
    return list(items[by:]) + list(items[:by])


def run(objects, seeds: int | range, repeats: int, agents=DEFAULT_AGENTS) -> dict:
    """``{evaluator: {"us_per_candidate": ..., "agents": {agent: figures}}}`` on ``seeds``
    (a range, or a count from 0); see the module doc for what is timed and how."""
    seeds = range(seeds) if isinstance(seeds, int) else seeds
    if "global" not in agents:
        raise ValueError("the speed-ups are against global search: include it in agents")
    warm_up()
    network, scoring = Clock(), Clock()
    built = {(e, a): build(a, network, scoring, stages)
             for e, stages in evaluators(network).items() for a in agents}
    evaluator_names = list(dict.fromkeys(e for e, _ in built))
    for agent in built.values():
        agent.load()
    # (object, seed) -> (evaluator, agent) -> [(seconds, evaluations, network seconds)]
    runs: dict = {}
    scenes = [(o, s) for o in objects for s in seeds]
    with tqdm(total=len(scenes) * repeats, desc="scene rounds", unit="round") as bar:
        for obj in objects:
            env = PyramidGraspEnv(object=obj)
            observations = [env.reset(seed=s)[0] for s in seeds]
            env.close()
            for agent in built.values():
                with single_threaded_torch():  # warm-up (lazy allocations): not timed
                    agent.search(observations[0])
            for round_ in range(repeats):
                for s, obs in enumerate(observations):
                    for e in _rotated(evaluator_names, round_):
                        for a in _rotated(list(agents), round_):
                            network.seconds = scoring.seconds = 0.0
                            with single_threaded_torch():
                                result = built[e, a].search(obs)
                            runs.setdefault((obj, s), {}).setdefault((e, a), []).append(
                                (result.seconds, result.evaluations, network.seconds))
                    bar.update()
    return summarise(runs, objects, evaluator_names, agents)


def summarise(runs: dict, objects, evaluator_names, agents) -> dict:
    """Per evaluator: cost per candidate, and per agent its medians and ratios to global."""
    out = {}
    for e in evaluator_names:
        fastest = {(scene, a): min(runs[scene][e, a]) for scene in runs for a in agents}
        per_object = {}
        for obj in objects:
            mine = {a: [v for (scene, b), v in fastest.items() if scene[0] == obj and b == a]
                    for a in agents}
            per_object[obj] = {a: (statistics.median(v[0] for v in mine[a]),
                                   statistics.median(v[1] for v in mine[a])) for a in agents}
        us = statistics.median(n / max(ev, 1) * 1e6 for (_, a), (_, ev, n) in fastest.items()
                               if a == "global")
        rows = {}
        for a in agents:
            fast = [per_object[o]["global"][0] / per_object[o][a][0] for o in objects]
            fewer = [per_object[o]["global"][1] / max(per_object[o][a][1], 1) for o in objects]
            share = [n / s for (_, b), (s, _, n) in fastest.items() if b == a]
            rows[a] = {
                "seconds": statistics.median(per_object[o][a][0] for o in objects),
                "evaluations": statistics.median(per_object[o][a][1] for o in objects),
                "speedup": statistics.median(fast),
                "evaluation_ratio": statistics.median(fewer),
                "network_share": statistics.median(share),
            }
        out[e] = {"us_per_candidate": us, "agents": rows}
    return out


def table(results: dict) -> str:
    """The results as a markdown table, cheapest evaluator first."""
    lines = ["| evaluator | us per candidate | agent | seconds per search | evaluations | "
             "x faster | x fewer evaluations (ceiling) | network share |",
             "|---|---|---|---|---|---|---|---|"]
    for e, r in sorted(results.items(), key=lambda item: item[1]["us_per_candidate"]):
        for a, row in r["agents"].items():
            lines.append(f"| {e} | {r['us_per_candidate']:.1f} | {a} | {row['seconds']:.3f} | "
                         f"{row['evaluations']:,.0f} | {row['speedup']:.1f} | "
                         f"{row['evaluation_ratio']:.1f} | {row['network_share']:.0%} |")
    return "\n".join(lines)


def plot(results: dict, path: Path, title: str) -> None:
    """Speed-up against cost per candidate, one line per agent, its evaluation ratio dashed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import NullLocator

    ordered = sorted(results.items(), key=lambda item: item[1]["us_per_candidate"])
    cost = [r["us_per_candidate"] for _, r in ordered]
    agents = [a for a in next(iter(results.values()))["agents"] if a != "global"]
    fig, ax = plt.subplots(figsize=(9.8, 4.8))
    for colour, a in zip(plt.rcParams["axes.prop_cycle"].by_key()["color"], agents,
                         strict=False):
        ax.plot(cost, [r["agents"][a]["speedup"] for _, r in ordered], "o-", color=colour,
                label=f"{a}: speed-up")
        if a != "cascade":  # its evaluations are mostly the cheap first stage's: no ceiling
            ax.plot(cost, [r["agents"][a]["evaluation_ratio"] for _, r in ordered], "--",
                    color=colour, alpha=0.7, label=f"{a}: evaluation ratio (ceiling)")
    ax.axhline(1.0, color="grey", lw=0.8)
    ax.set_xscale("log")
    ax.set_yscale("log")
    # One labelled tick per evaluator (its name and cost), none of matplotlib's log labels
    # (those of a short log range overlap); a label close to the one before drops two lines.
    labels, low = [], False
    for i, ((name, _), us) in enumerate(zip(ordered, cost, strict=True)):
        low = i > 0 and not low and np.log10(us / cost[i - 1]) < 0.15
        labels.append(("\n\n" if low else "") + f"{name}\n{us:.1f} us")
    ax.set_xticks(cost, labels)
    ax.xaxis.set_minor_locator(NullLocator())
    log_ticks(ax.yaxis)
    ax.set_xlabel("evaluator cost per candidate (us, measured in global search)")
    ax.set_ylabel("x faster than global search")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0)
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> dict:
    args = parse(Config, argv)
    seeds = seed_range(args.seeds)
    results = run(args.objects, seeds, args.repeats)
    scenes = f"{len(args.objects)} object(s) x {len(seeds)} seed(s), fastest of {args.repeats}"
    print(f"speed-up against global search, same scenes ({scenes}); 2-core CPU, torch "
          f"{torch.__version__}")
    print(table(results))
    if args.plot is not None:
        plot(results, args.plot, f"pyramid-grasp: {scenes}")
        args.plot.with_name("evaluator_cost.json").write_text(json.dumps(results, indent=1))
        print(f"wrote {args.plot} and {args.plot.with_name('evaluator_cost.json')}")
    return results


if __name__ == "__main__":
    main()
