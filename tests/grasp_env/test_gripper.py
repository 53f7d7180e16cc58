"""grasp_env.gripper: the gripper's sizes come from its MJCF, and the grasp-height rule."""

import xml.etree.ElementTree as ET

import pytest

from grasp_env.gripper import GRASP_DEPTH, gripper_geometry
from grasp_env.paths import asset_path


def test_sizes_are_the_mjcf_values():
    root = ET.parse(asset_path("gripper.xml")).getroot()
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
