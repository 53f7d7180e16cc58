"""How fast are PyramidGrasp-v0 and PyramidGraspClutter-v0? Medians, printed as tables.

    python -m benchmarks.env_speed [--object flashlight] [--repeats 20] [--clutter-repeats 10]
                                   [--randomize none] [--robot gantry]

Figures: reset (scene reset + settle + RGB-D render + Kinect noise) ms, step (one full
grasp execution) ms, Kinect render fps (RGB + depth) and simulation steps per second
during grasp execution. Goals on 2 cores: reset <= 150 ms, step <= 250 ms, the Kinect
frame (with the objects' textures) >= 12 fps. In clutter
(5-object catalogue piles and packed tables): reset (drop one by one, settle, render)
<= 1 s, one grasp attempt with the settling after it and the next frame <= 0.5 s.
With ``--robot panda`` (the arm's moves take longer): step <= 0.5 s, and its inverse
kinematics <= 5 ms a pose (the reference grasps' TCP poses, solved from the arm's seed).
"""

import statistics
import time
from dataclasses import dataclass

from grasp_env.cli import parse
from grasp_env.env import PyramidGraspEnv

RESET_GOAL_MS, STEP_GOAL_MS = 150.0, 250.0
KINECT_GOAL_FPS = 12.0
CLUTTER_RESET_GOAL_MS, CLUTTER_STEP_GOAL_MS = 1000.0, 500.0
ARM_STEP_GOAL_MS = {"panda": 500.0}  # robots whose step goal is not STEP_GOAL_MS
IK_GOAL_MS = 5.0


@dataclass
class Config:
    """How fast is PyramidGrasp-v0 (python -m benchmarks.env_speed)?"""

    object: str = "flashlight"
    """Object name or mesh path."""
    repeats: int = 20
    """Timed episodes (the medians are over these)."""
    clutter_repeats: int = 10
    """Timed clutter rounds per layout (0: skip clutter)."""
    randomize: str = "none"
    """The single-object env's randomization preset (grasp_env.randomization)."""
    robot: str = "gantry"
    """The robot that grasps (grasp_env.robots): gantry or panda."""

    def check(self) -> None:
        if self.repeats < 1:
            raise ValueError(f"--repeats must be >= 1, got {self.repeats}")
        if self.clutter_repeats < 0:
            raise ValueError(f"--clutter-repeats must be >= 0, got {self.clutter_repeats}")


def measure(object_name: str, repeats: int, randomize: str = "none",
            robot: str = "gantry") -> dict:
    env = PyramidGraspEnv(object=object_name, randomize=randomize, robot=robot)
    env.reset(seed=0)  # compiles the scene and creates the renderers: not timed
    resets, steps, renders, sim_rates, poses = [], [], [], [], []
    for seed in range(1, repeats + 1):
        t0 = time.perf_counter()
        _, info = env.reset(seed=seed)
        resets.append(time.perf_counter() - t0)
        renders.append(info["timing"]["render_s"])
        rect = env.reference_rectangles()[0]
        t0 = time.perf_counter()
        _, _, _, _, info = env.step(rect)
        steps.append(time.perf_counter() - t0)
        poses.append(info["grasp_pose"])
        timing = info["timing"]
        if timing["sim_steps"]:
            sim_rates.append(timing["sim_steps"] / timing["execute_s"])
    env.close()
    result = {
        "reset_ms": 1000 * statistics.median(resets),
        "step_ms": 1000 * statistics.median(steps),
        "render_fps": 1.0 / statistics.median(renders),
        "sim_steps_per_s": statistics.median(sim_rates) if sim_rates else float("nan"),
    }
    if robot == "panda":
        result.update(measure_panda_ik(poses))
    return result


