"""How fast is PyramidGrasp-v0? Medians over repeated runs, printed as a table.

    python -m benchmarks.env_speed [--object flashlight] [--repeats 20]

Figures: reset (scene reset + settle + RGB-D render + Kinect noise) ms, step (one full
grasp execution) ms, Kinect render fps (RGB + depth) and simulation steps per second
during grasp execution. Goals on 2 cores: reset <= 150 ms, step <= 250 ms.
"""

import statistics
import time
from dataclasses import dataclass

from grasp_env.cli import parse
from grasp_env.env import PyramidGraspEnv

RESET_GOAL_MS, STEP_GOAL_MS = 150.0, 250.0


@dataclass
class Config:
    """How fast is PyramidGrasp-v0 (python -m benchmarks.env_speed)?"""

    object: str = "flashlight"
    """Object name or mesh path."""
    repeats: int = 20
    """Timed episodes (the medians are over these)."""

    def check(self) -> None:
        if self.repeats < 1:
            raise ValueError(f"--repeats must be >= 1, got {self.repeats}")


def measure(object_name: str, repeats: int) -> dict:
    env = PyramidGraspEnv(object=object_name)
    env.reset(seed=0)  # compiles the scene and creates the renderers: not timed
    resets, steps, renders, sim_rates = [], [], [], []
    for seed in range(1, repeats + 1):
        t0 = time.perf_counter()
        _, info = env.reset(seed=seed)
        resets.append(time.perf_counter() - t0)
        renders.append(info["timing"]["render_s"])
        rect = env.reference_rectangles()[0]
        t0 = time.perf_counter()
        _, _, _, _, info = env.step(rect)
        steps.append(time.perf_counter() - t0)
        timing = info["timing"]
        if timing["sim_steps"]:
            sim_rates.append(timing["sim_steps"] / timing["execute_s"])
    env.close()
    return {
        "reset_ms": 1000 * statistics.median(resets),
        "step_ms": 1000 * statistics.median(steps),
        "render_fps": 1.0 / statistics.median(renders),
        "sim_steps_per_s": statistics.median(sim_rates) if sim_rates else float("nan"),
    }


def main(argv=None):
    args = parse(Config, argv)
    r = measure(args.object, args.repeats)
    print(f"PyramidGrasp-v0 speed, object={args.object}, median of {args.repeats}")
    print("| figure | value | goal |")
    print("|---|---|---|")
    print(
        f"| reset (settle + RGB-D + noise) | {r['reset_ms']:.1f} ms | <= {RESET_GOAL_MS:.0f} ms |"
    )
    print(f"| step (grasp execution) | {r['step_ms']:.1f} ms | <= {STEP_GOAL_MS:.0f} ms |")
    print(f"| Kinect render (RGB + depth + noise) | {r['render_fps']:.1f} fps | |")
    print(f"| simulation during a grasp | {r['sim_steps_per_s']:,.0f} steps/s | |")
    return r


if __name__ == "__main__":
    main()
