"""Videos of grasps: H.264 files a browser plays, with every frame of the grasp's motion.

``render_mode="rgb_array_list"`` gives the frames of the last grasp, one every
``1 / metadata["render_fps"]`` simulated seconds of the robot's motion. Gymnasium's
``RecordVideo`` keeps one frame per ``step`` (the last of such a list), so a one-step
episode's clip holds two frames and the grasp is not seen; :class:`RecordGraspVideo` keeps
them all. :func:`write_video` writes H.264 (``yuv420p``, the moov atom first) with the
ffmpeg that the ``video`` extra installs (``pip install "pyramid-grasp[video]"``).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from pathlib import Path

import gymnasium as gym
import numpy as np

VIDEO_EXTRA = 'pip install "pyramid-grasp[video]"'


def write_video(frames: Sequence[np.ndarray], path, fps: float = 25) -> Path:
    """Write ``frames`` (``(H, W, 3)`` uint8, all one size) to ``path`` as an H.264 MP4 at
    ``fps`` frames a second; returns the path. Raises ValueError for no or mismatched
    frames, ImportError naming the ``video`` extra where its ffmpeg is missing."""
    frames = list(frames)
    if not frames:
        raise ValueError("write_video: no frames to write")
    shape = np.asarray(frames[0]).shape
    for i, frame in enumerate(frames):
        frame = np.asarray(frame)
        if frame.dtype != np.uint8 or frame.ndim != 3 or frame.shape[2] != 3 \
                or frame.shape != shape:
            raise ValueError(f"write_video: frame {i} is {frame.dtype} {frame.shape}; every "
                             f"frame must be uint8 (H, W, 3) like the first, {shape}")
    if isinstance(fps, bool) or not isinstance(fps, int | float) or not 0 < fps <= 1000:
        raise ValueError(f"write_video: fps must be a number in (0, 1000], got {fps!r}")
    try:
        import imageio_ffmpeg
    except ImportError:
        raise ImportError(f"writing H.264 videos needs the video extra: {VIDEO_EXTRA}") from None
    path = Path(os.fspath(path))
    path.parent.mkdir(parents=True, exist_ok=True)
    height, width = shape[:2]
    # yuv420p halves the chroma: H.264 then needs even sides (pad one pixel where odd).
    writer = imageio_ffmpeg.write_frames(
        str(path), (width, height), fps=float(fps), codec="libx264", pix_fmt_out="yuv420p",
        macro_block_size=2, output_params=["-movflags", "+faststart"],
        ffmpeg_log_level="error")
    writer.send(None)  # start ffmpeg
    try:
        for frame in frames:
            writer.send(np.ascontiguousarray(frame))
    finally:
        writer.close()
    return path


class RecordGraspVideo(gym.Wrapper):
    """Record episodes of a grasp env with every frame of each grasp, as H.264 MP4s.

    Each recorded episode's file is ``<video_folder>/<name_prefix>-episode-<n>.mp4``: the
    frame after ``reset``, then every frame of each ``step``'s motion, at the env's
    ``metadata["render_fps"]`` (real time). The env must render ``"rgb_array_list"``.

    Args:
        env: A ``PyramidGrasp-v0`` or ``PyramidGraspClutter-v0`` env (or one wrapping it).
        video_folder: Where the files go (made if missing).
        episode_trigger: Which episodes (0, 1, ...) to record; default every one.
        name_prefix: The files' name prefix.
    """

    def __init__(self, env: gym.Env, video_folder, episode_trigger: Callable[[int], bool]
                 | None = None, name_prefix: str = "grasp"):
        super().__init__(env)
        if env.render_mode != "rgb_array_list":
            raise ValueError("RecordGraspVideo needs render_mode='rgb_array_list' (every frame "
                             f"of the grasp), got {env.render_mode!r}")
        self.video_folder = Path(os.fspath(video_folder))
        self.episode_trigger = episode_trigger or (lambda episode: True)
        self.name_prefix = str(name_prefix)
        self.fps = float(env.metadata.get("render_fps", 25))
        self.episode_id = -1
        self.frames: list[np.ndarray] = []
        self.recording = False
        self.written: list[Path] = []

    def reset(self, **kwargs):
        self._finish()
        obs, info = self.env.reset(**kwargs)
        self.episode_id += 1
        self.recording = bool(self.episode_trigger(self.episode_id))
        if self.recording:
            self.frames = list(self.env.render())
        return obs, info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        if self.recording:
            self.frames += self.env.render()
            if terminated or truncated:
                self._finish()
        return obs, reward, terminated, truncated, info

    def close(self):
        self._finish()
        super().close()

    def _finish(self) -> None:
        if self.recording and self.frames:
            path = self.video_folder / f"{self.name_prefix}-episode-{self.episode_id}.mp4"
            self.written.append(write_video(self.frames, path, self.fps))
        self.recording, self.frames = False, []
