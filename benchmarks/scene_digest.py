"""Where do two machines' observations part? Digests of every stage of a scene, compared.

    python -m benchmarks.scene_digest --out digests_a.json [--objects paper] [--seeds 2]
    python -m benchmarks.scene_digest --compare digests_a.json digests_b.json

Per object: its collision hulls, visual meshes (vertices, faces, texture coordinates) and
material textures as the loader makes them, and its mass; per seed (depth noise off, then
on): the camera pose drawn, the reference rectangles (they follow the settled pose), the
colour image and the depth image, each as a SHA-256 of its bytes, with the package
versions and the CPU. Run it on both machines and ``--compare`` the files: per object and
seed it names the first stage that differs (the stages run in the order a scene is made)
and the others after it, and for images how many 16 x 16 blocks differ and by how much at
most (a file keeps the sum of each block of each image).
"""

from __future__ import annotations

import hashlib
import json
import platform
import sys
from dataclasses import dataclass
from typing import Annotated

import numpy as np

from benchmarks.fingerprint import package_versions
from grasp_env.cli import names, parse
from grasp_env.files import write_atomically

BLOCK = 16


def _sha(*arrays) -> str:
    digest = hashlib.sha256()
    for a in arrays:
        if a is not None:
            digest.update(np.ascontiguousarray(a).tobytes())
    return digest.hexdigest()[:16]


def _blocks(image: np.ndarray) -> list:
    """Per 16 x 16 block the sum of the image's values (float64), to place a difference."""
    h, w = image.shape[:2]
    a = np.asarray(image, np.float64).reshape(h // BLOCK, BLOCK, w // BLOCK, BLOCK, -1)
    return a.sum(axis=(1, 3)).round(6).tolist()


def object_stages(name: str) -> dict:
    """The loader's output for ``name``, stage by stage."""
    import grasp_env

    model = grasp_env.load_object(name)
    stages = {"hulls": _sha(*model.hulls), "mass": repr(float(model.mass))}
    for i, visual in enumerate(model.visual):
        stages[f"visual {i} mesh"] = _sha(visual.vertices, visual.faces)
        stages[f"visual {i} texcoords"] = _sha(visual.texcoords, visual.face_texcoords)
        stages[f"visual {i} texture"] = _sha(visual.material.texture)
    return stages


def scene_stages(name: str, seeds) -> dict:
    """Per seed and depth model, the scene's stages (see the module docstring)."""
    from grasp_env.env import PyramidGraspEnv

    out = {}
    for noise in ("none", "kinect"):
        env = PyramidGraspEnv(object=name, depth_noise=noise)
        for seed in seeds:
            obs, info = env.reset(seed=seed)
            stages = {"camera pose": _sha(info["camera_pose"]),
                      "reference rectangles": _sha(env.unwrapped.reference_rectangles()),
                      "rgb": _sha(obs["rgb"]), "depth": _sha(obs["depth"])}
            out[f"{seed}/{noise}"] = {"stages": stages, "rgb_blocks": _blocks(obs["rgb"]),
                                      "depth_blocks": _blocks(obs["depth"][..., None])}
        env.close()
    return out


def first_difference(a: dict, b: dict) -> tuple[str, str] | None:
    """The first stage whose digest differs between two stage dicts, and both digests."""
    for stage, value in a.items():
        if b.get(stage) != value:
            return stage, f"{value} vs {b.get(stage)}"
    return None


def compare(a: dict, b: dict) -> list[str]:
    """Lines naming, per object and seed, the first differing stage (none: identical)."""
    lines = []
    if a["versions"] != b["versions"]:
        lines.append(f"versions differ: {a['versions']} vs {b['versions']}")
    lines.append(f"cpus: {a['cpu']} vs {b['cpu']}")
    for name in a["objects"]:
        if name not in b["objects"]:
            continue
        first = first_difference(a["objects"][name]["object"], b["objects"][name]["object"])
        if first:
            lines.append(f"{name}: the loader differs first at {first[0]} ({first[1]})")
        for key, scene in a["objects"][name]["scenes"].items():
            other = b["objects"][name]["scenes"].get(key)
            if other is None:
                continue
            differing = [k for k, v in scene["stages"].items() if other["stages"].get(k) != v]
            if not differing:
                lines.append(f"{name} seed {key}: identical")
                continue
            details = []
            for stage in differing:
                if stage in ("rgb", "depth"):
                    x = np.array(scene[f"{stage}_blocks"])
                    y = np.array(other[f"{stage}_blocks"])
                    changed = int((np.abs(x - y).max(axis=-1) > 0).sum())
                    stage += (f" ({changed} of {x.shape[0] * x.shape[1]} {BLOCK}-px blocks, "
                              f"largest block-sum change {np.abs(x - y).max():.6g})")
                details.append(stage)
            lines.append(f"{name} seed {key}: first differs at {details[0]}"
                         + (f"; then {', '.join(details[1:])}" if details[1:] else ""))
    return lines


@dataclass
class Config:
    """Digest every stage of a scene, or compare two machines' digests
    (python -m benchmarks.scene_digest)."""

    out: Annotated[str | None, names("none", "FILE")] = None
    """Where to write this machine's digests (JSON)."""
    objects: Annotated[tuple[str, ...], names("paper")] = ("paper",)
    """Objects (names, splits, gen:<seed>, mesh paths)."""
    seeds: int = 2
    """Seeds per object (0 to N - 1)."""
    compare: Annotated[tuple[str, ...] | None, names("none", "A.json B.json")] = None
    """Two digest files to compare instead."""

    def check(self) -> None:
        if self.compare is not None and len(self.compare) != 2:
            raise ValueError("--compare takes two digest files")
        if self.compare is None and not self.out:
            raise ValueError("give --out FILE (or --compare A.json B.json)")
        if not 1 <= self.seeds <= 100:
            raise ValueError(f"--seeds must be 1 to 100, got {self.seeds}")


def main(argv=None) -> int:
    args = parse(Config, argv)
    if args.compare:
        a, b = (json.loads(open(path).read()) for path in args.compare)
        print("\n".join(compare(a, b)))
        return 0
    from grasp_env.objects.splits import resolve_objects

    objects = {}
    for name in resolve_objects(list(args.objects)):
        objects[name] = {"object": object_stages(name),
                         "scenes": scene_stages(name, range(args.seeds))}
        print(name, "done", flush=True)
    cpu = next((line.split(":", 1)[1].strip() for line in open("/proc/cpuinfo")
                if line.startswith("model name")), platform.processor())
    payload = {"versions": package_versions(), "cpu": cpu, "objects": objects}
    write_atomically(args.out, json.dumps(payload))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
