"""grasp_env.gripper: the gripper's sizes come from its MJCF, and the grasp-height rule."""

import xml.etree.ElementTree as ET

import numpy as np
import pytest

from grasp_env.gripper import GRASP_DEPTH, OPENING_MARGIN, gripper_geometry
from grasp_env.paths import asset_path


def test_sizes_are_the_mjcf_values():
    root = ET.parse(asset_path("robots/gantry/gantry.xml")).getroot()
    pad = root.find(".//default[@class='pad']/geom")
    half = [float(v) for v in pad.get("size").split()]
    finger = root.find(".//default[@class='finger']/joint")
    travel = float(finger.get("range").split()[1])
    g = gripper_geometry()
    assert g.pad_thickness == pytest.approx(2 * half[0])
    assert g.pad_length == pytest.approx(2 * half[1])
    assert g.pad_height == pytest.approx(2 * half[2])
    assert g.max_opening == pytest.approx(2 * travel)
    assert g.jaw_clearance == pytest.approx(travel)


def test_grasp_height_goes_below_the_surface_but_not_under_the_floor():
    g = gripper_geometry()
    assert g.grasp_height(0.85, table_z=0.75) == pytest.approx(0.85 - GRASP_DEPTH)
    low = g.grasp_height(0.752, table_z=0.75)
    assert low == pytest.approx(0.75 + g.pad_floor)
    assert low - g.pad_height / 2 > 0.75  # the pad bottoms stay above the table


def test_the_jaws_open_a_margin_wider_than_asked_but_never_beyond_fully_open():
    g = gripper_geometry()
    assert g.half_opening(0.04) == pytest.approx(0.5 * (0.04 + OPENING_MARGIN))
    assert g.half_opening(1.0) == pytest.approx(g.max_opening / 2)
    np.testing.assert_allclose(g.half_opening([0.0, 1.0]), [OPENING_MARGIN / 2,
                                                            g.max_opening / 2])
