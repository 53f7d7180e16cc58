"""tools/arm_frames.py: the README's strip of an arm's grasp, from real frames."""

import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tools"))
import arm_frames  # noqa: E402

sys.path.pop(0)


def test_the_strip_takes_the_frames_at_their_moments_in_order():
    frames = [np.full((8, 12, 3), (i, 0, 0), np.uint8) for i in range(11)]
    picture = arm_frames.strip(frames, 0.5)
    assert picture.shape == (4, 6 * len(arm_frames.MOMENTS), 3)
    # BGR: the frame index (its red) is the last channel; 0.4, 0.6 and 1.0 of 10 frames.
    assert [int(picture[0, 6 * k, 2]) for k in range(3)] == [4, 6, 10]


@pytest.mark.slow
def test_the_panda_picture_shows_its_grasp_lifting(tmp_path):
    out = tmp_path / "panda.png"
    assert arm_frames.main(["--out", str(out)]) == 0
    picture = cv2.imread(str(out))
    assert picture.shape == (240, 960, 3)
    frames, info = arm_frames.grasp_frames("panda", "flashlight", 0)
    assert info["success"] and len(frames) > 10
    # The arm moves: the first and last frames shown differ.
    assert np.abs(picture[:, :320].astype(int) - picture[:, 640:].astype(int)).mean() > 1
