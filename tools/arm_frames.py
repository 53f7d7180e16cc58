"""Draw the README's picture of an arm grasping: frames of one grasp from the env's overview
camera (``render_mode="rgb_array_list"``), side by side: above the object, the jaws closing,
the object lifted. The grasp is the scene's first reference rectangle, executed by the env::

    python tools/arm_frames.py [--robot panda] [--object flashlight] [--out docs/panda.png]
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

import cv2
import numpy as np

from grasp_env.cli import parse, shared
from grasp_env.env import PyramidGraspEnv
from grasp_env.util.files import write_atomically

MOMENTS = (0.4, 0.6, 1.0)
"""Where in the grasp's recorded motion each frame is, as a fraction of it (the approach
ends near 0.4, the jaws close near 0.6, the lift ends at 1)."""


@dataclass
class Config:
    """Draw an arm's grasp as a strip of frames (python tools/arm_frames.py)."""

    robot: Annotated[str, shared("robot", "panda")] = "panda"
    object: str = "flashlight"
    """The object grasped."""
    seed: int = 0
    """The scene's seed."""
    scale: float = 0.5
    """Each frame's size against the overview camera's."""
    out: Annotated[Path, shared("out", "docs/panda.png")] = Path("docs/panda.png")  # a PNG


def grasp_frames(robot: str, object_name: str, seed: int) -> tuple[list[np.ndarray], dict]:
    """The overview frames (RGB) of the reference grasp of ``object_name`` and step's info."""
    env = PyramidGraspEnv(object=object_name, robot=robot, render_mode="rgb_array_list")
    try:
        env.reset(seed=seed)
        rectangles = env.reference_rectangles()
        if len(rectangles) == 0:
            raise ValueError(f"{object_name!r} has no reference grasp for the {robot}'s hand")
        _, _, _, _, info = env.step(rectangles[0])
        return env.render(), info
    finally:
        env.close()


def strip(frames: list[np.ndarray], scale: float) -> np.ndarray:
    """The frames at :data:`MOMENTS`, resized by ``scale``, side by side (BGR, for OpenCV)."""
    picked = [frames[round(m * (len(frames) - 1))] for m in MOMENTS]
    size = (round(picked[0].shape[1] * scale), round(picked[0].shape[0] * scale))
    return np.concatenate([cv2.resize(cv2.cvtColor(f, cv2.COLOR_RGB2BGR), size,
                                      interpolation=cv2.INTER_AREA) for f in picked], axis=1)


def main(argv=None) -> int:
    config = parse(Config, argv)
    if not 0 < config.scale <= 1:
        raise SystemExit(f"error: --scale must be in (0, 1], got {config.scale}")
    frames, info = grasp_frames(config.robot, config.object, config.seed)
    ok, png = cv2.imencode(".png", strip(frames, config.scale))
    if not ok:
        raise RuntimeError(f"could not encode {config.out}")
    config.out.parent.mkdir(parents=True, exist_ok=True)
    write_atomically(config.out, png.tobytes())
    print(f"wrote {config.out} ({len(frames)} frames of the {config.robot}'s grasp; "
          f"lifted: {info['success']})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
