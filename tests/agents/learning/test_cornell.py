"""Tests for reading and writing the Cornell grasping dataset layout."""

import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest

from agents.learning.cornell import (
    CornellFileError,
    cornell_indices,
    cornell_paths,
    iter_cornell,
    pack_rgb,
    read_cornell_scene,
    read_point_cloud,
    unpack_rgb,
    write_cornell_scene,
)
from grasp_env.geometry.camera import deproject, intrinsics_matrix
from grasp_env.geometry.rectangles import wrap_angle

FIXTURES = Path(__file__).parent / "fixtures" / "cornell"
SCENE_DIR = FIXTURES / "01"
KINECT = intrinsics_matrix(525.0, 525.0, 319.5, 239.5)


def read_fixture(**kwargs):
    with pytest.warns(UserWarning, match="pcd0100cpos.txt: skipped rectangles \\[1\\]"):
        return read_cornell_scene(SCENE_DIR, 100, **kwargs)


def assert_same_rectangles(actual, expected, atol=1e-3):
    actual, expected = np.asarray(actual), np.asarray(expected)
    assert actual.shape == expected.shape
    np.testing.assert_allclose(actual[:, [0, 1, 3, 4]], expected[:, [0, 1, 3, 4]], atol=atol)
    np.testing.assert_allclose(wrap_angle(actual[:, 2] - expected[:, 2]), 0.0, atol=atol)


def test_fixture_image_is_parsed_in_rgb_order():
    scene = read_fixture()
    assert scene.rgb.shape == (480, 640, 3) and scene.rgb.dtype == np.uint8
    np.testing.assert_array_equal(scene.rgb[100, 100], [200, 30, 40])
    np.testing.assert_array_equal(scene.rgb[100, 500], [10, 220, 90])
    np.testing.assert_array_equal(scene.rgb[5, 5], [255, 255, 0])
    assert scene.name == "pcd0100" and scene.index == 100


def test_fixture_depth_from_index_column():
    scene = read_fixture()
    assert scene.depth.shape == (480, 640) and scene.depth.dtype == np.float32
    # index 25547 -> row 39, col 587; z = -119.4176 mm in Cornell's robot-base frame.
    assert scene.depth[39, 587] == pytest.approx(-0.1194176)
    assert scene.depth[39, 590] == pytest.approx(-0.1172799)
    assert scene.depth[0, 0] == pytest.approx(1.0)
    assert scene.depth[479, 639] == pytest.approx(0.7505)
    assert np.count_nonzero(scene.depth) == 6


def test_fixture_depth_as_range():
    scene = read_fixture(depth_from="range")
    expected = np.linalg.norm([1924.064, -647.111, -119.4176]) / 1000.0
    assert scene.depth[39, 587] == pytest.approx(expected)
    assert scene.depth[479, 639] == pytest.approx(np.linalg.norm([3.0, 4.0, 750.5]) / 1000.0)


def test_fixture_rectangles_skip_nan_and_follow_cornell_corner_order():
    scene = read_fixture()
    assert_same_rectangles(
        scene.positives, [[130.0, 210.0, 0.0, 60.0, 20.0], [295.0, 120.0, -np.pi / 2, 40.0, 10.0]]
    )
    assert_same_rectangles(scene.negatives, [[419.0, 283.0, np.arctan2(40.0, 30.0), 50.0, 10.0]])


def test_nan_points_count_as_no_reading(tmp_path):
    directory = corrupted_copy(
        tmp_path, "pcd0100.txt", "FIELDS x y z rgb index\nDATA ascii\nnan nan nan 0 7\n1 2 3 0 8\n"
    )
    with pytest.warns(UserWarning):
        scene = read_cornell_scene(directory, 100)
    assert scene.depth[0, 7] == 0.0 and scene.depth[0, 8] == pytest.approx(0.003)


def test_raw_point_rows():
    rows = read_point_cloud(SCENE_DIR / "pcd0100.txt")
    assert rows.shape == (6, 5)
    np.testing.assert_allclose(rows[0], [1924.064, -647.111, -119.4176, 0.0, 25547.0])


