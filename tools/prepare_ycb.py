"""Regenerate ``assets/objects/ycb`` from a folder of YCB scans (``--source``).

For every object folder (``<name>/google_16k.obj``) this writes
``assets/objects/ycb/<name>/``:

* ``visual.npz``: the scan (``vertices`` float32, ``faces`` int32), x/y centred
  on the footprint's bounding box, base at z = 0;
* ``hulls.npz``: CoACD convex pieces in the same frame (``hull_000``, ...);
* ``meta.json``: mass (from the dataset's README table), colour, the shift
  applied and the decomposition settings.

CoACD is slow (up to minutes per object), so objects run one after another
and finished ones are skipped unless ``--force`` is given::

    python tools/prepare_ycb.py --source DIR [--force] [--only NAME ...]
"""

from __future__ import annotations

import json
import re
import shutil
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

import numpy as np
import trimesh
from tqdm import tqdm

from grasp_env.cli import names, parse
from grasp_env.files import write_atomically
from grasp_env.objects.meshes import convex_pieces, save_hulls, validate_mesh
from grasp_env.paths import asset_path

THRESHOLD = 0.06
MAX_HULLS = 24
# Scans filling this much of their hull (sugar box 0.965, foam brick 0.937) get one hull:
# their concavity is scan noise, which CoACD would otherwise split into many pieces.
CONVEX_RATIO = 0.93

# Plain colours standing in for the scans' textures.
COLOURS = {
    "004_sugar_box": (0.93, 0.86, 0.45, 1.0),
    "005_tomato_soup_can": (0.75, 0.12, 0.10, 1.0),
    "006_mustard_bottle": (0.95, 0.78, 0.05, 1.0),
    "019_pitcher_base": (0.20, 0.35, 0.75, 1.0),
    "021_bleach_cleanser": (0.92, 0.92, 0.95, 1.0),
    "033_spatula": (0.12, 0.12, 0.12, 1.0),
    "037_scissors": (0.80, 0.15, 0.15, 1.0),
    "040_large_marker": (0.15, 0.15, 0.18, 1.0),
    "042_adjustable_wrench": (0.62, 0.63, 0.66, 1.0),
    "061_foam_brick": (0.80, 0.20, 0.18, 1.0),
}


def read_masses(readme: Path) -> dict[str, float]:
    """Masses (kg) from the ``| name | size | volume | mass |`` table of the dataset README."""
    masses = {}
    for line in readme.read_text().splitlines():
        match = re.match(r"\|\s*(\d{3}_\w+)\s*\|.*\|\s*([0-9.]+)\s*\|\s*$", line)
        if match:
            masses[match.group(1)] = float(match.group(2))
    return masses


def centred_scan(obj_file: Path) -> tuple[trimesh.Trimesh, np.ndarray]:
    """The scan with its footprint's bounding box centred on x/y = 0 and its base at z = 0."""
    mesh = trimesh.load(obj_file, force="mesh", process=False)  # keep closed scans closed
    validate_mesh(mesh, str(obj_file))
    low, high = mesh.bounds
    shift = np.array([-(low[0] + high[0]) / 2, -(low[1] + high[1]) / 2, -low[2]])
    mesh.apply_translation(shift)
    return mesh, shift


def prepare_object(name: str, source: Path, target: Path, mass: float) -> float:
    """Write one object's assets; returns the seconds CoACD took."""
    mesh, shift = centred_scan(source / name / "google_16k.obj")
    start = time.perf_counter()
    hulls = convex_pieces(
        mesh,
        threshold=THRESHOLD,
        max_hulls=MAX_HULLS,
        convex_ratio=CONVEX_RATIO,
        use_cache=False,
    )
    seconds = time.perf_counter() - start
    target.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(
        target / "visual.npz",
        vertices=np.asarray(mesh.vertices, dtype=np.float32),
        faces=np.asarray(mesh.faces, dtype=np.int32),
    )
    save_hulls(target / "hulls.npz", hulls)
    meta = {
        "name": name,
        "mass": mass,
        "rgba": COLOURS.get(name, (0.6, 0.6, 0.6, 1.0)),
        "shift_applied": shift.tolist(),
        "size": (mesh.bounds[1] - mesh.bounds[0]).tolist(),
        "coacd": {
            "threshold": THRESHOLD,
            "max_convex_hull": MAX_HULLS,
            "seed": 0,
            "single_hull_above_volume_ratio": CONVEX_RATIO,
        },
        "hull_count": len(hulls),
        "source": f"{name}/google_16k.obj (YCB google_16k scan, see ../README.md)",
    }
    # meta.json is written last: its presence marks the object as done
    write_atomically(target / "meta.json", json.dumps(meta, indent=2) + "\n")
    return seconds


@dataclass
class Config:
    """Regenerate assets/objects/ycb (python tools/prepare_ycb.py --source DIR)."""

    source: Path
    """The YCB folder: ``<name>/google_16k.obj`` per object and a README with the masses."""
    force: bool = False
    """Redo finished objects."""
    only: Annotated[tuple[str, ...], names("every object in the README's mass table")] = ()
    """Object names to prepare."""

    def check(self) -> None:
        if not (self.source / "README.md").is_file():
            raise ValueError(f"--source {self.source}: no README.md with the mass table there")


def main(argv=None) -> None:
    args = parse(Config, argv)

    output = asset_path("objects", "ycb")
    output.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(args.source / "README.md", output / "README.md")
    masses = read_masses(args.source / "README.md")
    names = sorted(args.only or masses)
    progress = tqdm(names, desc="YCB")
    for name in progress:
        if name not in masses:
            raise SystemExit(f"{name}: not in the mass table of {args.source / 'README.md'}")
        target = output / name
        if (target / "meta.json").is_file() and not args.force:
            continue
        progress.set_postfix_str(name)
        seconds = prepare_object(name, args.source, target, masses[name])
        tqdm.write(f"{name}: CoACD {seconds:.1f} s")


if __name__ == "__main__":
    main()
