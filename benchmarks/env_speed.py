"""How fast are PyramidGrasp-v0 and PyramidGraspClutter-v0? Medians, printed as tables.

    python -m benchmarks.env_speed [--object flashlight] [--repeats 20] [--clutter-repeats 10]
                                   [--randomize none] [--robots gantry panda]

Figures, one column per robot, measured one robot after the other in one run: reset
(scene reset + settle + RGB-D render + Kinect noise) ms and where it goes (the settling,
the frame: render and noise, the rest: restoring the keyframe, recording the state),
step (one full grasp execution) ms, Kinect render fps (RGB + depth) and simulation steps
per second during grasp execution. Goals on 2 cores, for every robot: reset <= 150 ms,
step <= 250 ms, the Kinect frame (with the objects' textures) >= 12 fps; an arm's inverse
kinematics <= 5 ms a pose (the reference grasps' TCP poses, solved from the arm's seed).
In clutter (5-object catalogue piles and packed tables, the first robot): reset (drop one
by one, settle, render) <= 1 s, one grasp attempt with the settling after it and the next
frame <= 0.5 s.
"""

import statistics
import time
from dataclasses import dataclass

from grasp_env.cli import parse
from grasp_env.env import PyramidGraspEnv

RESET_GOAL_MS, STEP_GOAL_MS = 150.0, 250.0
KINECT_GOAL_FPS = 12.0
CLUTTER_RESET_GOAL_MS, CLUTTER_STEP_GOAL_MS = 1000.0, 500.0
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
    robots: tuple[str, ...] = ("gantry", "panda")
    """The robots that grasp (grasp_env.robots), measured side by side."""

    def check(self) -> None:
        if not self.robots:
            raise ValueError("--robots needs at least one robot")
        if self.repeats < 1:
            raise ValueError(f"--repeats must be >= 1, got {self.repeats}")
        if self.clutter_repeats < 0:
            raise ValueError(f"--clutter-repeats must be >= 0, got {self.clutter_repeats}")


def measure(object_name: str, repeats: int, randomize: str = "none",
            robot: str = "gantry") -> dict:
    env = PyramidGraspEnv(object=object_name, randomize=randomize, robot=robot)
    env.reset(seed=0)  # compiles the scene and creates the renderers: not timed
    resets, settles, renders, steps, sim_rates, poses = [], [], [], [], [], []
    for seed in range(1, repeats + 1):
        t0 = time.perf_counter()
        _, info = env.reset(seed=seed)
        resets.append(time.perf_counter() - t0)
        settles.append(info["timing"]["settle_s"])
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
        "settle_ms": 1000 * statistics.median(settles),
        "frame_ms": 1000 * statistics.median(renders),
        "other_ms": 1000 * statistics.median(r - s - f for r, s, f in zip(resets, settles, renders,
                                                                         strict=True)),
        "step_ms": 1000 * statistics.median(steps),
        "render_fps": 1.0 / statistics.median(renders),
        "sim_steps_per_s": statistics.median(sim_rates) if sim_rates else float("nan"),
    }
    result["ik_ms"] = result["plan_ms"] = float("nan")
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
    per_robot = {robot: measure(args.object, args.repeats, args.randomize, robot)
                 for robot in args.robots}
    print(f"PyramidGrasp-v0 speed, object={args.object}, randomize={args.randomize}, "
          f"median of {args.repeats}, the robots one after the other")
    print(f"| figure | {' | '.join(args.robots)} | goal |")
    print(f"|---|{'---|' * len(args.robots)}---|")
    rows = (
        ("reset (settle + RGB-D + noise)", "reset_ms", "{:.1f} ms", f"<= {RESET_GOAL_MS:.0f} ms"),
        ("- settle (keyframe, spawn, physics)", "settle_ms", "{:.1f} ms", ""),
        ("- frame (RGB-D render + noise)", "frame_ms", "{:.1f} ms", ""),
        ("- the rest (state, copies)", "other_ms", "{:.1f} ms", ""),
        ("step (grasp execution)", "step_ms", "{:.1f} ms", f"<= {STEP_GOAL_MS:.0f} ms"),
        ("inverse kinematics (one pose)", "ik_ms", "{:.2f} ms", f"<= {IK_GOAL_MS:.0f} ms"),
        ("grasp plan (approach, descent, lift: 10 poses)", "plan_ms", "{:.2f} ms", ""),
        ("Kinect render (RGB + depth + noise)", "render_fps", "{:.1f} fps",
         f">= {KINECT_GOAL_FPS:.0f} fps"),
        ("simulation during a grasp", "sim_steps_per_s", "{:,.0f} steps/s", ""),
    )
    for label, key, fmt, goal in rows:
        values = [per_robot[robot][key] for robot in args.robots]
        if all(value != value for value in values):  # NaN for every robot: not an arm's run
            continue
        cells = " | ".join("-" if value != value else fmt.format(value) for value in values)
        print(f"| {label} | {cells} | {goal} |")
    r = {**per_robot[args.robots[0]], "robots": per_robot}
    if args.clutter_repeats:
        print(f"\nPyramidGraspClutter-v0, 5 catalogue objects, robot={args.robots[0]}, median "
              f"of {args.clutter_repeats} rounds (the reference oracle's attempts)")
        print("| layout | reset | goal | attempt + settle + next frame | goal |")
        print("|---|---|---|---|---|")
        for layout in ("pile", "packed"):
            c = measure_clutter(layout, args.clutter_repeats, args.robots[0])
            r[layout] = c
            print(f"| {layout} | {c['reset_ms']:.0f} ms | <= {CLUTTER_RESET_GOAL_MS:.0f} ms | "
                  f"{c['step_ms']:.0f} ms ({c['attempts']} attempts) | "
                  f"<= {CLUTTER_STEP_GOAL_MS:.0f} ms |")
    return r


if __name__ == "__main__":
    main()
