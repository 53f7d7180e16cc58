"""grasp_env.objects.grasp_hints: reference grasps clear the object on the way down, best first."""

import mujoco
import numpy as np
import pytest

from grasp_env.gripper import GRASP_DEPTH, gripper_geometry
from grasp_env.objects import list_objects, load_object
from grasp_env.objects.grasp_hints import (
    COLLISION_MARGIN,
    SAFE_CLEARANCE,
    GraspHint,
    derive_grasps,
    evaluate_grasps,
    grasp_clearance,
    jaw_half_opening,
    seen_surface_height,
    surface_points,
)
from grasp_env.robots.motion import PRE_GRASP_CLEARANCE
from tests.grasp_env.cup import CUP


def gripper_columns(hint: GraspHint, pad_z: float):
    """Boxes ``(centre, yaw, half sizes)`` the open pads and the palm sweep from the
    pre-grasp point down to the TCP at ``pad_z`` (what the grasp script does)."""
    gripper = gripper_geometry()
    gripper = gripper_geometry()
    palm_z, palm_half = gripper.palm_height, np.asarray(gripper.palm_half_size)
    half_open = float(jaw_half_opening(hint.opening))
    closing = np.array([np.cos(hint.yaw), np.sin(hint.yaw), 0.0])
    rise = PRE_GRASP_CLEARANCE / 2
    columns = []
    for side in (-1, 1):
        centre = hint.position[:2] + side * (half_open + gripper.pad_thickness / 2) * closing[:2]
        half = [gripper.pad_thickness / 2, gripper.pad_length / 2, gripper.pad_height / 2 + rise]
        columns.append(([*centre, pad_z + rise], hint.yaw, half))
    palm_half = [palm_half[0], palm_half[1], palm_half[2] + rise]
    columns.append(([*hint.position[:2], pad_z + palm_z + rise], hint.yaw, palm_half))
    return columns


