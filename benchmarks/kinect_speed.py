"""How long does the Kinect noise model take on one 640x480 frame?

    python -m benchmarks.kinect_speed [--repeats 50]

A table plane 0.8 m away with a 10 cm box on it; prints the best and the median time of
:meth:`grasp_env.sensors.kinect.KinectNoise.apply`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from grasp_env.cli import parse
from grasp_env.sensors.kinect import KINECT_V1, KinectNoise


@dataclass
class Config:
    """Time the Kinect noise model on one frame (python -m benchmarks.kinect_speed)."""

    repeats: int = 50
    """Frames timed (after one untimed frame that builds the cached tables)."""

    def check(self) -> None:
        if self.repeats < 1:
            raise ValueError(f"--repeats must be >= 1, got {self.repeats}")


def demo_scene() -> tuple[np.ndarray, np.ndarray]:
    """A table plane 0.8 m away with a 10 cm box on it; returns (depth, K)."""
    k = KINECT_V1.intrinsics()
    depth = np.full((KINECT_V1.height, KINECT_V1.width), 0.8, dtype=np.float32)
    depth[180:300, 260:380] = 0.7
    return depth, k


def time_one_frame(repeats: int) -> tuple[float, float]:
    """Best and median seconds for one frame of the demo scene."""
    depth, k = demo_scene()
    model = KinectNoise()
    rng = np.random.default_rng(0)
    model.apply(depth, k, rng)  # builds the cached tables and buffers
    seconds = []
    for _ in range(repeats):
        start = time.perf_counter()
        model.apply(depth, k, rng)
        seconds.append(time.perf_counter() - start)
    return float(np.min(seconds)), float(np.median(seconds))


def main(argv=None) -> None:
    config = parse(Config, argv)
    best, median = time_one_frame(config.repeats)
    print(f"KinectNoise.apply, {KINECT_V1.width}x{KINECT_V1.height}: best {best * 1e3:.1f} ms, "
          f"median {median * 1e3:.1f} ms")


if __name__ == "__main__":
    main()
