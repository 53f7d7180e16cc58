"""Does who imports torch first change search speed? Two child processes, interleaved.

    python -m benchmarks.import_order [--objects comb scissors] [--seeds 2] [--rounds 2]

Each round runs :mod:`benchmarks.search_speed` twice, in fresh interpreters: once with
``import torch`` before ``import agents`` (what a user of stable-baselines3, Lightning or
their own torch model does) and once the other way round, the two orders alternating so a
slow spell on this shared machine hits both. Prints, per agent, the median search time in
each order and their ratio, and the thread settings each child had in effect (they must be
the same for the times to be).
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
from dataclasses import dataclass
from typing import Annotated

from benchmarks.compare_search import DEFAULT_AGENTS
from grasp_env.cli import names, parse, seed_range, shared

ORDERS = {"torch first": "import torch\nimport agents\n", "agents first": "import agents\n"
                                                                          "import torch\n"}

CHILD = """{imports}
import json
from benchmarks import search_speed
from grasp_env.util.threads import thread_settings
rows = search_speed.run({objects!r}, {agents!r}, {seeds}, {repeats})
seconds = {{f"{{o}}|{{a}}": r["seconds"] for (o, a), r in rows.items()}}
print("RESULT " + json.dumps({{"settings": thread_settings(), "seconds": seconds}}))
"""


@dataclass
class Config:
    """Search times, torch imported before or after agents (python -m benchmarks.import_order)."""

    objects: Annotated[tuple[str, ...], shared("objects", "comb scissors")] = ("comb", "scissors")
    agents: Annotated[tuple[str, ...], names("global cascade pyramid-2 pyramid-3",
                                             "SPEC [SPEC ...]")] = DEFAULT_AGENTS
    """Agents to time."""
    seeds: Annotated[str, shared("seeds", "2")] = "2"
    repeats: int = 2
    """Rounds over every scene inside one child (a search's time is its fastest)."""
    rounds: int = 2
    """Child processes per import order, alternating."""

    def check(self) -> None:
        seed_range(self.seeds)
        for name in ("repeats", "rounds"):
            if getattr(self, name) < 1:
                raise ValueError(f"--{name} must be >= 1, got {getattr(self, name)}")


def run_child(imports: str, config: Config) -> dict:
    """One fresh interpreter's search times and thread settings."""
    code = CHILD.format(imports=imports, objects=list(config.objects),
                        agents=list(config.agents), seeds=list(seed_range(config.seeds)),
                        repeats=config.repeats)
    env = {k: v for k, v in os.environ.items() if k != "OMP_WAIT_POLICY"}
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                          timeout=3600)
    if done.returncode != 0:
        raise RuntimeError(f"child failed:\n{done.stderr[-3000:]}")
    line = next(x for x in done.stdout.splitlines() if x.startswith("RESULT "))
    return json.loads(line[len("RESULT "):])


def main(argv=None) -> dict:
    config = parse(Config, argv)
    times = {order: {} for order in ORDERS}
    settings = {}
    for round_ in range(config.rounds):
        order_list = list(ORDERS) if round_ % 2 == 0 else list(ORDERS)[::-1]
        for order in order_list:
            child = run_child(ORDERS[order], config)
            settings[order] = child["settings"]
            for key, seconds in child["seconds"].items():
                times[order].setdefault(key, []).append(seconds)
    print(f"{config.rounds} child processes per order, alternating; each: "
          f"{len(seed_range(config.seeds))} seeds x {len(config.objects)} objects, fastest of "
          f"{config.repeats}")
    print("| agent | torch first (s) | agents first (s) | torch first / agents first |")
    print("|---|---|---|---|")
    ratios = {}
    for agent in config.agents:
        medians = {}
        for order in ORDERS:
            per_object = [statistics.median(times[order][f"{o}|{agent}"]) for o in config.objects]
            medians[order] = statistics.median(per_object)
        ratios[agent] = medians["torch first"] / medians["agents first"]
        print(f"| {agent} | {medians['torch first']:.4f} | {medians['agents first']:.4f} | "
              f"{ratios[agent]:.2f} |")
    for order, values in settings.items():
        print(f"thread settings, {order}: {values}")
    same = settings["torch first"] == settings["agents first"]
    print(f"thread settings the same in both orders: {same}")
    return {"ratios": ratios, "settings": settings}


if __name__ == "__main__":
    main()