def measure_panda_ik(poses) -> dict:
    """Median time of one inverse-kinematics solve (the grasp's TCP pose from the arm's
    seed) and of a whole grasp plan (approach, descent and lift: 10 poses) over ``poses``
    (the step infos' ``grasp_pose``)."""
    from grasp_env.paths import asset_path
    from grasp_env.robots import make_robot
    from grasp_env.robots.panda import PandaKinematics, plan_grasp, table_edge

    robot = make_robot("panda")
    kinematics = PandaKinematics(robot.mjcf)
    _, table_z = table_edge(str(asset_path("scene.xml")))
    solves, plans = [], []
    for pose in poses:
        if pose is None:
            continue
        position = pose["position"]
        tcp = [position[0], position[1], float(robot.hand.grasp_height(position[2], table_z))]
        t0 = time.perf_counter()
        kinematics.solve(tcp, pose["yaw"])
        solves.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        plan_grasp(kinematics, tcp, pose["yaw"])
        plans.append(time.perf_counter() - t0)
    nan = float("nan")
    return {"ik_ms": 1000 * statistics.median(solves) if solves else nan,
            "plan_ms": 1000 * statistics.median(plans) if plans else nan}


def measure_clutter(layout: str, repeats: int, robot: str = "gantry") -> dict:
    """Reset and attempt times of 5-object catalogue rounds, the attempts the reference
    oracle's (the best reference rectangle each step, a whole round per seed)."""
    from grasp_env.clutter_env import PyramidGraspClutterEnv

    env = PyramidGraspClutterEnv(layout=layout, n_objects=5, objects="catalogue", robot=robot)
    env.reset(seed=0)  # compiles the scene and creates the renderers: not timed
    resets, attempts = [], []
    for seed in range(1, repeats + 1):
        t0 = time.perf_counter()
        env.reset(seed=seed)
        resets.append(time.perf_counter() - t0)
        done = False
        while not done:
            rects, _ = env.reference_rectangles()
            if not len(rects):
                break
            t0 = time.perf_counter()
            _, _, terminated, truncated, _ = env.step(rects[0])
            attempts.append(time.perf_counter() - t0)
            done = terminated or truncated
    env.close()
    return {"reset_ms": 1000 * statistics.median(resets),
            "step_ms": 1000 * statistics.median(attempts) if attempts else float("nan"),
            "attempts": len(attempts)}


def main(argv=None):
    args = parse(Config, argv)
    r = measure(args.object, args.repeats, args.randomize, args.robot)
    step_goal = ARM_STEP_GOAL_MS.get(args.robot, STEP_GOAL_MS)
    print(f"PyramidGrasp-v0 speed, object={args.object}, randomize={args.randomize}, "
          f"robot={args.robot}, median of {args.repeats}")
    print("| figure | value | goal |")
    print("|---|---|---|")
    print(
        f"| reset (settle + RGB-D + noise) | {r['reset_ms']:.1f} ms | <= {RESET_GOAL_MS:.0f} ms |"
    )
    print(f"| step (grasp execution) | {r['step_ms']:.1f} ms | <= {step_goal:.0f} ms |")
    if "ik_ms" in r:
        print(f"| inverse kinematics (one pose) | {r['ik_ms']:.2f} ms | <= {IK_GOAL_MS:.0f} ms |")
        print(f"| grasp plan (approach, descent, lift: 10 poses) | {r['plan_ms']:.2f} ms | |")
    print(f"| Kinect render (RGB + depth + noise) | {r['render_fps']:.1f} fps | "
          f">= {KINECT_GOAL_FPS:.0f} fps |")
    print(f"| simulation during a grasp | {r['sim_steps_per_s']:,.0f} steps/s | |")
    if args.clutter_repeats:
        print(f"\nPyramidGraspClutter-v0, 5 catalogue objects, median of {args.clutter_repeats} "
              "rounds (the reference oracle's attempts)")
        print("| layout | reset | goal | attempt + settle + next frame | goal |")
        print("|---|---|---|---|---|")
        for layout in ("pile", "packed"):
            c = measure_clutter(layout, args.clutter_repeats, args.robot)
            r[layout] = c
            print(f"| {layout} | {c['reset_ms']:.0f} ms | <= {CLUTTER_RESET_GOAL_MS:.0f} ms | "
                  f"{c['step_ms']:.0f} ms ({c['attempts']} attempts) | "
                  f"<= {CLUTTER_STEP_GOAL_MS:.0f} ms |")
    return r


if __name__ == "__main__":
    main()
