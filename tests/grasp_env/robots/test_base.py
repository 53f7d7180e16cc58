"""grasp_env.robots.base: the hand's grasp rule in one place, and the robot registry."""

import numpy as np
import pytest

from grasp_env.hand import GRASP_DEPTH, OPENING_MARGIN
from grasp_env.robots import (
    DEFAULT_ROBOT,
    HandGeometry,
    Robot,
    available_robots,
    base,
    default_hand,
    make_robot,
    register_robot,
    resolve_robot,
)

HAND = HandGeometry(max_opening=0.1, pad_thickness=0.01, pad_length=0.04, pad_height=0.03,
                    palm_height=0.08, palm_half_size=(0.07, 0.03, 0.012))


def test_the_opening_rule_adds_the_margin_within_the_jaws():
    assert HAND.half_opening(0.04) == pytest.approx((0.04 + OPENING_MARGIN) / 2)
    assert HAND.half_opening(0.2) == pytest.approx(0.05)  # never beyond fully open
    np.testing.assert_allclose(HAND.half_opening([0.0, 0.02]), [0.005, 0.015])


def test_the_grasp_height_rule_goes_below_the_surface_but_not_into_the_table():
    assert HAND.grasp_height(0.10) == pytest.approx(0.10 - GRASP_DEPTH)
    assert HAND.grasp_height(0.01, table_z=0.75) == pytest.approx(0.75 + HAND.pad_floor)
    assert HAND.pad_floor == pytest.approx(0.015 + 0.002)
    deeper = HandGeometry(**{**HAND.__dict__, "grasp_depth": 0.03})
    assert deeper.grasp_height(0.10) == pytest.approx(0.07)


def test_the_footprint_reach_covers_the_open_pads_corner_and_the_palm():
    assert HAND.footprint_reach == pytest.approx(np.hypot(0.07, 0.03))  # the palm's corner
    small_palm = HandGeometry(**{**HAND.__dict__, "palm_half_size": (0.02, 0.01, 0.01)})
    assert small_palm.footprint_reach == pytest.approx(np.hypot(0.06, 0.02))  # a pad's
    wide_palm = HandGeometry(**{**HAND.__dict__, "palm_half_size": (0.2, 0.1, 0.01)})
    assert wide_palm.footprint_reach == pytest.approx(np.hypot(0.2, 0.1))


@pytest.mark.parametrize("change, message", [
    ({"max_opening": 0.0}, "must be > 0"),
    ({"pad_length": -0.01}, "pad_length"),
    ({"pad_height": float("nan")}, "pad_height"),
    ({"palm_half_size": (0.1, 0.1)}, "palm_half_size"),
    ({"grasp_depth": "deep"}, "grasp_depth"),
])
def test_a_malformed_hand_is_refused_naming_the_field(change, message):
    with pytest.raises(ValueError, match=message):
        HandGeometry(**{**HAND.__dict__, **change})


def test_the_default_robot_is_the_gantry_with_its_hand_from_its_mjcf():
    assert DEFAULT_ROBOT == "gantry" and "gantry" in available_robots()
    gantry = make_robot("gantry")
    assert gantry is make_robot("gantry") and resolve_robot("gantry") is gantry
    assert gantry.hand == default_hand() == HAND


class _Named(Robot):
    name = "other"
    hand = HAND

    def home(self):
        return {}, {}

    def motion(self, scene, frame_callback=None, frame_every=20):
        raise RuntimeError("never simulated here")


@pytest.fixture
def registry(monkeypatch):
    """The registry as it is, restored after the test."""
    monkeypatch.setattr(base, "_REGISTRY", dict(base._REGISTRY))
    yield
    make_robot.cache_clear()


def test_registry_refuses_what_is_no_robot(registry):
    with pytest.raises(ValueError, match="robot must be one of"):
        make_robot("no_such_robot")
    with pytest.raises(ValueError, match="without '/'"):
        register_robot("a/b", _Named)
    with pytest.raises(ValueError, match="callable"):
        register_robot("broken", 3)
    register_robot("misnamed", _Named)  # builds a robot named "other"
    with pytest.raises(ValueError, match="named 'misnamed'"):
        make_robot("misnamed")
    with pytest.raises(ValueError, match="robot must be"):
        resolve_robot(3.0)
    assert resolve_robot(_Named()).name == "other"
