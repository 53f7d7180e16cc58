"""The paper's comparison on our simulator: global vs cascade vs pyramid search.

    python benchmarks/compare_search.py                 # the full default run
    python benchmarks/compare_search.py --quick         # a tiny smoke run
    python benchmarks/compare_search.py --scene pile    # clear-the-table rounds in clutter

Single-object scenes (:mod:`benchmarks.single_object`): for every (object, seed) every agent
searches the same observation and its rectangle is executed for lift success. Clutter
(``--scene pile|packed``, :mod:`benchmarks.clutter_rounds`): for every seed every agent
plays its own clear-the-table round from the same initial scene. Writes to ``--out``:

* ``results.json`` (the schema of :mod:`benchmarks.results`, docs/results_schema.md): the
  settings, digests of the code and inputs, the package versions, every command that wrote
  it (git commit, command line), one record per run, a summary;
* ``report.md`` and figures: single objects, the analogues of the paper's Tables III-V,
  lift success, evaluations, speed-ups against global search (``search_time.png``,
  ``score.png``, ``rectangles_<object>.png``); clutter, GSR and DR per agent
  (``clutter_<scene>.png``);
* with ``--video``: ``videos/<object>__<agent>__<seed>.mp4`` of each execution.

A rerun with the same ``--out`` resumes (:mod:`benchmarks.runner`): results recorded by
other code or assets, object files, plug-in agents' sources, settings or package versions
are refused, as is a file with a malformed, repeated or edited record. A rerun with other
objects, agents or seeds adds its runs to ``results.json``, which keeps every run recorded
there, while the summary and report cover only what the command asks for, over the scenes
every one of its agents has run. ``--seeds`` is a count (seeds 0 to N - 1) or a range
``A..B`` (seeds A to B - 1, as ``gen:A..B`` names objects).
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Literal

import tyro

import grasp_env
from benchmarks.agent_calls import DEFAULT_SEARCH_TIMEOUT_S
from benchmarks.agent_specs import check_distinct, evaluator_record, parse_agent_spec
from benchmarks.results import MAX_SEED
from grasp_env import cli
from grasp_env.cli import names, parse, shared
from grasp_env.util.backends import check_backend
from grasp_env.util.files import check_output_dir

DEFAULT_OBJECTS = grasp_env.PAPER_OBJECTS
DEFAULT_AGENTS = ("global", "cascade", "pyramid-2", "pyramid-3")
# 30 lifts per object and agent (Wilson 95% interval about +-10 points), 180 pooled (+-4).
DEFAULT_SEEDS = 30
QUICK = {"objects": ("flashlight", "cosmetic"), "agents": ("global", "pyramid-3"), "seeds": "1"}
# Clutter (--scene pile|packed): rounds of n_objects drawn from the whole catalogue. 30 seeds
# keep a default run near 10 minutes here (see the README); --quick plays one 3-object round.
CLUTTER_OBJECTS = ("catalogue",)
CLUTTER_SEEDS = 30
CLUTTER_QUICK = {"objects": ("paper",), "agents": ("global", "pyramid-3"), "seeds": "1",
                 "n_objects": 3}
MAX_SCENES = 100_000
"""Seeds one command may ask for (more is days of work: split it over several --out)."""
MAX_RUNS = 100_000
"""Runs (scenes x agents) one command may ask for: at
:data:`benchmarks.runner.SECONDS_PER_RUN` more than half a day of work; split it over
several --out."""


def parse_seeds(text: str) -> tuple[int, int]:
    """``--seeds`` (:func:`grasp_env.cli.parse_seeds`) as ``(start, stop)``, at most
    :data:`MAX_SCENES` seeds (split more over several --out) and none above
    :data:`benchmarks.results.MAX_SEED`."""
    return cli.parse_seeds(text, most=MAX_SCENES, highest=MAX_SEED)


@dataclass
class Config:
    """Compare grasp-search methods on the simulator (python benchmarks/compare_search.py)."""

    scene: Literal["single", "pile", "packed"] = "single"
    """single: the paper's one-object scenes; pile or packed: clear-the-table rounds in clutter
    (PyramidGraspClutter-v0), every agent playing its own round from the same scene."""
    objects: Annotated[tuple[str, ...] | None, shared(
        "objects", "the paper's six; --quick: flashlight cosmetic; clutter: catalogue")] = None
    # In clutter --objects is what rounds draw from.
    n_objects: Annotated[int | None, names("5; clutter --quick: 3", "N")] = None
    """Objects at the start of a clutter round."""
    agents: Annotated[tuple[str, ...] | None, names(
        "global cascade pyramid-2 pyramid-3; --quick: global pyramid-3", "SPEC [SPEC ...]")] = None
    """Agents: names, name:key=value,... (e.g. pyramid:layers=2) or module:Class."""
    # Every agent sees the same scene for a given (object, seed).
    seeds: Annotated[str | None, shared(
        "seeds", f"{DEFAULT_SEEDS}; clutter: {CLUTTER_SEEDS}; --quick: 1")] = None
    out: Annotated[Path, shared("out", "results/compare_search")] = Path("results/compare_search")
    # --workers: on a busy or 2-core machine 1 is faster, and timings are fairest with 1.
    workers: Annotated[int, shared("workers", "1")] = 1
    backend: Annotated[Literal["local", "ray"], shared("backend", "local")] = "local"
    address: Annotated[str | None, shared("address", "a new local Ray instance")] = None
    quick: bool = False
    """A tiny run for smoke tests."""
    execute: bool = True
    """Execute each chosen rectangle in the env for lift success."""
    video: bool = False
    """Save a video of each execution."""
    depth_noise: str = "kinect"
    """The env's depth model (see grasp_env.sensors)."""
    robot: Annotated[str, shared("robot", "gantry")] = "gantry"  # agents search with its hand
    randomize: Literal["none", "light", "full"] = "none"
    """The env's randomization preset (grasp_env.randomization), drawn from each scene's seed."""
    search_timeout: Annotated[float, names(f"{DEFAULT_SEARCH_TIMEOUT_S:g}", "SECONDS")] = (
        DEFAULT_SEARCH_TIMEOUT_S)
    """A search that does not return within this is recorded as agent_timeout and the command
    stops (rerun to resume): see benchmarks.agent_calls."""
    evaluator: Annotated[str | None, names("paper", "SIZE|FILE|main=X,cascade=Y")] = None
    """The grid agents' evaluator: paper, small, a weight file (the main evaluator; the
    cascade's first stage stays the paper one) or main=X,cascade=Y (sizes or files)."""
    suite: tyro.conf.Suppress[str | None] = None
    """The protocol suite and part the leaderboard runs this as (not a command-line option)."""

    def __post_init__(self):
        clutter = self.scene != "single"
        defaults = {"objects": CLUTTER_OBJECTS, "seeds": str(CLUTTER_SEEDS)} if clutter else {
            "objects": DEFAULT_OBJECTS, "seeds": str(DEFAULT_SEEDS)}
        if self.quick:
            defaults |= CLUTTER_QUICK if clutter else QUICK
        # An option given with no value is refused in check(), not read as its default.
        self.objects = tuple(defaults["objects"] if self.objects is None else self.objects)
        self.agents = tuple(defaults.get("agents", DEFAULT_AGENTS) if self.agents is None
                            else self.agents)
        if self.seeds is None:
            self.seeds = defaults["seeds"]
        if self.n_objects is None:
            self.n_objects = defaults.get("n_objects", 5)

    @property
    def clutter(self) -> bool:
        return self.scene != "single"

    @property
    def seed_range(self) -> tuple[int, int]:
        """``(start, stop)`` of ``--seeds``."""
        return parse_seeds(self.seeds)

    def object_names(self) -> list[str]:
        """Every object the runs may hold (splits and gen:A..B spelled out)."""
        from grasp_env.objects.splits import resolve_objects

        return resolve_objects(list(self.objects))

    def scene_count(self) -> int:
        """The scenes asked for: (object, seed) pairs, or clutter rounds (seeds)."""
        start, stop = self.seed_range
        return (stop - start) * (1 if self.clutter else len(self.object_names()))

    def planned_runs(self) -> int:
        """Runs asked for: scenes x agents (a resume does those its file lacks)."""
        return self.scene_count() * len(self.agents)

    def check(self) -> None:
        """Raise ValueError on options no run could use."""
        from grasp_env.sensors import available_depth_models

        self.seed_range  # noqa: B018 (raises on a bad --seeds)
        for option, given in (("--agents", self.agents), ("--objects", self.objects)):
            if not given:
                raise ValueError(f"{option} names nothing: give at least one, or leave the "
                                 "option out for the defaults")
        if not (self.search_timeout > 0 and math.isfinite(self.search_timeout)):
            raise ValueError(f"--search-timeout must be a number of seconds > 0, got "
                             f"{self.search_timeout:g}")
        if not str(self.out).strip():
            raise ValueError("--out must name a directory, got an empty string")
        if self.workers < 1:
            raise ValueError(f"--workers must be >= 1, got {self.workers}")
        if self.n_objects < 1:
            raise ValueError(f"--n-objects must be >= 1, got {self.n_objects}")
        if self.clutter and not self.execute:
            raise ValueError("a clutter round is closed-loop: it needs --execute")
        check_backend(self.backend, self.address)
        if self.video and self.backend != "local":  # the driver alone writes files
            raise ValueError("--video is written by the process that runs the scene: "
                             "use it with --backend local")
        # The same agent twice would be one column twice (runs are keyed by spec); refused
        # rather than deduplicated, so the report's columns are always those asked for.
        for spec in self.agents:
            parse_agent_spec(spec)
        check_distinct(self.agents)
        repeated = [o for i, o in enumerate(self.objects) if o in self.objects[:i]]
        if repeated:
            raise ValueError(f"--objects names {repeated[0]!r} twice")
        check_output_dir(self.out)
        evaluator_record(self.evaluator)  # a malformed --evaluator; files are checked later
        from benchmarks.runner import SECONDS_PER_RUN
        from grasp_env.robots import available_robots

        if self.robot not in available_robots():
            raise ValueError(f"--robot must be one of {available_robots()}, got {self.robot!r}")
        try:
            runs = self.planned_runs()
        except ValueError:  # an unknown object: refused, by name, before any scene
            runs = 0
        if runs > MAX_RUNS:
            raise ValueError(f"this command asks for {runs:,} runs ({self.scene_count():,} "
                             f"scenes x {len(self.agents)} agents), about "
                             f"{runs * SECONDS_PER_RUN / 3600:,.0f} hours; at most "
                             f"{MAX_RUNS:,} in one command (split them over several --out)")
        if self.depth_noise not in available_depth_models():
            raise ValueError(f"--depth-noise must be one of {available_depth_models()}, "
                             f"got {self.depth_noise!r}")


def main(argv=None) -> int:
    from benchmarks import runner

    config = parse(Config, argv)
    return runner.run(config, None if argv is None else list(argv))


if __name__ == "__main__":
    sys.exit(main())
