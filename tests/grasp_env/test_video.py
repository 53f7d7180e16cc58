"""grasp_env.video: clips that show the grasp's motion, in H.264."""

import numpy as np
import pytest

from grasp_env.env import PyramidGraspEnv
from grasp_env.video import RecordGraspVideo, write_video

imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg", reason="the video extra")


def _probe(path):
    reader = imageio_ffmpeg.read_frames(str(path))
    meta = reader.__next__()
    frames = sum(1 for _ in reader)
    return meta, frames


@pytest.mark.slow
def test_a_clip_holds_every_frame_of_the_grasp_at_the_render_fps(tmp_path):
    env = RecordGraspVideo(PyramidGraspEnv(object="cosmetic", render_mode="rgb_array_list"),
                           tmp_path)
    env.reset(seed=0)
    _, _, terminated, _, info = env.step(env.unwrapped.reference_rectangles()[0])
    env.close()
    assert terminated and len(env.written) == 1
    meta, frames = _probe(env.written[0])
    fps = PyramidGraspEnv.metadata["render_fps"]
    # One frame after reset, then one per 1/fps of simulated motion (RecordVideo: 2 in all).
    expected = 1 + info["timing"]["motion_seconds"] * fps
    assert abs(frames - expected) <= 2 and frames > 50
    assert meta["fps"] == pytest.approx(fps) and meta["codec"].startswith("h264")


def test_write_video_refuses_mismatched_frames_and_needs_the_rgb_list_mode(tmp_path):
    with pytest.raises(ValueError, match="no frames"):
        write_video([], tmp_path / "a.mp4")
    frames = [np.zeros((48, 64, 3), np.uint8), np.zeros((40, 64, 3), np.uint8)]
    with pytest.raises(ValueError, match="frame 1"):
        write_video(frames, tmp_path / "a.mp4")
    with pytest.raises(ValueError, match="rgb_array_list"):
        RecordGraspVideo(PyramidGraspEnv(object="cosmetic", render_mode="rgb_array"), tmp_path)


def test_odd_sized_frames_are_written(tmp_path):
    frames = [np.full((47, 63, 3), i * 10, np.uint8) for i in range(5)]
    meta, count = _probe(write_video(frames, tmp_path / "odd.mp4", fps=10))
    assert count == 5 and meta["fps"] == pytest.approx(10)