def distances(hulls, columns) -> np.ndarray:
    """MuJoCo's distance from each box to the nearest hull (negative: they overlap)."""
    spec = mujoco.MjSpec()
    for i, hull in enumerate(hulls):
        spec.add_mesh(name=f"hull_{i}", uservert=np.asarray(hull).ravel().tolist())
        spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname=f"hull_{i}")
    for centre, yaw, half in columns:
        spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, pos=centre, size=half,
                                quat=[np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    n = len(hulls)
    return np.array([
        min(mujoco.mj_geomDistance(model, data, g, b, 0.1, None) for g in range(n))
        for b in range(n, n + len(columns))
    ])


def objects_and_cup(cup):
    return [load_object(name) for name in list_objects()] + [cup]


@pytest.mark.slow
def test_reference_grasps_never_meet_the_object_on_the_way_down(cup):
    gripper = gripper_geometry()
    for model in objects_and_cup(cup):
        columns = []
        for hint in model.grasps:
            # At the hint's height and where the script's depth rule will put the pads.
            seen = float(gripper.grasp_height(seen_surface_height(model.hulls, hint)))
            for pad_z in (float(hint.position[2]), seen):
                columns += gripper_columns(hint, pad_z)
        if columns:
            gaps = distances(model.hulls, columns)
            assert gaps.min() > 0, f"{model.name}: a reference grasp meets the object"


@pytest.mark.slow
def test_reference_grasps_are_best_first(cup):
    for model in objects_and_cup(cup):
        gaps = np.array([grasp_clearance(model.hulls, hint) for hint in model.grasps])
        assert np.all(gaps >= COLLISION_MARGIN), model.name
        tight = gaps < SAFE_CLEARANCE
        # Safe grasps (their given order) before tight ones (most clearance first).
        assert np.all(np.diff(tight.astype(int)) >= 0), f"{model.name}: {gaps}"
        assert np.all(np.diff(gaps[tight]) <= 0), f"{model.name}: {gaps}"


@pytest.mark.slow
def test_open_cup_is_grasped_across_its_wall_around_the_rim(cup):
    rim_grasps = []
    for hint in cup.grasps:
        radius = np.linalg.norm(hint.position[:2])
        direction = np.arctan2(hint.position[1], hint.position[0])
        radial = abs(np.sin(hint.yaw - direction)) < np.sin(np.deg2rad(20))
        if abs(radius - (CUP["outer"] - CUP["wall"] / 2)) < 0.01 and radial:
            assert hint.opening < 0.025
            assert hint.position[2] == pytest.approx(CUP["height"] - GRASP_DEPTH, abs=1e-3)
            rim_grasps.append(direction)
    assert len(rim_grasps) >= 4, cup.grasps
    assert len(cup.grasps) and rim_grasps[0] == np.arctan2(*cup.grasps[0].position[1::-1])
    # Stations all around the rim, not bunched on one side.
    assert np.abs(np.mean(np.exp(1j * np.array(rim_grasps)))) < 0.5


@pytest.mark.slow
def test_grasp_across_the_whole_cup_is_refused(cup):
    across = GraspHint(np.array([0.0, 0.0, CUP["height"] - GRASP_DEPTH]), 0.0, 0.089)
    # The script sees the cup's inside bottom, puts the pads low and the palm on the rim.
    assert seen_surface_height(cup.hulls, across) < 0.01
    assert grasp_clearance(cup.hulls, across) == 0.0


def block(low, high) -> np.ndarray:
    return np.array([[x, y, z] for x in (low[0], high[0]) for y in (low[1], high[1])
                     for z in (low[2], high[2])], dtype=np.float64)


def test_clearance_counts_the_pads_and_the_palm():
    brick = block([-0.02, -0.03, 0.0], [0.02, 0.03, 0.05])
    (hint,) = evaluate_grasps(surface_points([brick]), (0.0, 0.0), [0.0])
    assert hint.opening == pytest.approx(0.04, abs=1e-6)
    # The rectangle opens 2 cm wider, the script 1 cm more: 1.5 cm on each side.
    assert grasp_clearance([brick], hint) == pytest.approx(0.015, abs=1e-6)
    gripper = gripper_geometry()
    pad_back = 0.02 + 0.015 + gripper.pad_thickness
    low_post = block([pad_back + 0.004, -0.01, 0.0], [pad_back + 0.014, 0.01, 0.08])
    assert grasp_clearance([brick, low_post], hint) == pytest.approx(0.004, abs=1e-6)
    # As tall as the palm's bottom (14 cm long, 8 cm above the TCP): blocked.
    tall_post = block([pad_back + 0.004, -0.01, 0.0], [pad_back + 0.014, 0.01, 0.12])
    assert grasp_clearance([brick, tall_post], hint) == 0.0
    # Ranked out: only the grasps that clear the object are derived.
    assert all(grasp_clearance([brick, tall_post], h) >= COLLISION_MARGIN
               for h in derive_grasps([brick, tall_post]))


@pytest.mark.slow
def test_a_handle_is_grasped_where_the_body_is_too_wide():
    body = block([-0.05, -0.05, 0.0], [0.05, 0.05, 0.08])  # 10 cm across: too wide
    handle = block([0.05, -0.006, 0.03], [0.09, 0.006, 0.07])
    grasps = derive_grasps([body, handle])
    across_handle = [h for h in grasps if h.position[0] > 0.05 and abs(np.cos(h.yaw)) < 1e-6]
    assert across_handle, grasps
    assert across_handle[0].opening == pytest.approx(0.012, abs=0.002)
    assert across_handle[0].position[2] == pytest.approx(0.07 - GRASP_DEPTH, abs=1e-3)
    # A big block's corners are no handles: the pads would close on faces at 45 degrees.
    assert derive_grasps([block([-0.06, -0.06, 0.0], [0.06, 0.06, 0.05])]) == ()
