"""Draw the README's first picture: one Kinect frame, RGB beside its depth.

``docs/frame.png`` is ``PyramidGrasp-v0``'s frame of one object, ``docs/clutter_frame.png``
``PyramidGraspClutter-v0``'s frame of a 5-object catalogue pile; the depth is colour-mapped
from near (bright) to far, black where the sensor has no reading::

    python tools/frame.py [--object flashlight] [--seed 0] [--out docs]
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

import cv2
import numpy as np

from grasp_env.cli import parse, shared
from grasp_env.clutter_env import PyramidGraspClutterEnv
from grasp_env.env import PyramidGraspEnv
from grasp_env.util.files import write_atomically

SPAN = 0.12  # metres of depth shown from bright (near) to dark: the table and what is on it


@dataclass
class Config:
    """Draw docs/frame.png and docs/clutter_frame.png (python tools/frame.py)."""

    object: str = "flashlight"
    """The single-object frame's object."""
    seed: int = 0
    """Both frames' seed."""
    out: Annotated[Path, shared("out", "docs")] = Path("docs")  # the pictures' folder


def side_by_side(obs: dict) -> np.ndarray:
    """The RGB frame beside its colour-mapped depth (BGR, for OpenCV)."""
    depth = obs["depth"]
    table = float(np.median(depth[depth > 0]))  # the table fills most of the frame
    scaled = np.clip((table + 0.01 - depth) / SPAN, 0.0, 1.0)
    coloured = cv2.applyColorMap((255 * scaled).astype(np.uint8), cv2.COLORMAP_INFERNO)
    coloured[depth <= 0] = 0
    return np.concatenate([cv2.cvtColor(obs["rgb"], cv2.COLOR_RGB2BGR), coloured], axis=1)


def main(argv=None) -> int:
    config = parse(Config, argv)
    config.out.mkdir(parents=True, exist_ok=True)
    for name, env in (("frame.png", PyramidGraspEnv(object=config.object)),
                      ("clutter_frame.png", PyramidGraspClutterEnv(layout="pile"))):
        obs, _ = env.reset(seed=config.seed)
        env.close()
        ok, png = cv2.imencode(".png", side_by_side(obs))
        if not ok:
            raise RuntimeError(f"could not encode {name}")
        write_atomically(config.out / name, png.tobytes())
        print(f"wrote {config.out / name}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