def random_scene(rng, hole_fraction=0.2):
    rgb = rng.integers(0, 256, size=(480, 640, 3), dtype=np.uint8)
    depth = rng.uniform(0.5, 2.5, size=(480, 640)).astype(np.float32)
    depth[rng.random((480, 640)) < hole_fraction] = 0.0  # holes, as a Kinect has
    positives = np.column_stack(
        [
            rng.uniform(50, 590, 4),
            rng.uniform(50, 430, 4),
            rng.uniform(-np.pi / 2, np.pi / 2, 4),
            rng.uniform(10, 80, 4),
            rng.uniform(5, 30, 4),
        ]
    )
    negatives = positives[:2] + [5.0, -3.0, 0.4, 2.0, 1.0]
    return rgb, depth, positives, negatives


def test_write_then_read_round_trip(tmp_path):
    rgb, depth, positives, negatives = random_scene(np.random.default_rng(3))
    paths = write_cornell_scene(tmp_path / "out", 42, rgb, depth, KINECT, positives, negatives)
    assert paths == cornell_paths(tmp_path / "out", 42)
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == [
        "pcd0042.txt",
        "pcd0042cneg.txt",
        "pcd0042cpos.txt",
        "pcd0042r.png",
    ]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        scene = read_cornell_scene(tmp_path / "out", 42)
    np.testing.assert_array_equal(scene.rgb, rgb)
    assert np.array_equal(scene.depth == 0, depth == 0)
    np.testing.assert_allclose(scene.depth, depth, atol=1e-6)  # 7 significant digits in mm
    assert_same_rectangles(scene.positives, positives)
    assert_same_rectangles(scene.negatives, negatives)


def test_written_cloud_is_in_the_camera_frame_with_packed_colour(tmp_path):
    rgb, depth, positives, _ = random_scene(np.random.default_rng(4), hole_fraction=0.8)
    paths = write_cornell_scene(tmp_path, 7, rgb, depth, KINECT, positives, np.zeros((0, 5)))
    rows = read_point_cloud(paths.point_cloud)
    assert len(rows) == np.count_nonzero(depth)
    index = rows[:, 4].astype(int)
    r, c = index // 640, index % 640
    expected_mm = deproject(np.stack([c, r], axis=-1), depth[r, c], KINECT) * 1000.0
    np.testing.assert_allclose(rows[:, :3], expected_mm, rtol=1e-6, atol=1e-3)
    np.testing.assert_array_equal(unpack_rgb(rows[:, 3]), rgb[r, c])
    assert paths.negatives.read_text() == ""
    assert not list(tmp_path.glob("*.tmp"))


def test_pack_rgb_matches_pcl_example():
    # PCL's PCD example prints 4.2108e+06 for grey 0x404040.
    assert pack_rgb(np.array([64, 64, 64], dtype=np.uint8)) == 0x404040 == 4210752
    np.testing.assert_array_equal(unpack_rgb(0xFF0180), [255, 1, 128])


def test_iter_cornell_finds_scenes_in_subfolders(tmp_path):
    shutil.copytree(FIXTURES, tmp_path / "cornell")
    rgb, depth, positives, negatives = random_scene(np.random.default_rng(5), hole_fraction=0.95)
    write_cornell_scene(tmp_path / "cornell" / "02", 250, rgb, depth, KINECT, positives, negatives)
    found = cornell_indices(tmp_path / "cornell")
    assert [index for _, index in found] == [100, 250]
    with pytest.warns(UserWarning, match="NaN"):
        scenes = list(iter_cornell(tmp_path / "cornell"))
    assert [s.name for s in scenes] == ["pcd0100", "pcd0250"]
    assert len(scenes[0].positives) == 2


def corrupted_copy(tmp_path, filename, text):
    target = tmp_path / "scene"
    shutil.copytree(SCENE_DIR, target)
    (target / filename).write_text(text)
    return target


