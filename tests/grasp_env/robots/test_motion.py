"""grasp_env.robots.motion: every simulated duration is bounded before any step runs."""

import numpy as np
import pytest

from grasp_env.geometry.grasp_pose import GraspPose
from grasp_env.objects import load_object
from grasp_env.robots import gantry, make_robot
from grasp_env.robots import motion as execution
from grasp_env.robots.motion import MAX_PHASE_SECONDS, check_duration
from grasp_env.scene import build_scene
from grasp_env.tasks.clutter import MAX_SETTLE_S, settle


@pytest.mark.parametrize("seconds", [-0.1, float("nan"), float("inf"), 1e6, "1", True])
def test_durations_beyond_the_bound_or_not_numbers_are_refused(seconds):
    with pytest.raises(ValueError, match="hold"):
        check_duration("hold", seconds, 10.0)


def test_a_duration_within_the_bound_passes():
    assert check_duration("hold", 10, 10.0) == 10.0 and check_duration("x", 0, 1.0) == 0.0


def test_an_endless_phase_is_refused_before_it_simulates(monkeypatch):
    import mujoco

    scene = build_scene([load_object("comb")], robot=make_robot("gantry"))
    data = mujoco.MjData(scene.model)
    mujoco.mj_resetDataKeyframe(scene.model, data, scene.home_key)
    motion = make_robot("gantry").motion(scene)
    monkeypatch.setattr(gantry, "HOLD", (0.0, 1e6))  # a 1e6 s hold: hours of C stepping
    monkeypatch.setattr(gantry, "CLOSE", (0.1, 1e6))
    bound = f"a phase's hold must be in \\[0, {MAX_PHASE_SECONDS:g}\\]"
    with pytest.raises(ValueError, match=bound):
        motion.run(data, GraspPose(np.array([0.0, 0.0, scene.table_z]), 0.0, 0.03),
                   np.array([scene.table_z]))
    assert data.time < 5.0  # refused at the close, after the approach and descent
    with pytest.raises(ValueError, match="max_seconds"):
        settle(scene, data, [0], max_seconds=10 * MAX_SETTLE_S)
    assert execution.MAX_PHASE_SECONDS >= 10 * max(execution.HOLD)


def test_parked_objects_sleep_through_the_datasets_trials_and_change_no_outcome(monkeypatch):
    # Parked clutter objects float on an applied force, which keeps MuJoCo from letting them
    # sleep; under sleep_at_rest gravity compensation holds them for the steps instead, so
    # they sleep: the same outcomes as when they stayed awake, their float put back after.
    from grasp_env.clutter_env import PyramidGraspClutterEnv

    env = PyramidGraspClutterEnv(layout="packed", n_objects=2, objects="paper")
    env.reset(seed=3)
    slot = env._slot
    scene, data, model = slot.scene, slot.data, slot.scene.model
    parked = [i for i in range(len(scene.objects)) if scene.is_parked(data, i)]
    assert parked and model.ngravcomp
    trees = model.body_treeid[[scene.objects[i].body for i in parked]]
    forces, gravcomp = data.xfrc_applied.copy(), model.body_gravcomp.copy()
    rectangles = env.reference_rectangles(with_owners=False)[:2]

    def attempts():
        with execution.sleep_at_rest(0.01):
            infos = [env.execute_rectangle(r) for r in rectangles]
        return [(i["success"], i["failure"], i["lift_height"], i["grasped_object"])
                for i in infos]

    asleep = attempts()
    assert np.all(data.tree_asleep[trees] >= 0)  # they slept (and stay so until a restore)
    np.testing.assert_array_equal(data.xfrc_applied, forces)
    np.testing.assert_array_equal(model.body_gravcomp, gravcomp)
    assert all(scene.is_parked(data, i) for i in parked)
    monkeypatch.setattr(execution.PhaseRunner, "_parked", lambda self, data: np.zeros(0, int))
    awake = attempts()
    assert np.all(data.tree_asleep[trees] < 0)  # the applied force kept them awake
    assert asleep == awake


def test_a_parked_object_with_child_bodies_stays_put_while_its_tree_sleeps():
    # Gravity compensation is per body: a parked object of two bodies (a handle welded
    # under its root, no joint between) floats only if both get it.
    import mujoco

    model = mujoco.MjModel.from_xml_string("""
    <mujoco><option timestep="0.002"/><worldbody>
      <body name="anchor" gravcomp="1" pos="5 5 1"><joint type="slide" axis="0 0 1"/>
        <geom type="sphere" size="0.01" mass="0.1"/></body>
      <body name="object" pos="0 0 2"><freejoint/>
        <geom type="box" size="0.02 0.02 0.02" mass="0.2"/>
        <body name="handle" pos="0 0 0.05"><geom type="capsule" size="0.005 0.03" mass="0.3"/>
        </body></body>
    </worldbody></mujoco>""")
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    root = model.body("object").id
    data.xfrc_applied[root, :3] = model.body_subtreemass[root] * -model.opt.gravity
    gravcomp = model.body_gravcomp.copy()
    with execution._sleeping(model, data, 0.01, np.array([root])):
        mujoco.mj_step(model, data, nstep=250)  # half a second
    assert abs(data.xpos[root, 2] - 2.0) < 1e-6  # held: nothing fell
    np.testing.assert_array_equal(model.body_gravcomp, gravcomp)  # put back
    assert data.xfrc_applied[root, 2] > 0
