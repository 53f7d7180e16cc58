"""The robots side by side: what grasping with the Franka Panda costs against the gantry.

    python -m benchmarks.robot_report                      # protocol v1's seeds (hours)
    python -m benchmarks.robot_report --paper-seeds 10 --unseen-seeds 3 --pile-rounds 10

Runs, with compare_search's runner (resumable, one folder a robot and part under ``--out``),
the same scenes for every robot in ``--robots``:

* ``paper``: the paper's six objects, one a scene (protocol v1's paper suite);
* ``unseen``: the test-split scans and generated objects of protocol v1's unseen suite,
  plain look (``--unseen-randomized`` adds the randomized part);
* ``pile``: clear-the-table rounds of 5 test-split objects dropped in a pile.

Then writes ``--doc``/report.md and robots.png: per robot, part and agent the lift success
(clutter: the grasp success rate over attempts) with its Wilson 95% interval, the failures by
reason (``unreachable``, ``arm_collision``, ``too_wide``, ...), the median search time and
:mod:`benchmarks.env_speed`'s reset and step medians of each robot, measured one after the
other in the same process. Fewer seeds than the protocol's are reported as such.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

from benchmarks import compare_search, protocol, runner
from grasp_env.cli import names, parse, shared

DEFAULT_OUT = "results/robots"
DEFAULT_DOC = "docs/robots"
QUICK_OUT = "results/robots_quick"
PAPER_AGENTS = ("pyramid-3", "dense")
UNSEEN_AGENTS = ("global", "pyramid-3", "pyramid-3:evaluator=cnn", "dense")
PILE_AGENTS = ("pyramid-3", "dense")


@dataclass
class Config:
    """The robots side by side on the same scenes (python -m benchmarks.robot_report)."""

    robots: Annotated[tuple[str, ...], names("gantry panda", "ROBOT [ROBOT ...]")] = (
        "gantry", "panda")
    """The robots compared (grasp_env.robots); the first is the reference."""
    paper_seeds: int = protocol.SUITES["paper"][0].seeds
    """Seeds of every paper object (protocol v1: 30; 0 skips the part)."""
    unseen_seeds: int = protocol.SUITES["unseen"][0].seeds
    """Seeds of every unseen object (protocol v1: 10; 0 skips the part)."""
    unseen_randomized: bool = False
    """Also the unseen suite's randomized part."""
    pile_rounds: int = protocol.SUITES["pile"][0].seeds
    """Pile rounds (protocol v1: 30; 0 skips the part)."""
    paper_agents: tuple[str, ...] = PAPER_AGENTS
    """Agents of the paper part."""
    unseen_agents: tuple[str, ...] = UNSEEN_AGENTS
    """Agents of the unseen part(s)."""
    pile_agents: tuple[str, ...] = PILE_AGENTS
    """Agents of the pile part."""
    out: Annotated[str | None, shared("out", f"{DEFAULT_OUT}; --quick: {QUICK_OUT}")] = None
    # the results: one compare_search folder a robot and part; a rerun resumes
    doc: Annotated[str | None, names(f"{DEFAULT_DOC}; --quick: the --out folder", "DIR")] = None
    """Where report.md, robots.json and robots.png are written."""
    speed_repeats: int = 10
    """Timed episodes per robot for the env's reset and step medians (0: not measured)."""
    quick: bool = False
    """A smoke-size slice: the first two objects and one seed of each single-object part,
    one 3-object pile round (not a result to cite)."""
    workers: Annotated[int, shared("workers", "1")] = 1
    report_only: bool = False
    """Write the report from the folders as they are, running nothing."""

    def __post_init__(self):
        if self.out is None:
            self.out = QUICK_OUT if self.quick else DEFAULT_OUT
        if self.doc is None:  # a smoke slice never overwrites the committed report
            self.doc = self.out if self.quick else DEFAULT_DOC

    def parts(self) -> list[tuple[str, str, compare_search.Config]]:
        """``(part, robot, compare_search config)`` of every run, part by part."""
        paper = protocol.SUITES["paper"][0]
        plain, randomized = protocol.SUITES["unseen"]
        pile = protocol.SUITES["pile"][0]
        chosen = [("paper", paper, self.paper_seeds, self.paper_agents),
                  ("unseen", plain, self.unseen_seeds, self.unseen_agents)]
        if self.unseen_randomized:
            chosen.append(("unseen-randomized", randomized, self.unseen_seeds,
                           self.unseen_agents))
        chosen.append(("pile", pile, self.pile_rounds, self.pile_agents))
        found = []
        for name, part, seeds, agents in chosen:
            if seeds <= 0:
                continue
            options = {k: v for k, v in part.options(self.quick).items() if v is not None}
            if not self.quick:
                options["seeds"] = str(seeds)
            for robot in self.robots:
                found.append((name, robot, compare_search.Config(
                    **options, agents=agents, robot=robot, workers=self.workers,
                    out=str(Path(self.out) / robot / name))))
        return found

    def check(self) -> None:
        if not self.robots:
            raise ValueError("--robots names nothing: give at least one robot")
        if len(set(self.robots)) != len(self.robots):
            raise ValueError(f"--robots names a robot twice: {' '.join(self.robots)}")
        for flag in ("paper_seeds", "unseen_seeds", "pile_rounds", "speed_repeats"):
            if getattr(self, flag) < 0:
                raise ValueError(f"--{flag.replace('_', '-')} must be >= 0, got "
                                 f"{getattr(self, flag)}")
        if not self.parts():
            raise ValueError("every part is skipped (--paper-seeds, --unseen-seeds and "
                             "--pile-rounds are 0): nothing to report")
        for _, _, config in self.parts():
            config.check()


def main(argv=None) -> int:
    config = parse(Config, argv)  # checked: one error line and exit 2
    parts = config.parts()
    if not config.report_only:
        for _, _, part_config in parts:
            status = runner.run(part_config, argv, module="benchmarks.robot_report")
            if status != 0:
                return status
    from benchmarks.robot_tables import write_report
    write_report(config, parts, argv)
    return 0


if __name__ == "__main__":
    sys.exit(main())
