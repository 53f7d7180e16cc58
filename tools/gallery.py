"""Draw the README's gallery: objects as the Kinect sees them, plain and randomized.

Each tile is the Kinect's RGB frame of ``PyramidGrasp-v0`` cropped around the object,
with ``randomize="none"`` on top and ``randomize="full"`` below it (the same seed, the
k-th object's ``seed + k``; the randomized draws come first, so the object lies
elsewhere), the object's name underneath (a generated object's family too), six to a
row::

    python tools/gallery.py [--out docs/gallery.png] [--seed 0] [--objects NAME ...]

``docs/gallery_generated.png`` shows the train range's own families, two of each::

    python tools/gallery.py --out docs/gallery_generated.png --per-row 7 --objects \
        gen-train:11 gen-train:67 gen-train:0 gen-train:20 gen-train:3 gen-train:22 \
        gen-train:8 gen-train:24 gen-train:12 gen-train:27 gen-train:2 gen-train:33 \
        gen-train:1 gen-train:57
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

import cv2
import numpy as np
from tqdm import tqdm

from grasp_env.cli import parse, shared
from grasp_env.env import PyramidGraspEnv
from grasp_env.objects import PAPER_OBJECTS, resolve_objects
from grasp_env.objects.generated import family_of, range_of, seed_of
from grasp_env.util.files import write_atomically

YCB_SHOWN = (
    "ycb:004_sugar_box",
    "ycb:005_tomato_soup_can",
    "ycb:006_mustard_bottle",
    "ycb:024_bowl",
    "ycb:037_scissors",
    "ycb:077_rubiks_cube",
)
CROP = 200  # px of the 640 x 480 frame around the object (about 30 cm of table)
TILE = 160  # px a tile in the gallery
LABEL = 18  # px under each pair for the name


@dataclass
class Config:
    """Draw docs/gallery.png (python tools/gallery.py)."""

    out: Annotated[Path, shared("out", "docs/gallery.png")] = Path("docs/gallery.png")
    seed: int = 0
    """The first object's episode seed (the k-th object's is ``seed + k``)."""
    objects: Annotated[tuple[str, ...], shared(
        "objects", "the paper's six and six YCB scans")] = ()
    per_row: int = 6
    """Objects in a row."""

    def check(self) -> None:
        if self.objects:
            resolve_objects(list(self.objects))  # ValueError naming a bad one
        if not 1 <= self.per_row <= 20:
            raise ValueError(f"--per-row must be 1-20, got {self.per_row}")


def tile(rgb: np.ndarray, centre: tuple[int, int]) -> np.ndarray:
    """A ``CROP`` square of ``rgb`` around ``centre`` (kept inside the frame), resized."""
    height, width = rgb.shape[:2]
    x = int(np.clip(centre[0] - CROP // 2, 0, width - CROP))
    y = int(np.clip(centre[1] - CROP // 2, 0, height - CROP))
    return cv2.resize(rgb[y : y + CROP, x : x + CROP], (TILE, TILE), interpolation=cv2.INTER_AREA)


def column(name: str, seed: int) -> np.ndarray:
    """The plain tile over the randomized one, with the name below."""
    tiles = []
    for randomize in ("none", "full"):
        env = PyramidGraspEnv(object=name, randomize=randomize)
        obs, _ = env.reset(seed=seed)
        cx, cy = env.reference_rectangles()[:, :2].mean(axis=0)  # the grasps' middle
        env.close()
        tiles.append(tile(obs["rgb"], (round(cx), round(cy))))
    label = np.full((LABEL, TILE, 3), 255, np.uint8)
    text = name.removeprefix("ycb:")
    if range_of(name) is not None:
        text = f"{family_of(seed_of(name), range_of(name))} {text}"
    cv2.putText(label, text[:22], (3, 13), cv2.FONT_HERSHEY_SIMPLEX, 0.38, (0, 0, 0), 1,
                cv2.LINE_AA)  # fmt: skip
    return np.vstack([*tiles, label])


def main(argv=None) -> Path:
    args = parse(Config, argv)
    names = resolve_objects(list(args.objects)) if args.objects else [*PAPER_OBJECTS, *YCB_SHOWN]
    columns = [
        column(name, args.seed + k) for k, name in enumerate(tqdm(names, desc="gallery"))
    ]
    blank = np.full_like(columns[0], 255)
    columns += [blank] * (-len(columns) % args.per_row)  # the last row filled up
    gap = np.full((columns[0].shape[0], 2, 3), 255, np.uint8)
    rows = [
        np.hstack([part for c in columns[i : i + args.per_row] for part in (c, gap)][:-1])
        for i in range(0, len(columns), args.per_row)
    ]
    space = np.full((4, rows[0].shape[1], 3), 255, np.uint8)
    image = np.vstack([part for row in rows for part in (row, space)][:-1])
    _, png = cv2.imencode(".png", cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
    path = write_atomically(args.out, png.tobytes())
    print(f"{path}: {image.shape[1]}x{image.shape[0]}")
    return path


if __name__ == "__main__":
    main()
