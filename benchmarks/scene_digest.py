"""Where do two machines' observations part? Digests of every stage of a scene, compared.

    python -m benchmarks.scene_digest --out digests_a.json [--objects paper] [--seeds 2]
    python -m benchmarks.scene_digest --compare digests_a.json digests_b.json

A committed result keeps one beside its results.json (``DIR/scene_digest.json``, made on the
machine that made the runs); ``python -m benchmarks.reproduce DIR`` compares it with this
machine's and names the first stage that differs.

Per object: its collision hulls, visual meshes (vertices, faces, texture coordinates) and
material textures as the loader makes them, and its mass; per seed (depth noise off, then
on): the camera pose drawn, the reference rectangles (they follow the settled pose), the
colour image and the depth image, each as a SHA-256 of its bytes, with the package
versions and the CPU (its model, flags and the SIMD pins of :mod:`grasp_env._cpu`). Run it
on both machines and ``--compare`` the files: per object and seed it names the first stage
that differs (the stages run in the order a scene is made) and the others after it, and for
images how many 16 x 16 blocks differ and by how much at most (a file keeps the sum of each
block of each image, for its first ``--blocks`` seeds). ``--compare`` exits 0 when every
stage both files hold is identical, 1 when one differs, 2 when the files cannot be compared
(unreadable, not digest files, or no object and seed in common).
"""

from __future__ import annotations

import hashlib
import json
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

import numpy as np

from benchmarks.fingerprint import package_versions
from grasp_env.cli import names, parse, seed_range, shared
from grasp_env.util.files import write_atomically

BLOCK = 16
FORMAT = 2  # 1: before the CPU record and --blocks
MAX_SEEDS = 100  # seeds one command digests per object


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


def scene_stages(name: str, seeds, blocks: int | None = None) -> dict:
    """Per seed and depth model, the scene's stages (see the module docstring), with the
    images' block sums for the first ``blocks`` seeds (None: all)."""
    from grasp_env.env import PyramidGraspEnv

    out = {}
    for noise in ("none", "kinect"):
        env = PyramidGraspEnv(object=name, depth_noise=noise)
        for i, seed in enumerate(seeds):
            obs, info = env.reset(seed=seed)
            stages = {"camera pose": _sha(info["camera_pose"]),
                      "reference rectangles": _sha(env.unwrapped.reference_rectangles()),
                      "rgb": _sha(obs["rgb"]), "depth": _sha(obs["depth"])}
            scene = {"stages": stages}
            if blocks is None or i < blocks:
                scene |= {"rgb_blocks": _blocks(obs["rgb"]),
                          "depth_blocks": _blocks(obs["depth"][..., None])}
            out[f"{seed}/{noise}"] = scene
        env.close()
    return out


def digests(objects, seeds, blocks: int | None = None, progress: bool = True) -> dict:
    """This machine's digest file (a dict) of ``objects`` (resolved names) on ``seeds``."""
    from grasp_env._cpu import cpu_record

    payload = {"format": FORMAT, "versions": package_versions(), "cpu": cpu_record(),
               "objects": {}}
    for name in objects:
        payload["objects"][name] = {"object": object_stages(name),
                                    "scenes": scene_stages(name, seeds, blocks)}
        if progress:
            print(name, "done", flush=True)
    return payload