@pytest.mark.parametrize(
    ("filename", "text", "message"),
    [
        ("pcd0100.txt", "1 2 3 0 5\n", "no DATA line"),
        ("pcd0100.txt", "FIELDS x y z\nDATA ascii\n1 2 3\n", "FIELDS"),
        ("pcd0100.txt", "FIELDS x y z rgb index\nDATA binary\n", "ascii"),
        ("pcd0100.txt", "FIELDS x y z rgb index\nDATA ascii\n1 2 abc 0 5\n", "bad point data"),
        ("pcd0100.txt", "FIELDS x y z rgb index\nDATA ascii\n1 2 3 0\n", "4 values"),
        ("pcd0100.txt", "FIELDS x y z rgb index\nDATA ascii\n1 2 3 0 5\n1 2 3 0\n", "bad point"),
        ("pcd0100.txt", "FIELDS x y z rgb index\nPOINTS 2\nDATA ascii\n1 2 3 0 5\n", "POINTS"),
        ("pcd0100.txt", "FIELDS x y z rgb index\nDATA ascii\n1 2 3 0 307200\n", "not a pixel"),
        ("pcd0100.txt", "FIELDS x y z rgb index\nDATA ascii\n1 2 3 0 4.5\n", "not a pixel"),
        ("pcd0100.txt", "FIELDS x y z rgb index\nDATA ascii\n1 2 3 0 nan\n", "not a pixel"),
        ("pcd0100cpos.txt", "1 2\n3 4\n5 6\n", "groups of 4"),
        ("pcd0100cneg.txt", "1 2\n3 4 5\n5 6\n7 8\n", "bad corner line"),
        ("pcd0100cneg.txt", "1 2\n3 x\n5 6\n7 8\n", "bad corner line"),
        ("pcd0100r.png", "not a png", "not a readable image"),
    ],
)
def test_garbled_files_raise_naming_the_file(tmp_path, filename, text, message):
    directory = corrupted_copy(tmp_path, filename, text)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(CornellFileError, match=message) as error:
            read_cornell_scene(directory, 100)
    assert error.value.path.name == filename
    assert filename in str(error.value)


@pytest.mark.parametrize(
    "filename", ["pcd0100r.png", "pcd0100.txt", "pcd0100cpos.txt", "pcd0100cneg.txt"]
)
def test_missing_files_raise_naming_the_file(tmp_path, filename):
    directory = tmp_path / "scene"
    shutil.copytree(SCENE_DIR, directory)
    (directory / filename).unlink()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(CornellFileError, match="missing") as error:
            read_cornell_scene(directory, 100)
    assert isinstance(error.value, ValueError)
    assert error.value.path.name == filename


def test_bad_write_arguments_raise(tmp_path):
    rgb, depth, positives, negatives = random_scene(np.random.default_rng(6))
    good = dict(rgb=rgb, depth=depth, intrinsics=KINECT, positives=positives, negatives=negatives)
    bad_cases = [
        dict(rgb=rgb.astype(np.float32)),
        dict(depth=depth[:-1]),
        dict(depth=-depth),
        dict(intrinsics=np.eye(2)),
        dict(positives=positives[:, :4]),
        dict(negatives=np.array([[1.0, 2.0, 0.0, 0.0, 5.0]])),
    ]
    for case in bad_cases:
        with pytest.raises(ValueError):
            write_cornell_scene(tmp_path, 1, **{**good, **case})
    for index in (-1, 10000, 1.5):
        with pytest.raises(ValueError, match="index"):
            write_cornell_scene(tmp_path, index, **good)
    assert not list(tmp_path.iterdir())  # nothing written on bad input
    with pytest.raises(CornellFileError, match="not a directory"):
        cornell_indices(tmp_path / "absent")
    with pytest.raises(ValueError, match="depth_from"):
        read_cornell_scene(SCENE_DIR, 100, depth_from="x")


def test_the_docs_range_conversion_is_what_a_range_reader_of_the_export_sees(tmp_path):
    """docs/evaluators.md gives the planar-to-range conversion for a Cornell-trained network
    (GG-CNN's depth generator makes range images from the clouds); it must be exact."""
    import re

    from tests.agents.search.synthetic import KINECT, table_depth

    docs = (Path(__file__).resolve().parents[3] / "docs" / "evaluators.md").read_text()
    snippet = re.search(r"planar.*?```\n(.*?)```", docs, re.DOTALL).group(1)
    depth = table_depth(0.8, (0.3, 0.2))
    depth[::7, ::5] = 0.0  # no reading there
    write_cornell_scene(tmp_path, 3, np.zeros((*depth.shape, 3), np.uint8), depth, KINECT,
                        np.zeros((0, 5)), np.zeros((0, 5)))
    namespace = {"np": np, "depth": depth.astype(np.float64), "K": KINECT.astype(np.float64)}
    exec(snippet, namespace)
    ranged = read_cornell_scene(tmp_path, 3, depth_from="range").depth
    np.testing.assert_allclose(namespace["distance"], ranged, atol=2e-4)  # 7 digits of mm
    assert np.abs(namespace["distance"] - depth).max() > 0.1  # planar is not range
