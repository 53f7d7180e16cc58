"""The dense agent: decoding painted maps, the threshold, determinism, registry."""

import numpy as np
import pytest

import agents
from agents.evaluators.dense import INPUT_SIZE, OUTPUT_STRIDE, InputView
from agents.search.dense import DenseAgent, decode_maps
from grasp_env.geometry.rectangles import wrap_angle

from .synthetic import KINECT, observation, table_depth

VIEW = InputView((300.0, 240.0), 0.5, INPUT_SIZE)
SIDE = INPUT_SIZE // OUTPUT_STRIDE


BINS = 12


def painted(peaks, background=0.05):
    """Maps with a Gaussian quality bump in one angle bin at each ``(row, col, quality, bin,
    width)``; the other bins hold the background."""
    maps = np.zeros((2 * BINS, SIDE, SIDE), np.float32)
    maps[:BINS] = background
    maps[BINS:] = 10.0
    rows, cols = np.mgrid[:SIDE, :SIDE]
    for row, col, quality, angle_bin, width in peaks:
        bump = np.exp(-((rows - row) ** 2 + (cols - col) ** 2) / (2 * 2.0**2))
        maps[angle_bin] = np.maximum(maps[angle_bin], quality * bump)
        maps[BINS + angle_bin][bump > 0.01] = width
    return maps


@pytest.mark.parametrize("angle_bin", [0, 3, 6, 11])
def test_a_painted_map_decodes_to_its_rectangle(angle_bin):
    maps = painted([(30, 45, 0.9, angle_bin, 24.0), (60, 12, 0.6, 2, 30.0)])
    rectangles, qualities = decode_maps(maps, VIEW, jaw_height=27.0)
    best = rectangles[0]
    # The output pixel (30, 45) covers input pixels 90-91 x 60-61: its centre, mapped back.
    np.testing.assert_allclose(best[:2], [300 + (91 - 80) / 0.5, 240 + (61 - 80) / 0.5],
                               atol=1e-4)
    # The bin's centre (15 degree bins from -90), mod pi; the neighbours are equal.
    angle = np.radians(-90 + 15 * angle_bin + 7.5)
    assert abs(wrap_angle(best[2] - angle)) < 1e-5
    assert best[3] == pytest.approx(24.0 / 0.5) and best[4] == 27.0
    assert qualities[0] > qualities[1] and len(rectangles) >= 2
    np.testing.assert_allclose(rectangles[1, :2], VIEW.output_to_image(60, 12), atol=1e-4)
    assert abs(wrap_angle(rectangles[1, 2] - np.radians(-90 + 30 + 7.5))) < 1e-5


def test_the_angle_moves_towards_the_better_neighbour_bin_across_the_wrap():
    maps = painted([(40, 40, 0.9, 0, 20.0)])
    maps[BINS - 1, 40, 40] = 0.6  # the bin before bin 0 is the last one (angles span pi)
    maps[1, 40, 40] = 0.3
    rectangles, _ = decode_maps(maps, VIEW, 28.0, smoothing=0.0)
    # Parabola through (-1, 0.6), (0, 0.9), (1, 0.3): its top at -0.1667 bins.
    offset = 0.5 * (0.6 - 0.3) / (0.6 - 1.8 + 0.3)
    expected = np.radians(-90 + 7.5) + offset * np.pi / BINS
    assert abs(wrap_angle(rectangles[0, 2] - expected)) < 1e-5 and offset < 0


def test_peaks_outside_the_bounds_are_left_out_and_sorted_best_first():
    maps = painted([(10, 10, 0.95, 0, 20.0), (40, 40, 0.7, 5, 20.0),
                    (60, 60, 0.8, 7, 20.0)])
    inner = VIEW.output_to_image(np.array([40, 60]), np.array([40, 60]))
    bounds = (int(inner[0, 0]) - 5, int(inner[0, 1]) - 5, int(inner[1, 0]) + 5,
              int(inner[1, 1]) + 5)
    rectangles, qualities = decode_maps(maps, VIEW, 28.0, bounds=bounds, smoothing=0.0)
    np.testing.assert_allclose(rectangles[0, :2], inner[1], atol=1e-4)  # (60, 60): 0.8
    np.testing.assert_allclose(rectangles[1, :2], inner[0], atol=1e-4)
    assert np.all(np.diff(qualities) <= 0)
    assert len(decode_maps(maps, VIEW, 28.0, peaks=1)[0]) == 1


def test_bad_maps_are_refused():
    with pytest.raises(ValueError, match=r"\(2 B, h, w\)"):
        decode_maps(np.zeros((3, 8, 8)), VIEW, 28.0)
    maps = painted([(30, 30, 0.9, 0, 20.0)])
    maps[1, 3, 3] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        decode_maps(maps, VIEW, 28.0)


def test_options_are_checked():
    for bad in ({"threshold": "high"}, {"threshold": True}, {"peaks": 0},
                {"smoothing": -1.0}, {"clearance": "yes"}, {"area": (3, 3, 1, 1)}):
        with pytest.raises(ValueError):
            DenseAgent(**bad)
    assert "dense" in agents.available()
    assert isinstance(agents.make("dense", threshold=0.3), DenseAgent)


def test_calibrated_threshold_needs_one_in_the_weight_file(tmp_path):
    from agents.evaluators.dense import DenseGraspModel, DenseGraspNet

    path = DenseGraspModel(DenseGraspNet(False), None).save(tmp_path / "uncalibrated.pt")
    agent = DenseAgent(weights=path, threshold="calibrated")
    with pytest.raises(ValueError, match="no calibrated threshold"):
        agent.load()


@pytest.fixture(scope="module")
def agent():
    agent = agents.make("dense")
    agent.load()
    return agent


def test_same_observation_same_rectangle(agent):
    obs = observation(box=(280, 210, 320, 290), box_height=0.05)
    first, second = agent.search(obs), agent.search({k: v.copy() for k, v in obs.items()})
    assert first.found
    np.testing.assert_array_equal(first.rectangle, second.rectangle)
    assert first.score == second.score and first.evaluations == second.evaluations
    assert first.evaluations == SIDE * SIDE
    assert 270 <= first.rectangle[0] <= 330 and 200 <= first.rectangle[1] <= 300
    assert first.trace[0].name == "dense" and first.trace[0].candidates == first.evaluations


def test_an_empty_table_is_nothing_graspable_with_the_calibrated_threshold(agent):
    depth = table_depth()
    depth += np.random.default_rng(1).normal(0, 0.0015, depth.shape).astype(np.float32)
    obs = {"rgb": np.full((480, 640, 3), 128, np.uint8), "depth": depth,
           "intrinsics": KINECT.copy()}
    assert not agent.search(obs).found  # nothing above the table: no search at all
    fixed = DenseAgent(threshold="calibrated", area=(200, 140, 440, 340))
    result = fixed.search(obs)
    assert not result.found and np.isnan(result.score)
    assert result.evaluations == SIDE * SIDE  # the network ran and saw nothing above it
    # Without the threshold the same search answers its best peak, whatever it is worth.
    unthresholded = DenseAgent(area=(200, 140, 440, 340), clearance=False).search(obs)
    assert unthresholded.found and unthresholded.score < fixed.model.threshold
