"""How objects look: visual meshes with texture coordinates, materials and small textures.

A :class:`VisualMesh` is one visual geom: vertices, faces, optional texture coordinates
(with their own per-face indices, as MuJoCo's ``usertexcoord`` / ``userfacetexcoord``
take them, so a scan's vertices need not be split at texture seams) and a
:class:`Material`. Texture images are ``(H, W, 3)`` uint8 arrays with row 0 at the top,
as a PNG stores them; texture coordinates follow the OBJ convention (``v = 0`` is the
image's bottom row).

Procedural textures (:func:`wood_texture`, :func:`band_texture`, :func:`stripe_texture`)
are small and built from a fixed seed, so an object looks the same in every process.
"""

from __future__ import annotations

import colorsys
import hashlib
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh

from grasp_env.objects.meshes import orient_outward

MAX_TEXTURE_PX = 1024  # a user mesh's texture is downscaled to this (software rendering cost)


@dataclass(frozen=True, eq=False)
class Material:
    """A MuJoCo material: colour (multiplies the texture), highlights and an optional image."""

    rgba: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    specular: float = 0.3
    shininess: float = 0.3
    emission: float = 0.0
    texture: np.ndarray | None = field(default=None, repr=False)
    """``(H, W, 3)`` uint8, row 0 at the top; None for a plain colour."""


@dataclass(frozen=True, eq=False)
class VisualMesh:
    """One visual geom of an object (see the module docstring)."""

    vertices: np.ndarray
    """``(n, 3)`` float64 in the object frame."""
    faces: np.ndarray
    """``(m, 3)`` int64 vertex indices."""
    material: Material
    texcoords: np.ndarray | None = None
    """``(k, 2)`` float32 ``(u, v)`` (OBJ convention), or None for an untextured mesh."""
    face_texcoords: np.ndarray | None = None
    """``(m, 3)`` int64 indices into ``texcoords``, one per face corner."""

    def __post_init__(self) -> None:
        if (self.texcoords is None) != (self.face_texcoords is None):
            raise ValueError("texcoords and face_texcoords come together")
        if self.texcoords is not None and self.material.texture is None:
            raise ValueError("texture coordinates without a texture image")


def frozen_visual(mesh: VisualMesh) -> VisualMesh:
    """A copy of ``mesh`` whose arrays are read-only (and of the dtypes documented)."""

    def frozen(array, dtype):
        if array is None:
            return None
        array = np.array(array, dtype=dtype)
        array.setflags(write=False)
        return array

    material = mesh.material
    material = Material(
        rgba=tuple(float(c) for c in material.rgba),
        specular=float(material.specular),
        shininess=float(material.shininess),
        emission=float(material.emission),
        texture=frozen(material.texture, np.uint8),
    )
    return VisualMesh(
        vertices=frozen(mesh.vertices, np.float64),
        faces=frozen(mesh.faces, np.int64),
        material=material,
        texcoords=frozen(mesh.texcoords, np.float32),
        face_texcoords=frozen(mesh.face_texcoords, np.int64),
    )


# -- texture coordinates ------------------------------------------------------------------


def planar_texcoords(vertices, faces, scale: float, origin=(0.0, 0.0)):
    """Top-view mapping: ``u, v = (x, y) / scale`` (what a camera looking down sees)."""
    uv = (np.asarray(vertices)[:, :2] - np.asarray(origin)) / scale
    return uv.astype(np.float32), np.asarray(faces, dtype=np.int64)


def cylinder_texcoords(vertices, faces, z_range: tuple[float, float]):
    """Wrap-around mapping about the z axis: ``u`` the angle (0-1), ``v`` the height.

    Each face corner gets its own coordinate, and faces across the seam at the -x axis
    have their ``u`` unwrapped, so the texture does not smear there.
    """
    vertices, faces = np.asarray(vertices), np.asarray(faces)
    corners = vertices[faces.ravel()]
    u = (np.arctan2(corners[:, 1], corners[:, 0]) / (2 * np.pi) + 0.5).reshape(-1, 3)
    wraps = u.max(axis=1) - u.min(axis=1) > 0.5
    u[wraps] = np.where(u[wraps] < 0.5, u[wraps] + 1.0, u[wraps])
    low, high = z_range
    v = (corners[:, 2] - low) / (high - low)
    uv = np.column_stack([u.ravel(), v]).astype(np.float32)
    return uv, np.arange(len(uv), dtype=np.int64).reshape(-1, 3)


