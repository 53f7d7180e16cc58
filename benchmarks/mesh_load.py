"""How long does a user mesh take to become an env? First load and cached load, per mesh.

    python -m benchmarks.mesh_load [--faces 1000000]

Builds, in a temporary folder with an empty decomposition cache: a 10-face open box (the
worst case for CoACD), a thick-walled cup (concave) and a torus of about
``--faces`` faces (simplified to 50,000 on load), then times ``PyramidGraspEnv(object=path)``
plus one ``reset`` twice: with an empty cache and with the decomposition cached, and prints
each one's collision pieces (method and digest: the same on any machine at any load, since
the decomposition is bounded by work, not time). Goal on 2 cores: any mesh up to 1 million
faces gives an env within 60 s once decomposed; the first decomposition takes what its work
takes, and one past ``DECOMPOSE_LIMIT`` fails with an error naming the ways out.
"""

from __future__ import annotations

import os
import tempfile
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from grasp_env.cli import parse

GOAL_S = 60.0


@dataclass
class Config:
    """Time user-mesh loads (python -m benchmarks.mesh_load)."""

    faces: int = 1_000_000
    """About how many faces the big torus has."""

    def check(self) -> None:
        if self.faces < 1000:
            raise ValueError(f"--faces must be >= 1000, got {self.faces}")


def meshes(faces: int) -> dict[str, trimesh.Trimesh]:
    """The test meshes, in metres, resting on z = 0."""
    box = trimesh.creation.box((0.06, 0.04, 0.05))
    open_box = trimesh.Trimesh(box.vertices, box.faces[2:], process=False)  # no lid
    ring = np.linspace(0, 2 * np.pi, 128, endpoint=False)
    profile = [(0.0, 0.0), (0.045, 0.0), (0.045, 0.09), (0.041, 0.09), (0.041, 0.004),
               (0.0, 0.004)]
    cup = trimesh.creation.revolve(np.array(profile), sections=len(ring))
    segments = max(8, int(np.sqrt(faces / 2)))
    torus = trimesh.creation.torus(major_radius=0.04, minor_radius=0.012,
                                   major_sections=segments, minor_sections=segments)
    torus.apply_translation([0, 0, 0.012])
    return {"open box": open_box, "cup": cup, "torus": torus}


def time_load(path: Path) -> float:
    from grasp_env.env import PyramidGraspEnv

    start = time.perf_counter()
    env = PyramidGraspEnv(object=str(path))
    env.reset(seed=0)
    env.close()
    return time.perf_counter() - start


def main(argv=None) -> dict:
    config = parse(Config, argv)
    figures = {}
    with tempfile.TemporaryDirectory() as folder:
        os.environ["PYRAMID_GRASP_CACHE"] = str(Path(folder, "cache"))
        from grasp_env.objects import catalogue

        for name, mesh in meshes(config.faces).items():
            path = Path(folder, name.replace(" ", "_") + ".obj")
            mesh.export(path)
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                first = time_load(path)
            catalogue._load_user_mesh.cache_clear()  # a new process: only the disk cache left
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # the same warnings again
                cached = time_load(path)
            notes = "; ".join(sorted({str(w.message).split(": ", 1)[-1][:70] for w in caught}))
            collision = catalogue.load_object(str(path)).collision
            figures[name] = (len(mesh.faces), first, cached, collision, notes)
    print(f"| mesh | faces | first load (s) | cached load (s) | cached within {GOAL_S:.0f} s | "
          "collision pieces | warnings |")
    print("|---|---|---|---|---|---|---|")
    for name, (faces, first, cached, collision, notes) in figures.items():
        met = "MET" if cached <= GOAL_S else "NOT MET"
        print(f"| {name} | {faces:,} | {first:.1f} | {cached:.1f} | {met} | {collision} | "
              f"{notes or '-'} |")
    return figures


if __name__ == "__main__":
    main()
