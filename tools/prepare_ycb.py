"""Regenerate ``assets/objects/ycb`` from a folder of YCB scans (``--source``).

For every object folder (``<name>/google_16k.obj`` and ``textured.obj`` with its
``texture_map.png``) this writes ``assets/objects/ycb/<name>/``:

* ``visual.npz``: the scan (``vertices`` float32, ``faces`` int32), x/y centred on the
  footprint's bounding box, base at z = 0, with its texture coordinates (``texcoords``
  float32 ``(u, v)``, ``face_texcoords`` int32, one index per face corner, so no vertex is
  split at a texture seam);
* ``texture.png``: the texture, downscaled to :data:`TEXTURE_PX`;
* ``hulls.npz``: CoACD convex pieces of the closed ``google_16k.obj`` in the same frame
  (``hull_000``, ...);
* ``meta.json``: mass (from the dataset's README table), the texture's mean colour over
  the surface (a flat stand-in), the shift applied and the decomposition settings.

The visual keeps all of the scan's 16,384 faces: the 27 scans with their textures fit the
asset budget (about 30 MB) without decimation, so nothing of their look is lost.

CoACD is slow (up to minutes per object), so objects run one after another, finished ones
are skipped unless ``--force`` is given, and an object's hulls are kept when only its
visual is missing (run it under ``nice``)::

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

import cv2
import numpy as np
import trimesh
from tqdm import tqdm

from grasp_env.cli import names, parse
from grasp_env.objects.meshes import convex_pieces, load_hulls, save_hulls, validate_mesh
from grasp_env.objects.visuals import fit_texture
from grasp_env.paths import asset_path
from grasp_env.util.files import write_atomically

THRESHOLD = 0.06
MAX_HULLS = 24
# Scans filling this much of their hull (sugar box 0.965, foam brick 0.937) get one hull:
# their concavity is scan noise, which CoACD would otherwise split into many pieces.
CONVEX_RATIO = 0.93
# 512 px keeps the print on boxes and cans legible at the Kinect's 1.5 mm a pixel (an
# object fills at most ~200 px of the frame) at a third of the 1024 px files' size.
TEXTURE_PX = 512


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


def read_textured_obj(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Positions, faces, texture coordinates and per-corner texture indices of an OBJ."""
    positions, texcoords, faces, face_texcoords = [], [], [], []
    for line in path.read_text().splitlines():
        if line.startswith("v "):
            positions.append(line.split()[1:4])
        elif line.startswith("vt "):
            texcoords.append(line.split()[1:3])
        elif line.startswith("f "):
            corners = [corner.split("/") for corner in line.split()[1:]]
            if len(corners) != 3 or any(len(c) < 2 or not c[1] for c in corners):
                raise ValueError(f"{path}: faces must be triangles with texture coordinates")
            faces.append([int(c[0]) - 1 for c in corners])
            face_texcoords.append([int(c[1]) - 1 for c in corners])
    return (
        np.array(positions, np.float64),
        np.array(faces, np.int64),
        np.array(texcoords, np.float64),
        np.array(face_texcoords, np.int64),
    )


def surface_colour(texture: np.ndarray, texcoords, face_texcoords, areas) -> list[float]:
    """The texture's mean colour over the surface (face centres, weighted by area)."""
    centre_uv = texcoords[face_texcoords].mean(axis=1)
    height, width = texture.shape[:2]
    columns = np.clip((centre_uv[:, 0] % 1.0) * width, 0, width - 1).astype(int)
    rows = np.clip((1.0 - centre_uv[:, 1] % 1.0) * height, 0, height - 1).astype(int)
    colours = texture[rows, columns].astype(np.float64) / 255
    rgb = (colours * areas[:, None]).sum(axis=0) / areas.sum()
    return [*np.round(rgb, 4).tolist(), 1.0]


def prepare_object(name: str, source: Path, target: Path, mass: float, force: bool) -> float:
    """Write one object's assets; returns the seconds CoACD took (0 if its hulls were kept)."""
    mesh, shift = centred_scan(source / name / "google_16k.obj")
    positions, faces, texcoords, face_texcoords = read_textured_obj(source / name / "textured.obj")
    if positions.shape != mesh.vertices.shape or not np.array_equal(faces, mesh.faces):
        raise ValueError(f"{name}: textured.obj and google_16k.obj differ in their geometry")
    coacd = {
        "threshold": THRESHOLD,
        "max_convex_hull": MAX_HULLS,
        "seed": 0,
        "single_hull_above_volume_ratio": CONVEX_RATIO,
    }
    seconds = 0.0
    old_meta = target / "meta.json"
    keep_hulls = (
        not force
        and (target / "hulls.npz").is_file()
        and old_meta.is_file()
        and json.loads(old_meta.read_text()).get("coacd") == coacd
    )
    if keep_hulls:
        hulls = load_hulls(target / "hulls.npz")
    else:
        start = time.perf_counter()
        hulls, _ = convex_pieces(  # the shipped pieces: the mesh as it is, no time limit
            mesh,
            threshold=THRESHOLD,
            max_hulls=MAX_HULLS,
            convex_ratio=CONVEX_RATIO,
            max_faces=None,
            use_cache=False,
            limit=None,
        )
        seconds = time.perf_counter() - start
    image = cv2.cvtColor(cv2.imread(str(source / name / "texture_map.png")), cv2.COLOR_BGR2RGB)
    texture = fit_texture(image, TEXTURE_PX)
    target.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(
        target / "visual.npz",
        vertices=np.asarray(mesh.vertices, dtype=np.float32),
        faces=np.asarray(mesh.faces, dtype=np.int32),
        texcoords=texcoords.astype(np.float32),
        face_texcoords=face_texcoords.astype(np.int32),
    )
    _, png = cv2.imencode(".png", cv2.cvtColor(texture, cv2.COLOR_RGB2BGR),
                           [cv2.IMWRITE_PNG_COMPRESSION, 9])  # fmt: skip
    write_atomically(target / "texture.png", png.tobytes())
    if not keep_hulls:
        save_hulls(target / "hulls.npz", hulls)
    meta = {
        "name": name,
        "mass": mass,
        "rgba": surface_colour(texture, texcoords, face_texcoords, mesh.area_faces),
        "shift_applied": shift.tolist(),
        "size": (mesh.bounds[1] - mesh.bounds[0]).tolist(),
        "coacd": coacd,
        "hull_count": len(hulls),
        "texture_px": list(texture.shape[:2]),
        "source": f"{name}/google_16k.obj (collision) and textured.obj + texture_map.png "
        "(look), YCB google_16k scan, see ../README.md",
    }
    # meta.json is written last: its presence (with a texture) marks the object as done
    write_atomically(target / "meta.json", json.dumps(meta, indent=2) + "\n")
    return seconds


@dataclass
class Config:
    """Regenerate assets/objects/ycb (python tools/prepare_ycb.py --source DIR)."""

    source: Path
    """The YCB folder: ``<name>/{google_16k.obj,textured.obj,texture_map.png}`` per object
    and a README with the masses."""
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
        if _finished(target) and not args.force:
            continue
        progress.set_postfix_str(name)
        seconds = prepare_object(name, args.source, target, masses[name], args.force)
        tqdm.write(f"{name}: CoACD {seconds:.1f} s" if seconds else f"{name}: hulls kept")


def _finished(target: Path) -> bool:
    meta = target / "meta.json"
    return meta.is_file() and "texture_px" in json.loads(meta.read_text())


if __name__ == "__main__":
    main()
