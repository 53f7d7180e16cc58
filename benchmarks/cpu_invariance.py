"""Do the images and scores follow the host CPU? Emulate hosts of other SIMD levels and see.

    python -m benchmarks.cpu_invariance [--objects flashlight shovel] [--seeds 2]
        [--levels avx sse4.1 ssse3] [--agents pyramid-3] [--unpinned]

Each level runs in a fresh process with ``GALLIUM_OVERRIDE_CPU_CAPS`` (and llvmpipe's vector
width and torch's capability) set outside, as a host reporting that level would have them:
``avx`` is this project's AMD EPYC as it is (AVX2), ``sse4.1`` and ``ssse3`` older x86 hosts.
Per object and seed it digests the colour and depth images and each agent's rectangle and
score, and prints whether every level agrees. With the pins of :mod:`grasp_env._cpu` they
must; ``--unpinned`` also runs each level with ``PYRAMID_GRASP_NATIVE_CPU=1`` to show what
the pins remove. Exits 1 if a pinned level differs.
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
from dataclasses import dataclass
from typing import Annotated

from grasp_env.cli import parse, seed_range, shared

# What each emulated host sets (a host's own llvmpipe would pick the width from its level).
LEVEL_ENV = {
    "avx": {"GALLIUM_OVERRIDE_CPU_CAPS": "avx", "LP_NATIVE_VECTOR_WIDTH": "256",
            "ATEN_CPU_CAPABILITY": "avx2"},
    "sse4.1": {"GALLIUM_OVERRIDE_CPU_CAPS": "sse4.1", "LP_NATIVE_VECTOR_WIDTH": "128",
               "ATEN_CPU_CAPABILITY": "default"},
    "ssse3": {"GALLIUM_OVERRIDE_CPU_CAPS": "ssse3", "LP_NATIVE_VECTOR_WIDTH": "128",
              "ATEN_CPU_CAPABILITY": "default"},
}

# Runs in each emulated host: every scene's digests as one JSON line.
_CHILD = """
import hashlib, json, sys
import numpy as np
import agents
from grasp_env._cpu import cpu_record
from grasp_env.env import PyramidGraspEnv
objects, seeds, specs = json.loads(sys.argv[1])
def sha(a):
    return hashlib.sha256(np.ascontiguousarray(a).tobytes()).hexdigest()[:16]
made = {spec: agents.make(spec) for spec in specs}
out = {"pins": cpu_record()["pins"], "scenes": {}}
for name in objects:
    env = PyramidGraspEnv(object=name, depth_noise="none")
    for seed in seeds:
        obs, _ = env.reset(seed=seed)
        scene = {"rgb": sha(obs["rgb"]), "depth": sha(obs["depth"])}
        for spec, agent in made.items():
            agent.reset(seed=seed)
            result = agent.search(obs)
            scene[spec] = [np.asarray(result.rectangle, np.float64).round(9).tolist(),
                           float(result.score)]
        out["scenes"][f"{name}/{seed}"] = scene
    env.close()
print(json.dumps(out))
"""


def run_level(level: str, objects, seeds: list[int], specs, pinned: bool) -> dict:
    """The digests of one emulated host (see the module docstring)."""
    env = {k: v for k, v in os.environ.items() if k != "PYRAMID_GRASP_NATIVE_CPU"}
    env |= LEVEL_ENV[level] | {"MUJOCO_GL": env.get("MUJOCO_GL", "egl")}
    if not pinned:
        env["PYRAMID_GRASP_NATIVE_CPU"] = "1"
    done = subprocess.run([sys.executable, "-c", _CHILD, json.dumps([objects, seeds, specs])],
                          capture_output=True, text=True, env=env, timeout=3600)
    if done.returncode != 0:
        raise RuntimeError(f"level {level}: {done.stderr.strip().splitlines()[-1:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def differences(runs: dict[str, dict]) -> list[str]:
    """Lines naming each scene and stage where a level differs from the first one."""
    first, *others = runs
    lines = []
    for level in others:
        for scene, stages in runs[first]["scenes"].items():
            other = runs[level]["scenes"][scene]
            changed = [k for k, v in stages.items() if other[k] != v]
            if changed:
                lines.append(f"  {level} vs {first}, {scene}: {', '.join(changed)} differ")
    return lines


@dataclass
class Config:
    """Render and score under emulated host SIMD levels and compare
    (python -m benchmarks.cpu_invariance)."""

    # The textured objects are the ones whose pixels followed the level.
    objects: Annotated[tuple[str, ...], shared("objects", "flashlight shovel")] = (
        "flashlight", "shovel")
    seeds: Annotated[str, shared("seeds", "2")] = "2"
    levels: tuple[str, ...] = ("avx", "sse4.1", "ssse3")
    """Emulated host levels: avx, sse4.1, ssse3."""
    agents: tuple[str, ...] = ("pyramid-3",)
    """Agents whose rectangle and score are compared (none: images only)."""
    unpinned: bool = False
    """Also run every level without the pins, to show what they remove."""

    def check(self) -> None:
        unknown = [level for level in self.levels if level not in LEVEL_ENV]
        if unknown:
            raise ValueError(f"--levels: unknown level {unknown[0]!r}; use {', '.join(LEVEL_ENV)}")
        if len(self.levels) < 2:
            raise ValueError("--levels needs two levels at least to compare")
        seed_range(self.seeds, most=100)


def main(argv=None) -> int:
    args = parse(Config, argv)
    objects, specs, seeds = list(args.objects), list(args.agents), list(seed_range(args.seeds))
    status = 0
    for pinned in (True, False) if args.unpinned else (True,):
        runs = {level: run_level(level, objects, seeds, specs, pinned)
                for level in args.levels}
        digest = hashlib.sha256(json.dumps(runs[args.levels[0]]["scenes"],
                                           sort_keys=True).encode()).hexdigest()[:16]
        lines = differences(runs)
        label = "pinned" if pinned else "unpinned (PYRAMID_GRASP_NATIVE_CPU=1)"
        print(f"{label}: {len(objects) * len(seeds)} scenes x {len(args.levels)} levels "
              f"({', '.join(args.levels)}), images and {', '.join(specs) or 'no agent'}: "
              + ("identical" if not lines else f"{len(lines)} scene-levels differ")
              + f" (digest of {args.levels[0]}: {digest})")
        print("\n".join(lines[:20]))
        if pinned and lines:
            status = 1
    return status


if __name__ == "__main__":
    sys.exit(main())