# -- procedural textures --------------------------------------------------------------------


def _smooth_noise(rng: np.random.Generator, shape, cells) -> np.ndarray:
    """Value noise in [0, 1): a coarse random grid, bilinearly upsampled to ``shape``."""
    import cv2

    coarse = rng.random((cells[0] + 1, cells[1] + 1)).astype(np.float32)
    return cv2.resize(coarse, (shape[1], shape[0]), interpolation=cv2.INTER_CUBIC).clip(0, 1)


def wood_texture(light, dark, size: int = 256, seed: int = 0, rings: float = 30.0) -> np.ndarray:
    """Wood grain: long, gently wavering growth rings along the image's horizontal axis
    (``rings`` across the image), with fine streaks along them."""
    rng = np.random.default_rng(seed)
    rows = np.linspace(0.0, 1.0, size, endpoint=False)[:, None]
    warp = _smooth_noise(rng, (size, size), (6, 3)) - 0.5  # slow along the grain
    phase = rings * (rows + 0.06 * warp)
    grain = (0.5 + 0.5 * np.sin(2 * np.pi * phase)) ** 4  # thin dark late-wood lines
    streaks = rng.normal(0.0, 0.06, (size, 1)) + rng.normal(0.0, 0.03, (size, size))
    t = np.clip(0.15 + 0.75 * grain + streaks, 0.0, 1.0)[..., None]
    image = np.asarray(dark, np.float32) * t + np.asarray(light, np.float32) * (1 - t)
    return (255 * image.clip(0, 1)).astype(np.uint8)


def laminate_texture(colour, size: int = 256, seed: int = 0) -> np.ndarray:
    """A plain laminate: ``colour`` with a faint mottle and fine speckle."""
    rng = np.random.default_rng(seed)
    mottle = _smooth_noise(rng, (size, size), (8, 8)) - 0.5
    speckle = rng.normal(0.0, 0.02, (size, size))
    shade = (1.0 + 0.06 * mottle + speckle)[..., None]
    return (255 * (np.asarray(colour, np.float32) * shade).clip(0, 1)).astype(np.uint8)


