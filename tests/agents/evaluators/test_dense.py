"""The dense grasp network: its shapes, input view and weight file."""

import numpy as np
import pytest
import torch

from agents.evaluators.dense import (
    ANGLE_BINS,
    FORMAT,
    INPUT_METRES,
    INPUT_SIZE,
    SIZE_STEP,
    DenseFileError,
    DenseGraspModel,
    DenseGraspNet,
    InputView,
    bin_angles,
    default_weights_path,
    input_channels,
    load_dense,
    network_input,
    view_of,
)

KINECT = np.array([[525.0, 0, 319.5], [0, 525.0, 239.5], [0, 0, 1]])
TABLE = np.array([0.0, 0.0, -1.0, 0.8])  # z = 0.8 m, the camera side positive


def flat_table(box=None, height=0.05):
    depth = np.full((480, 640), 0.8, np.float32)
    if box is not None:
        x0, y0, x1, y1 = box
        depth[y0 : y1 + 1, x0 : x1 + 1] = 0.8 - height
    return depth


@pytest.mark.parametrize("colour", [False, True])
def test_network_maps_half_the_input_and_is_gg_cnn_sized(colour):
    net = DenseGraspNet(colour).eval()
    assert 60_000 <= sum(p.numel() for p in net.parameters()) <= 200_000
    for side in (INPUT_SIZE, INPUT_SIZE + SIZE_STEP):
        out = net(torch.zeros(2, input_channels(colour), side, side))
        assert out.shape == (2, 2 * ANGLE_BINS, side // 2, side // 2)
    assert DenseGraspNet(colour, angle_bins=6)(torch.zeros(1, input_channels(colour), 32,
                                                          32)).shape == (1, 12, 16, 16)
    with pytest.raises(ValueError, match="angle_bins"):
        DenseGraspNet(colour, angle_bins=1)
    np.testing.assert_allclose(np.degrees(bin_angles(4)), [-67.5, -22.5, 22.5, 67.5])


def test_view_spans_fixed_table_metres_and_grows_to_hold_the_area():
    view = view_of((300, 200, 340, 260), KINECT, 0.8)
    assert view.size == INPUT_SIZE
    assert view.centre == (320.0, 230.0)
    # One input pixel is INPUT_METRES of table: at 0.8 m a Kinect pixel is 0.8 / 525 m.
    assert view.scale == pytest.approx(0.8 / 525 / INPUT_METRES)
    assert view_of((0, 0, 10, 10), KINECT, 1.6).scale == pytest.approx(2 * view.scale)
    wide = view_of((0, 0, 639, 100), KINECT, 0.8)
    assert wide.size % SIZE_STEP == 0 and wide.size >= 640 * wide.scale > INPUT_SIZE
    with pytest.raises(ValueError, match="table distance"):
        view_of((0, 0, 10, 10), KINECT, 0.0)


def test_output_pixels_map_back_to_the_image_points_they_cover():
    view = InputView((300.0, 220.0), 0.5, INPUT_SIZE)
    matrix = view.matrix()
    image = view.output_to_image(np.array([0, 40, 79]), np.array([0, 40, 79]))
    back = image @ matrix[:, :2].T + matrix[:, 2]  # to input pixels
    np.testing.assert_allclose(back, [[1, 1], [81, 81], [159, 159]])


def test_input_reads_heights_above_the_table_and_the_reading_mask():
    depth = flat_table((300, 200, 340, 260), height=0.05)
    depth[230, 100] = 0.0  # a hole outside the view does not matter
    depth[228:233, 318:323] = 0.0  # one inside does
    rgb = np.zeros((480, 640, 3), np.uint8)
    rgb[..., 0] = 255
    view = view_of((300, 200, 340, 260), KINECT, 0.8)
    image = network_input(rgb, depth, KINECT, TABLE, view, colour=True)
    assert image.shape == (5, INPUT_SIZE, INPUT_SIZE) and image.dtype == np.float32
    to_input = view.matrix()
    box_x, box_y = to_input @ np.array([330.0, 210.0, 1.0])  # on the box, off the hole
    table_x, table_y = to_input @ np.array([370.0, 230.0, 1.0])
    hole_x, hole_y = to_input @ np.array([320.0, 230.0, 1.0])
    assert image[0, int(box_y), int(box_x)] == pytest.approx(0.5, abs=1e-4)  # 5 cm / 0.1
    assert image[0, int(table_y), int(table_x)] == pytest.approx(0.0, abs=1e-4)
    assert image[1, int(hole_y), int(hole_x)] == 0.0 and image[0, int(hole_y), int(hole_x)] == 0
    assert image[1, int(table_y), int(table_x)] == 1.0
    np.testing.assert_allclose(image[2, int(box_y), int(box_x)], 1.0)  # red: 255 -> 1
    np.testing.assert_allclose(image[3:, int(box_y), int(box_x)], -1.0)
    assert network_input(rgb, depth, KINECT, TABLE, view, colour=False).shape[0] == 2


def test_saved_model_loads_to_the_same_maps(tmp_path):
    net = DenseGraspNet(True, (8, 12, 16), 6, torch.Generator().manual_seed(3))
    model = DenseGraspModel(net, 0.4, {"trained": "here"})
    path = model.save(tmp_path / "dense.pt")
    loaded = DenseGraspModel.load(path)
    x = np.random.default_rng(0).normal(size=(5, 64, 64)).astype(np.float32)
    np.testing.assert_array_equal(loaded.maps(x), model.maps(x))
    assert loaded.threshold == 0.4 and loaded.summary == {"trained": "here"} and loaded.colour
    maps = loaded.maps(x)
    assert maps.shape == (12, 32, 32) and np.all((maps[:6] >= 0) & (maps[:6] <= 1))
    assert loaded.net.angle_bins == 6


def _payload(tmp_path):
    DenseGraspModel(DenseGraspNet(False, (8, 12, 16)), None).save(tmp_path / "good.pt")
    return torch.load(tmp_path / "good.pt", weights_only=True)


@pytest.mark.parametrize("change, message", [
    (lambda p: p.update(format="pyramid-grasp/sae-evaluator"), "format"),
    (lambda p: p.update(format_version=99), "version 99"),
    (lambda p: p.pop("threshold"), "missing keys"),
    (lambda p: p["config"].update(channels=[8, 12, 24]), "do not fit"),
    (lambda p: p["config"].update(colour=True), "do not fit"),
    (lambda p: p["config"].update(channels=[8, 12]), "malformed config"),
    (lambda p: p["config"].update(angle_bins=6), "do not fit"),
    (lambda p: p["state_dict"].update({"heads.weight": torch.zeros(24, 9, 1, 1)}), "do not fit"),
    (lambda p: p["state_dict"]["heads.bias"].fill_(float("nan")), "non-finite"),
    (lambda p: p.update(threshold=1.5), "probability"),
])
def test_bad_weight_files_are_refused_naming_the_file(tmp_path, change, message):
    payload = _payload(tmp_path)
    change(payload)
    path = tmp_path / "bad.pt"
    torch.save(payload, path)
    with pytest.raises(DenseFileError, match=message) as error:
        DenseGraspModel.load(path)
    assert str(path) in str(error.value)


def test_unreadable_weight_files_are_refused(tmp_path):
    with pytest.raises(DenseFileError, match="not found"):
        DenseGraspModel.load(tmp_path / "none.pt")
    (tmp_path / "empty.pt").write_bytes(b"")
    with pytest.raises(DenseFileError, match="empty"):
        DenseGraspModel.load(tmp_path / "empty.pt")
    good = (tmp_path / "cut.pt")
    DenseGraspModel(DenseGraspNet(False)).save(good)
    good.write_bytes(good.read_bytes()[:500])
    with pytest.raises(DenseFileError, match="corrupt or truncated"):
        DenseGraspModel.load(good)
    torch.save([1, 2], tmp_path / "list.pt")
    with pytest.raises(DenseFileError, match="expected a dict"):
        DenseGraspModel.load(tmp_path / "list.pt")
    with pytest.raises(ValueError, match="dense weights must be"):
        load_dense(3)


def test_shipped_weights_load_with_a_calibrated_threshold():
    model = load_dense()
    assert load_dense("default").net.channels == model.net.channels
    assert default_weights_path().name == "dense.pt"
    assert model.threshold is not None and 0 < model.threshold < 1
    assert model.summary["held_out_scenes"]["roc_auc"] > 0.6
    assert torch.load(default_weights_path(), weights_only=True)["format"] == FORMAT