def read_digests(path) -> dict:
    """A digest file's contents, or ValueError naming it and what is wrong (one line)."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{path}: no such digest file" if not path.exists()
                         else f"{path}: is a directory, not a digest file")
    try:
        payload = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise ValueError(f"{path}: not a scene digest file (unreadable JSON: {error})") from None
    objects = payload.get("objects") if isinstance(payload, dict) else None
    if (not isinstance(objects, dict) or not isinstance(payload.get("versions"), dict)
            or not all(isinstance(o, dict) and isinstance(o.get("object"), dict)
                       and isinstance(o.get("scenes"), dict) for o in objects.values())):
        raise ValueError(f"{path}: not a scene digest file (python -m benchmarks.scene_digest "
                         "--out FILE writes one)")
    return payload


def common_scenes(a: dict, b: dict) -> list[tuple[str, str]]:
    """The (object, seed/noise) pairs both digest files hold."""
    return [(name, key) for name, entry in a["objects"].items() if name in b["objects"]
            for key in entry["scenes"] if key in b["objects"][name]["scenes"]]


def first_difference(a: dict, b: dict) -> tuple[str, str] | None:
    """The first stage whose digest differs between two stage dicts, and both digests."""
    for stage, value in a.items():
        if b.get(stage) != value:
            return stage, f"{value} vs {b.get(stage)}"
    return None


def cpu_line(cpu) -> str:
    if not isinstance(cpu, dict):  # files before the pins: the model only
        return str(cpu)
    pins = "pinned" if cpu.get("pinned") else "not pinned"
    return f"{cpu.get('model')} ({len(cpu.get('flags', []))} flags, {pins})"


def scene_difference(scene: dict, other: dict) -> list[str]:
    """The stages of one scene (a digest file's ``scenes`` entry) that differ, in the order a
    scene is made; an image's also says how many blocks differ and by how much at most, where
    both files kept its block sums. Empty when identical."""
    details = []
    for stage, value in scene["stages"].items():
        if other["stages"].get(stage) == value:
            continue
        key = f"{stage}_blocks"
        if stage in ("rgb", "depth") and key in scene and key in other:
            x, y = np.array(scene[key]), np.array(other[key])
            changed = int((np.abs(x - y).max(axis=-1) > 0).sum())
            stage += (f" ({changed} of {x.shape[0] * x.shape[1]} {BLOCK}-px blocks, "
                      f"largest block-sum change {np.abs(x - y).max():.6g})")
        details.append(stage)
    return details


def compare(a: dict, b: dict) -> list[str]:
    """Lines naming, per object and seed both files hold, the first differing stage (or
    ``identical``); ValueError when they hold no object and seed in common."""
    if not common_scenes(a, b):
        raise ValueError("the two digest files hold no object and seed in common (objects "
                         f"{', '.join(a['objects']) or 'none'} vs "
                         f"{', '.join(b['objects']) or 'none'})")
    lines = []
    if a["versions"] != b["versions"]:
        changed = {k: (v, b["versions"].get(k)) for k, v in a["versions"].items()
                   if b["versions"].get(k) != v}
        lines.append("versions differ: " + ", ".join(f"{k} {x} vs {y}"
                                                     for k, (x, y) in changed.items()))
    lines.append(f"cpus: {cpu_line(a.get('cpu'))} vs {cpu_line(b.get('cpu'))}")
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
            details = scene_difference(scene, other)
            lines.append(f"{name} seed {key}: " + (
                f"first differs at {details[0]}" + (f"; then {', '.join(details[1:])}"
                                                    if details[1:] else "")
                if details else "identical"))
    return lines


def all_identical(a: dict, b: dict) -> bool:
    """Whether every loader stage and scene stage both files hold is the same."""
    return all(not first_difference(a["objects"][n]["object"], b["objects"][n]["object"])
               for n in a["objects"] if n in b["objects"]) and all(
        not scene_difference(a["objects"][n]["scenes"][k], b["objects"][n]["scenes"][k])
        for n, k in common_scenes(a, b))


@dataclass
class Config:
    """Digest every stage of a scene, or compare two machines' digests
    (python -m benchmarks.scene_digest)."""

    # --out: the JSON file of this machine's digests.
    out: Annotated[Path | None, shared("out", "none")] = None
    objects: Annotated[tuple[str, ...], shared("objects", "paper")] = ("paper",)
    seeds: Annotated[str, shared("seeds", "2")] = "2"
    blocks: Annotated[int | None, names("all", "N")] = None
    """Seeds (the first ones) whose images' block sums are kept: they place a difference
    but take 30 KB a scene."""
    compare: Annotated[tuple[str, ...] | None, names("none", "A.json B.json")] = None
    """Two digest files to compare instead."""

    def check(self) -> None:
        if self.compare is not None and len(self.compare) != 2:
            raise ValueError("--compare takes two digest files")
        if self.compare is None and not self.out:
            raise ValueError("give --out FILE (or --compare A.json B.json)")
        if self.out and Path(self.out).is_dir():
            raise ValueError(f"--out {self.out} is a directory; give a file name")
        seed_range(self.seeds, most=MAX_SEEDS)
        if self.blocks is not None and self.blocks < 0:
            raise ValueError(f"--blocks must be 0 or more, got {self.blocks}")


def main(argv=None) -> int:
    args = parse(Config, argv)
    if args.compare:
        try:
            a, b = (read_digests(path) for path in args.compare)
            lines = compare(a, b)
        except ValueError as error:
            print(f"error: {error}", file=sys.stderr)
            return 2
        print("\n".join(lines))
        return 0 if all_identical(a, b) else 1
    from grasp_env.objects.splits import resolve_objects

    payload = digests(resolve_objects(list(args.objects)), seed_range(args.seeds), args.blocks)
    try:
        write_atomically(args.out, json.dumps(payload, separators=(",", ":")))
    except OSError as error:
        print(f"error: cannot write {args.out} ({error.strerror or error})", file=sys.stderr)
        return 2
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
