"""grasp_env.tasks.single: the single-object task's spawning, success rule, reward and
references."""

import mujoco
import numpy as np
import pytest

from grasp_env.env import PyramidGraspEnv
from grasp_env.objects import load_object
from grasp_env.objects.grasp_hints import reference_opening
from grasp_env.robots import make_robot
from grasp_env.robots.motion import ExecutionResult
from grasp_env.scene import build_scene
from grasp_env.tasks.base import SUCCESS_LIFT, judge
from grasp_env.tasks.single import SingleObjectTask, reference_rectangles
from tests.grasp_env.cup import cup_cache


@pytest.mark.parametrize("result, success, failure", [
    (ExecutionResult(blocked=True), False, "collision"),
    (ExecutionResult(), False, "missed"),
    (ExecutionResult(grasped_object=0, lift_height=SUCCESS_LIFT, held=True), True, None),
    (ExecutionResult(grasped_object=0, lift_height=SUCCESS_LIFT - 1e-3, held=True), False,
     "slipped"),
    (ExecutionResult(grasped_object=0, lift_height=0.15, held=False), False, "slipped"),
])
def test_success_rule(result, success, failure):
    task = SingleObjectTask(["comb"])
    outcome = judge(result)
    assert (outcome.success, outcome.failure) == (success, failure)
    after = task.after_attempt(None, outcome, {})
    assert (after.reward, after.terminated, after.truncated) == (float(success), True, False)
    assert (after.new_frame, after.info) == (False, {})  # one grasp: the frame stays


def test_spawn_places_the_object_in_its_box_and_is_seeded():
    task = SingleObjectTask(["comb", "cosmetic"], spawn_half_extent=(0.05, 0.02))
    scene = build_scene([load_object("comb")], robot=make_robot("gantry"))
    data = mujoco.MjData(scene.model)
    placed = []
    for _ in range(2):
        rng = np.random.default_rng(3)
        names = task.scene_objects(rng)
        task.spawn(scene, data, rng)
        placed.append((names, data.qpos[scene.objects[0].qpos].copy()))
    assert placed[0][0] == placed[1][0] and placed[0][0][0] in ("comb", "cosmetic")
    np.testing.assert_array_equal(placed[0][1], placed[1][1])
    x, y, z = placed[0][1][:3]
    assert abs(x) <= 0.05 and abs(y) <= 0.02 and z == pytest.approx(scene.table_z + 0.003)
    assert np.linalg.norm(placed[0][1][3:]) == pytest.approx(1.0)


def test_a_task_needs_objects():
    with pytest.raises(ValueError, match="at least one object"):
        SingleObjectTask([])


def test_reference_rectangles_name_their_object():
    models = [load_object("comb"), load_object("flashlight")]
    poses = [(np.array([-0.1, 0.0, 0.75]), np.eye(3)), (np.array([0.1, 0.0, 0.75]), np.eye(3))]
    k = np.array([[525.0, 0, 319.5], [0, 525.0, 239.5], [0, 0, 1]])
    camera = np.eye(4)
    camera[:3, :3] = np.diag([1.0, -1.0, -1.0])  # looking straight down
    camera[:3, 3] = [0.0, 0.0, 1.55]
    rects, owners = reference_rectangles(models, poses, k, camera, (640, 480))
    assert rects.shape == (len(owners), 5) and rects.dtype == np.float32
    assert list(owners) == [0] * len(models[0].grasps) + [1] * len(models[1].grasps)
    assert np.all(rects[owners == 0, 0] < 319.5) and np.all(rects[owners == 1, 0] > 319.5)


@pytest.mark.slow
def test_open_cup_first_reference_grasp_lifts_it(cup, tmp_path_factory, monkeypatch):
    # A cup too wide for the jaws (9 cm), 9 cm tall, 4 mm walls, with a bottom; the env
    # loads its file again from the fixture's decomposition cache: CoACD runs once.
    monkeypatch.setenv("PYRAMID_GRASP_CACHE", cup_cache(tmp_path_factory))
    path = cup.source
    first = cup.grasps[0]
    env = PyramidGraspEnv(object=str(path))
    lifts = 0
    for seed in range(3):
        env.reset(seed=seed)
        rects = env.unwrapped.reference_rectangles()
        assert len(rects) >= 1
        _, reward, _, _, info = env.step(rects[0])
        lifts += reward
        # Projected where the script reads the surface (the rim): it opens as planned.
        assert info["grasp_pose"]["opening"] == pytest.approx(
            reference_opening(first.opening), abs=0.002)
    env.close()
    assert lifts >= 2