def band_texture(base, band, band_range, marks=None, size: int = 128) -> np.ndarray:
    """A label: ``base`` colour with a ``band`` between heights ``band_range`` (0-1, v up)
    and, if ``marks`` is a colour, two rows of short dashes on it like printed text."""
    image = np.empty((size, size, 3), np.float32)
    image[:] = base
    v = 1.0 - (np.arange(size) + 0.5) / size  # row 0 is the top, v = 1
    in_band = (v >= band_range[0]) & (v <= band_range[1])
    image[in_band] = band
    if marks is not None:
        low, high = band_range
        columns = (np.arange(size) // 6) % 3 != 2  # dashes and gaps
        for centre in (low + 0.62 * (high - low), low + 0.38 * (high - low)):
            rows = np.abs(v - centre) < 0.06 * (high - low)
            image[np.ix_(rows, columns)] = marks
    return (255 * image.clip(0, 1)).astype(np.uint8)


def stripe_texture(light, dark, stripes: int = 24, size: int = 64) -> np.ndarray:
    """Fine stripes across the image's horizontal axis (knurling, ribbing)."""
    u = (np.arange(size) + 0.5) / size
    t = (0.5 + 0.5 * np.cos(2 * np.pi * stripes * u))[None, :, None]
    image = np.asarray(light, np.float32) * t + np.asarray(dark, np.float32) * (1 - t)
    return (255 * np.broadcast_to(image, (size, size, 3))).astype(np.uint8)


# -- user meshes -----------------------------------------------------------------------------


def seeded_colour(key: str) -> tuple[float, float, float, float]:
    """A saturated, mid-bright colour fixed by ``key`` (a user mesh's geometry hash)."""
    digest = hashlib.sha256(key.encode()).digest()
    hue = digest[0] / 256.0
    r, g, b = colorsys.hsv_to_rgb(hue, 0.55 + 0.3 * digest[1] / 255, 0.55 + 0.3 * digest[2] / 255)
    return (r, g, b, 1.0)


def mean_colour(image: np.ndarray) -> tuple[float, float, float, float]:
    """The average colour of a texture (for a flat stand-in)."""
    r, g, b = (np.asarray(image, np.float64).reshape(-1, 3).mean(axis=0) / 255).tolist()
    return (r, g, b, 1.0)


def fit_texture(image: np.ndarray, max_px: int = MAX_TEXTURE_PX) -> np.ndarray:
    """``image`` as RGB uint8, downscaled (area filter) so neither side exceeds ``max_px``."""
    import cv2

    image = np.asarray(image)
    if image.ndim == 2:
        image = np.repeat(image[..., None], 3, axis=2)
    image = np.ascontiguousarray(image[..., :3]).astype(np.uint8)
    scale = max_px / max(image.shape[:2])
    if scale < 1.0:
        size = (max(1, round(image.shape[1] * scale)), max(1, round(image.shape[0] * scale)))
        image = cv2.resize(image, size, interpolation=cv2.INTER_AREA)
    return image


def obj_texture_problem(path: str | Path) -> tuple[str | None, bool]:
    """Why the OBJ at ``path`` cannot show the texture its material library asks for (a
    missing MTL, a missing or unreadable image: each named) or None, and whether it asks
    for one at all."""
    import cv2

    path = Path(path)
    with open(path, errors="replace") as handle:
        statements = [line.split(None, 1)[1].strip() for line in handle
                      if line.startswith("mtllib") and len(line.split(None, 1)) == 2]
    libraries = []
    for statement in statements:  # one file name, or several separated by spaces
        whole = path.parent / statement
        libraries += [whole] if whole.is_file() else [path.parent / n for n in statement.split()]
    wants_texture = False
    for mtl in libraries:
        if not mtl.is_file():
            return f"{path}: its material library {mtl} is missing", True
        for line in mtl.read_text(errors="replace").splitlines():
            words = line.split()
            if len(words) < 2 or words[0].lower() != "map_kd":
                continue
            wants_texture = True
            image = mtl.parent / words[-1]  # options (-s, -o ...) come before the file name
            if not image.is_file():
                return f"{mtl}: its texture image {image} is missing", True
            if cv2.imread(str(image), cv2.IMREAD_UNCHANGED) is None:
                return f"{image}: unreadable texture image (corrupt or not an image)", True
    return None, wants_texture


def textured_obj_visual(path: str, shift: np.ndarray, n_faces: int) -> VisualMesh | None:
    """The textured visual of an OBJ with an MTL and an image, moved by ``shift``; None if
    the file has no texture. ``n_faces`` is the face count of the collision mesh: a textured
    mesh that was simplified for loading keeps its full detail only up to that count.

    An OBJ whose MTL or image is missing or unreadable gets None and a warning naming the
    file (it renders in one colour), as does one whose faces are wound inwards, turned
    outwards here as the collision mesh was
    (:func:`~grasp_env.objects.meshes.orient_outward`).
    """
    if Path(path).suffix.lower() != ".obj":
        return None
    problem, wants_texture = obj_texture_problem(path)
    if problem is not None:
        warnings.warn(f"{problem}; rendered in one colour instead", stacklevel=2)
        return None
    try:
        textured = trimesh.load(path, force="mesh", process=False)
    except Exception as error:  # the geometry loaded already: only the texture is lost
        warnings.warn(f"{path}: cannot read its texture ({error}); rendered in one colour "
                      "instead", stacklevel=2)
        return None
    visual = getattr(textured, "visual", None)
    image = getattr(getattr(visual, "material", None), "image", None)
    uv = getattr(visual, "uv", None)
    if image is None or uv is None or len(uv) != len(textured.vertices):
        if wants_texture:
            warnings.warn(f"{path}: its texture could not be applied (no texture coordinates "
                          "for every vertex, or an image trimesh cannot read); rendered in "
                          "one colour instead", stacklevel=2)
        return None
    textured = orient_outward(textured, path, warn=False)
    if len(textured.faces) > n_faces:
        warnings.warn(
            f"{path}: {len(textured.faces)} faces is more than the {n_faces} it was simplified "
            "to; rendered in one colour instead",
            stacklevel=2,
        )
        return None
    texture = fit_texture(np.asarray(image.convert("RGB")))
    return VisualMesh(
        vertices=np.asarray(textured.vertices) + shift,
        faces=np.asarray(textured.faces),
        material=Material(specular=0.2, shininess=0.2, texture=texture),
        texcoords=np.asarray(uv, np.float32),
        face_texcoords=np.asarray(textured.faces),
    )
