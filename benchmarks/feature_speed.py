"""How fast are the 7-channel patch features?

    python -m benchmarks.feature_speed [--step 12] [--repeats 3] [--small]

Times :func:`~agents.perception.channels.channel_map` of a 640x480 frame and
:func:`~agents.perception.patches.patch_features` of a whole-image grid of candidates,
reference and fast path; with ``--small``, the pyramid-layer case (a 160x120 map, a few
random rectangles per (angle, size) group).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import cv2
import numba
import numpy as np

from agents.perception.channels import channel_map
from agents.perception.patches import patch_features
from agents.perception.spec import FEATURE_DIM
from grasp_env.cli import parse
from grasp_env.geometry.rectangles import wrap_angle
from grasp_env.sensors.kinect import KINECT_V1


@dataclass
class Config:
    """Benchmark the 7-channel patch features (python -m benchmarks.feature_speed)."""

    step: int = 12
    """Centre grid step (pixels)."""
    angles: int = 12
    """Angles per centre."""
    repeats: int = 3
    """Timed repeats (the fastest counts)."""
    threads: int = 2
    """OpenCV and numba threads."""
    small: bool = False
    """The pyramid-layer case: angles x 3 sizes groups of --per-group random rectangles on a
    160x120 map."""
    per_group: int = 20
    """Rectangles per group with --small."""

    def check(self) -> None:
        for name in ("step", "angles", "repeats", "threads", "per_group"):
            if getattr(self, name) < 1:
                raise ValueError(f"--{name.replace('_', '-')} must be >= 1")


def _benchmark_inputs(rng: np.random.Generator, n_angles: int, sizes, step: int):
    height, width = KINECT_V1.height, KINECT_V1.width
    yy, xx = np.mgrid[0:height, 0:width]
    rgb = rng.integers(0, 256, (height, width, 3), dtype=np.uint8)
    rgb = cv2.GaussianBlur(rgb, (0, 0), 3)
    depth = (1.0 + 0.05 * np.sin(xx / 40.0) * np.cos(yy / 30.0)).astype(np.float32)
    depth[rng.random(depth.shape) < 0.02] = 0.0
    intrinsics = KINECT_V1.intrinsics()
    cy, cx = np.mgrid[0:height:step, 0:width:step]
    centres = np.stack([cx.ravel(), cy.ravel()], axis=1).astype(np.float64)
    angles = wrap_angle(np.arange(n_angles) * np.pi / n_angles)
    rects = [np.column_stack([centres, np.full(len(centres), a), np.full(len(centres), w),
                              np.full(len(centres), h)])
             for a in angles for (w, h) in sizes]
    return rgb, depth, intrinsics, np.concatenate(rects)


def _small_benchmark_inputs(rng: np.random.Generator, channels: np.ndarray, n_angles: int,
                            per_group: int):
    """A 160x120 pyramid layer of ``channels`` and ``per_group`` random rectangles for each of
    ``n_angles`` x 3 sizes (the benchmark sizes at the layer's 1/4 scale)."""
    layer = cv2.resize(channels, (160, 120), interpolation=cv2.INTER_AREA)
    angles = wrap_angle(np.arange(n_angles) * np.pi / n_angles)
    rects = [np.column_stack([rng.uniform(0, 160, per_group), rng.uniform(0, 120, per_group),
                              np.full(per_group, a), np.full(per_group, w),
                              np.full(per_group, h)])
             for a in angles for (w, h) in [(10.0, 5.0), (15.0, 5.0), (20.0, 7.5)]]
    return layer, np.concatenate(rects)


def main(argv=None) -> None:
    args = parse(Config, argv)
    cv2.setNumThreads(args.threads)
    numba.set_num_threads(args.threads)
    rng = np.random.default_rng(0)
    sizes = [(40.0, 20.0), (60.0, 20.0), (80.0, 30.0)]
    rgb, depth, intrinsics, rects = _benchmark_inputs(rng, args.angles, sizes, args.step)

    def best_of(fn, calls=1):
        """Fastest of the repeats, as (wall seconds, process CPU seconds) per call."""
        runs = []
        for _ in range(args.repeats):
            wall, cpu = time.perf_counter(), time.process_time()
            for _ in range(calls):
                fn()
            runs.append(((time.perf_counter() - wall) / calls,
                         (time.process_time() - cpu) / calls))
        return min(runs)

    channels = channel_map(rgb, depth, intrinsics)
    if args.small:
        layer, rects = _small_benchmark_inputs(rng, channels, args.angles, args.per_group)
        groups = len(rects) // args.per_group
        buffer = np.zeros((len(rects), FEATURE_DIM), dtype=np.float32)
        for fast in (False, True):
            wall, cpu = best_of(lambda f=fast: patch_features(layer, rects, out=buffer, fast=f),
                                calls=10)
            print(f"patch_features 160x120, {groups} groups x {args.per_group} rectangles, "
                  f"fast={fast}: {wall * 1e3:.1f} ms wall = "
                  f"{wall * 1e3 / groups:.3f} ms per group; {cpu * 1e3:.1f} ms CPU")
        return
    map_wall, map_cpu = best_of(lambda: channel_map(rgb, depth, intrinsics))
    feat_wall, feat_cpu = best_of(lambda: patch_features(channels, rects))
    buffer = np.zeros((len(rects), FEATURE_DIM), dtype=np.float32)
    reuse_wall, reuse_cpu = best_of(lambda: patch_features(channels, rects, out=buffer))
    fast_wall, fast_cpu = best_of(lambda: patch_features(channels, rects, out=buffer, fast=True))
    print(f"channel_map 640x480: {map_wall * 1e3:.1f} ms wall, {map_cpu * 1e3:.1f} ms CPU")
    print(f"patch_features: {len(rects)} candidates ({args.angles} angles x {len(sizes)} sizes): "
          f"{feat_wall * 1e3:.0f} ms wall = {len(rects) / feat_wall:,.0f} candidates/s; "
          f"{feat_cpu * 1e3:.0f} ms CPU = {len(rects) / feat_cpu:,.0f} candidates/CPU-s")
    print(f"  into a reused out= buffer: {len(rects) / reuse_wall:,.0f} candidates/s wall, "
          f"{len(rects) / reuse_cpu:,.0f} candidates/CPU-s")
    print(f"  fast=True, reused buffer: {len(rects) / fast_wall:,.0f} candidates/s wall, "
          f"{len(rects) / fast_cpu:,.0f} candidates/CPU-s")


if __name__ == "__main__":
    main()
