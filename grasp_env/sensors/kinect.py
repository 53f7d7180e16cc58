"""Structured-light Kinect v1 depth-noise model.

The environment renders clean metric planar z-depth and passes it through
:class:`KinectNoise`, which applies the sensor's artefacts in the order a
structured-light sensor produces them:

1. lateral pixel shift (nearest-neighbour, so edges never blend);
2. projector shadows: surfaces the IR projector, ``baseline_m`` to the camera's
   +x, cannot see get no reading;
3. axial noise ``sigma_z(z) = a + b (z - c)^2`` (Nguyen, Izadi & Lovell 2012);
4. disparity ``d = f b / z`` quantised to ``disparity_step_px``;
5. dropouts whose probability grows as the surface turns away from the
   viewing ray;
6. readings outside ``[min_range_m, max_range_m]`` become 0.

Missing depth reads 0, as on the real sensor. ``python -m benchmarks.kinect_speed`` times
one 640x480 frame.
"""

from __future__ import annotations

import functools
import math
import threading
from dataclasses import dataclass
from typing import NamedTuple

import cv2
import numpy as np
from scipy import special

from grasp_env.geometry.camera import PinholeCamera

# The Kinect v1's registered RGB-D camera: 640 x 480 pixels, fx = fy = 525 px (its
# registered intrinsics), principal point at the image centre.
KINECT_V1 = PinholeCamera(width=640, height=480, focal_px=525.0)


def axial_sigma(
    z: np.ndarray | float, a: float = 0.0012, b: float = 0.0019, c: float = 0.4
) -> np.ndarray:
    """Axial (along-ray) depth noise of the Kinect v1, in metres.

    ``sigma_z = a + b * (z - c)^2``, the fit of Nguyen, Izadi & Lovell (2012)
    for surfaces between 10 and 60 degrees from the viewing ray.

    Args:
        z: depth in metres.
        a: constant term (m).
        b: quadratic coefficient (1/m).
        c: depth of the minimum (m).

    Returns:
        sigma_z with the shape of ``z``.
    """
    z = np.asarray(z)
    return a + b * (z - c) ** 2


@dataclass(frozen=True)
class KinectNoise:
    """Structured-light Kinect v1 depth noise.

    Each effect can be switched off on its own: a zero sigma, step or
    probability, or ``projector_shadows=False``.

    Attributes:
        lateral_sigma_px: std (pixels) of the random per-pixel shift, applied
            independently along u and v and resampled nearest-neighbour
            (about 0.5 px measured on the Kinect v1, Nguyen et al. 2012).
        baseline_m: IR projector-to-IR-camera baseline in metres (7.5 cm on the
            Kinect v1); the projector sits at +x of the camera (camera frame).
        projector_shadows: make points the projector cannot see missing.
        disparity_step_px: disparity quantisation in pixels (1/8 px sub-pixel
            disparity of the Kinect v1: about 3 mm steps at 1 m); 0 disables.
            It adds ``step^2 / 12`` of variance on top of the axial noise
            (2.1 mm instead of 1.9 mm std at 1 m), although Nguyen et al.'s fit
            was measured on real, already quantised depth.
        axial_a: constant term of ``sigma_z`` in metres (Nguyen et al. 2012).
        axial_b: quadratic term of ``sigma_z`` in 1/m (Nguyen et al. 2012).
        axial_c: depth of the minimum of ``sigma_z`` in metres (Nguyen et al.).
        dropout_base_prob: probability that any reading drops out at random
            (speckle holes; a small assumed value).
        grazing_dropouts: let the dropout probability grow with the angle
            between the surface normal and the viewing ray (below).
        dropout_start_angle_deg: angle between the surface normal and the
            viewing ray (degrees) above which the dropout probability starts to
            grow. Readings are reliable up to about 60 degrees (Nguyen et al.
            2012 fit their model for 10-60 degrees).
        dropout_full_angle_deg: angle (degrees) at which every reading drops
            out. Between the two angles the probability rises linearly in
            ``cos(angle)``, i.e. with the foreshortening that spreads the
            projected speckle dots; 85 degrees is an assumed grazing limit.
        min_range_m: nearest valid reading in metres (near mode 0.4 m).
        max_range_m: farthest valid reading in metres (near mode 3.0 m); input
            beyond it (MuJoCo's empty pixels read about ``zfar * extent``) is
            treated as no geometry.
    """

    lateral_sigma_px: float = 0.5
    baseline_m: float = 0.075
    projector_shadows: bool = True
    disparity_step_px: float = 1 / 8
    axial_a: float = 0.0012
    axial_b: float = 0.0019
    axial_c: float = 0.4
    dropout_base_prob: float = 0.002
    grazing_dropouts: bool = True
    dropout_start_angle_deg: float = 60.0
    dropout_full_angle_deg: float = 85.0
    min_range_m: float = 0.4
    max_range_m: float = 3.0

    def __post_init__(self) -> None:
        non_negative = (
            "lateral_sigma_px",
            "disparity_step_px",
            "axial_a",
            "axial_b",
            "axial_c",
            "min_range_m",
        )
        for name in non_negative:
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"KinectNoise.{name} must be finite and >= 0, got {value!r}")
        if not (math.isfinite(self.baseline_m) and self.baseline_m > 0.0):
            raise ValueError(f"KinectNoise.baseline_m must be > 0, got {self.baseline_m!r}")
        if not 0.0 <= self.dropout_base_prob <= 1.0:
            raise ValueError(
                f"KinectNoise.dropout_base_prob must be in [0, 1], got {self.dropout_base_prob!r}"
            )
        if not 0.0 <= self.dropout_start_angle_deg < self.dropout_full_angle_deg <= 90.0:
            raise ValueError(
                "KinectNoise needs 0 <= dropout_start_angle_deg < dropout_full_angle_deg <= 90, "
                f"got {self.dropout_start_angle_deg!r} and {self.dropout_full_angle_deg!r}"
            )
        if not (math.isfinite(self.max_range_m) and self.max_range_m > self.min_range_m):
            raise ValueError(
                f"KinectNoise.max_range_m ({self.max_range_m!r}) must be finite and greater "
                f"than min_range_m ({self.min_range_m!r})"
            )

    def sigma_z(self, z: np.ndarray | float) -> np.ndarray:
        """Axial noise std (m) at depth ``z`` with this model's coefficients."""
        return axial_sigma(z, self.axial_a, self.axial_b, self.axial_c)

    def dropout_probability(self, cos_incidence: np.ndarray | float) -> np.ndarray:
        """Probability that a reading drops out, given cos(normal, viewing ray)."""
        cos_start = math.cos(math.radians(self.dropout_start_angle_deg))
        cos_full = math.cos(math.radians(self.dropout_full_angle_deg))
        ramp = np.clip((cos_start - np.asarray(cos_incidence)) / (cos_start - cos_full), 0.0, 1.0)
        return self.dropout_base_prob + (1.0 - self.dropout_base_prob) * ramp

    def apply(
        self, depth: np.ndarray, intrinsics: np.ndarray, rng: np.random.Generator
    ) -> np.ndarray:
        """Return a noisy copy of a clean planar z-depth image.

        Args:
            depth: (H, W) float depth in metres along the optical axis. Pixels
                that are 0, NaN/inf or beyond ``max_range_m`` have no geometry.
            intrinsics: 3x3 pinhole matrix ``K`` of the depth camera.
            rng: generator for every random draw (same seed, same output).

        Returns:
            New (H, W) float32 depth in metres, 0 where there is no reading.

        Raises:
            ValueError: if ``depth``, ``intrinsics`` or ``rng`` is malformed.
        """
        fx, fy, cx, cy = self._check_arguments(depth, intrinsics, rng)
        height, width = depth.shape
        offsets, pad = _lateral_offset_table(float(self.lateral_sigma_px), width)
        ws = _workspace(height, width, pad)
        grid = _pixel_grid(height, width, fx, fy, cx, cy)
        z = self._clean_depth(depth, ws)

        has_axial = self.axial_a > 0.0 or self.axial_b > 0.0
        has_dropout = self.grazing_dropouts or self.dropout_base_prob > 0.0
        n_fields = (self.lateral_sigma_px > 0.0) + has_axial + has_dropout
        uniforms = iter(_uniform_u16(rng, n_fields, z.shape))

        # The incidence angle belongs to the true surface: take it before the shift and
        # carry it with each resampled pixel (as a dropout threshold in uint16 units).
        if self.grazing_dropouts:
            cos_incidence = _cos_incidence(z, fx, fy, grid, ws)
            threshold = self._dropout_threshold_u16(cos_incidence, out=ws.threshold)
        else:
            threshold = np.float32(self.dropout_base_prob * _U16_RANGE)

        if self.lateral_sigma_px > 0.0:
            offsets.take(next(uniforms), out=ws.index)
            ws.index += _padded_flat_index(height, width, pad)
            z = _gather_padded(z, pad, ws.index, ws.padded_edge, out=ws.shifted)
            if self.grazing_dropouts:
                threshold = _gather_padded(
                    threshold, pad, ws.index, ws.padded_edge, out=ws.threshold_shifted
                )

        valid = np.greater(z, 0.0, out=ws.valid)
        focal_baseline = np.float32(fx * self.baseline_m)
        if self.projector_shadows:
            valid &= _lit_by_projector(z, valid, grid.u, focal_baseline, ws)

        if has_axial:
            noise = _STD_NORMAL_U16.take(next(uniforms), out=ws.scratch[0])
            sigma = np.subtract(z, np.float32(self.axial_c), out=ws.scratch[1])
            sigma *= sigma
            sigma *= np.float32(self.axial_b)
            sigma += np.float32(self.axial_a)
            noise *= sigma
            z += noise

        if self.disparity_step_px > 0.0:
            levels_per_depth = np.float32(fx * self.baseline_m / self.disparity_step_px)
            with np.errstate(divide="ignore", invalid="ignore"):
                np.divide(levels_per_depth, z, out=z)
                np.rint(z, out=z)
                np.divide(levels_per_depth, z, out=z)

        if has_dropout:
            valid &= np.greater_equal(next(uniforms), threshold, out=ws.mask)

        valid &= np.greater_equal(z, np.float32(self.min_range_m), out=ws.mask)
        valid &= np.less_equal(z, np.float32(self.max_range_m), out=ws.mask)
        return np.where(valid, z, np.float32(0.0))

    def _dropout_threshold_u16(self, cos_incidence: np.ndarray, out: np.ndarray) -> np.ndarray:
        """``dropout_probability`` scaled to the range of a uint16 uniform."""
        cos_start = math.cos(math.radians(self.dropout_start_angle_deg))
        cos_full = math.cos(math.radians(self.dropout_full_angle_deg))
        ramp_top = np.float32((1.0 - self.dropout_base_prob) * _U16_RANGE)
        threshold = np.subtract(np.float32(cos_start), cos_incidence, out=out)
        threshold *= ramp_top / np.float32(cos_start - cos_full)
        np.clip(threshold, 0.0, ramp_top, out=threshold)
        threshold += np.float32(self.dropout_base_prob * _U16_RANGE)
        return threshold

    def _check_arguments(self, depth, intrinsics, rng) -> tuple[float, float, float, float]:
        """Raise ValueError on malformed arguments; return fx, fy, cx, cy."""
        if not isinstance(rng, np.random.Generator):
            raise ValueError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        if not isinstance(depth, np.ndarray) or depth.ndim != 2 or depth.size == 0:
            shape = getattr(depth, "shape", None)
            raise ValueError(f"depth must be a non-empty 2-D (H, W) numpy array, got shape {shape}")
        if not np.issubdtype(depth.dtype, np.floating):
            raise ValueError(f"depth must be a float array in metres, got dtype {depth.dtype}")
        if np.any(depth < 0.0):
            raise ValueError("depth must be >= 0 (0 marks a missing pixel); found negative values")
        k = np.asarray(intrinsics, dtype=np.float64)
        if k.shape != (3, 3) or not np.all(np.isfinite(k)):
            raise ValueError(f"intrinsics must be a finite 3x3 matrix, got shape {k.shape}")
        fx, fy, cx, cy = (float(k[0, 0]), float(k[1, 1]), float(k[0, 2]), float(k[1, 2]))
        if fx <= 0.0 or fy <= 0.0:
            raise ValueError(f"intrinsics must have positive focal lengths, got fx={fx}, fy={fy}")
        return fx, fy, cx, cy

    def _clean_depth(self, depth: np.ndarray, ws: _Workspace) -> np.ndarray:
        """Float32 copy of ``depth`` (the caller's array is never touched), 0 where missing."""
        z = ws.depth
        with np.errstate(over="ignore"):  # huge float64 "far" values become inf, then 0
            np.copyto(z, depth, casting="same_kind")
        # Non-finite and far pixels have no geometry; NaN fails the comparison too.
        no_geometry = np.less_equal(z, np.float32(self.max_range_m), out=ws.mask)
        np.logical_not(no_geometry, out=no_geometry)
        z[no_geometry] = 0.0
        return z


_U16_RANGE = 65536.0


class _Workspace:
    """Scratch buffers for one image size, reused from frame to frame.

    Every fresh multi-megabyte numpy array is mapped anew from the OS, and
    those page faults cost about as much as the arithmetic itself; reusing the
    buffers cuts the time of a 640x480 frame by about 40%.
    """

    def __init__(self, height: int, width: int, pad: int) -> None:
        shape = (height, width)
        self.depth = np.empty(shape, np.float32)  # clean input depth
        self.shifted = np.empty(shape, np.float32)  # depth after the lateral shift, then noisy
        self.threshold = np.empty(shape, np.float32)  # dropout threshold of each pixel
        self.threshold_shifted = np.empty(shape, np.float32)
        self.scratch = [np.empty(shape, np.float32) for _ in range(5)]
        self.padded_inf = np.empty((height + 2, width + 2), np.float32)
        self.padded_edge = np.empty((height + 2 * pad, width + 2 * pad), np.float32)
        self.index = np.empty(shape, np.int32)
        self.valid = np.empty(shape, bool)
        self.mask = np.empty(shape, bool)
        self.mask2 = np.empty(shape, bool)


_WORKSPACES = threading.local()  # one set of buffers per thread, so threads never share them


def _workspace(height: int, width: int, pad: int) -> _Workspace:
    """This thread's workspace for an image size (kept for the last few sizes)."""
    cache = getattr(_WORKSPACES, "by_size", None)
    if cache is None:
        cache = _WORKSPACES.by_size = {}
    key = (height, width, pad)
    if key not in cache:
        if len(cache) >= 4:
            cache.pop(next(iter(cache)))
        cache[key] = _Workspace(height, width, pad)
    return cache[key]


def _uniform_u16(rng: np.random.Generator, count: int, shape: tuple[int, int]) -> np.ndarray:
    """``count`` fields of uniform uint16 integers.

    Sixteen bits are plenty for a noise model and far cheaper than float draws:
    one 64-bit output of the generator gives four values.
    """
    size = count * shape[0] * shape[1]
    raw = rng.bit_generator.random_raw(-(-size // 4))
    return raw.view(np.uint16)[:size].reshape(count, *shape)


def _standard_normal_table() -> np.ndarray:
    """Standard normal quantiles at the 65,536 uint16 mid-points (inverse-CDF sampling).

    Tails are cut at about 4.3 sigma; the table is rescaled to unit variance.
    """
    quantiles = special.ndtri((np.arange(_U16_RANGE) + 0.5) / _U16_RANGE)
    return (quantiles / quantiles.std()).astype(np.float32)


_STD_NORMAL_U16 = _standard_normal_table()


class _PixelGrid(NamedTuple):
    u: np.ndarray  # (W,) column index, float32
    u_centred: np.ndarray  # (W,) u - cx
    v_centred: np.ndarray  # (H, 1) v - cy
    ray_norm_sq: np.ndarray  # (H, W) |(x, y, 1)|^2 of each pixel's ray


@functools.lru_cache(maxsize=8)
def _pixel_grid(height: int, width: int, fx: float, fy: float, cx: float, cy: float) -> _PixelGrid:
    """Per-pixel constants, cached because every frame of an episode shares them."""
    u = np.arange(width, dtype=np.float32)
    v = np.arange(height, dtype=np.float32)[:, None]
    ray_norm_sq = ((u - cx) / fx) ** 2 + ((v - cy) / fy) ** 2 + 1.0
    grid = _PixelGrid(u, u - np.float32(cx), v - np.float32(cy), ray_norm_sq.astype(np.float32))
    for array in grid:
        array.flags.writeable = False
    return grid


@functools.lru_cache(maxsize=8)
def _lateral_offset_table(sigma_px: float, width: int) -> tuple[np.ndarray, int]:
    """Flat-index offsets, one per uint16 value, of a rounded 2-D Gaussian shift.

    The shift is ``(rint(sigma n_v), rint(sigma n_u))`` with independent
    standard normals; its probabilities are tabulated over the 65,536 uint16
    values (shifts rarer than 1/65,536 vanish). Offsets index an image padded
    by ``pad`` on every side, of width ``width + 2 pad``.
    """
    if sigma_px == 0.0:
        return np.zeros(int(_U16_RANGE), np.int32), 1
    reach = int(np.ceil(6.0 * sigma_px)) + 1
    steps = np.arange(-reach, reach + 1)
    pmf_1d = np.diff(special.ndtr((np.arange(-reach, reach + 2) - 0.5) / sigma_px))
    pmf_2d = np.outer(pmf_1d, pmf_1d).ravel()
    edges = np.rint(np.cumsum(np.concatenate([[0.0], pmf_2d])) / pmf_2d.sum() * _U16_RANGE)
    counts = np.diff(edges).astype(np.int64)
    used = counts > 0
    dv, du = (a.ravel()[used] for a in np.meshgrid(steps, steps, indexing="ij"))
    pad = int(max(np.abs(dv).max(), np.abs(du).max(), 1))
    offsets = np.repeat(dv * (width + 2 * pad) + du, counts[used]).astype(np.int32)
    offsets.flags.writeable = False
    return offsets, pad


@functools.lru_cache(maxsize=8)
def _padded_flat_index(height: int, width: int, pad: int) -> np.ndarray:
    """Flat index of each pixel of an (H, W) image inside its copy padded by ``pad``."""
    rows = np.arange(pad, height + pad)[:, None] * (width + 2 * pad)
    index = (rows + np.arange(pad, width + pad)).astype(np.int32)
    index.flags.writeable = False
    return index


def _gather_padded(
    image: np.ndarray, pad: int, index: np.ndarray, padded: np.ndarray, out: np.ndarray
) -> np.ndarray:
    """``out = padded(image).flat[index]``; the border replicates the edge pixels."""
    cv2.copyMakeBorder(image, pad, pad, pad, pad, cv2.BORDER_REPLICATE, dst=padded)
    return padded.take(index, out=out)


def _lit_by_projector(
    z: np.ndarray, valid: np.ndarray, u: np.ndarray, focal_baseline: np.float32, ws: _Workspace
) -> np.ndarray:
    """Mask of pixels whose surface point the projector (at camera +x) can see.

    In the rectified pair the projector column of camera pixel ``u`` is
    ``u_p = u - d`` with disparity ``d = f b / z``. The projector ray to a
    point sweeps every camera column to its right, and a surface point there
    blocks it exactly when its projector column is not larger. So a pixel is
    lit iff its ``u_p`` is below the minimum ``u_p`` of all pixels to its right
    in the same row. A blocker can sit at most ``max(d) - min(d)`` columns
    away, so that minimum is a sliding-window minimum (a 1-D erosion).
    """
    if not valid.any():
        return valid
    with np.errstate(divide="ignore"):
        disparity = np.divide(focal_baseline, z, out=ws.scratch[0])
    np.copyto(disparity, -np.inf, where=np.logical_not(valid, out=ws.mask))  # blocks nothing
    reach = float(disparity.max()) - float(focal_baseline / z.max())
    window = int(min(np.ceil(reach) + 1, z.shape[1]))
    u_proj = np.subtract(u, disparity, out=disparity)
    to_the_right = ws.scratch[1]
    to_the_right[:, :-1] = u_proj[:, 1:]
    to_the_right[:, -1] = np.inf
    min_right = cv2.erode(
        to_the_right,
        np.ones((1, window), dtype=np.uint8),
        dst=ws.scratch[2],
        anchor=(0, 0),
        borderType=cv2.BORDER_CONSTANT,
        borderValue=np.inf,
    )
    return np.less(u_proj, min_right, out=ws.mask)


def _cos_incidence(
    z: np.ndarray, fx: float, fy: float, grid: _PixelGrid, ws: _Workspace
) -> np.ndarray:
    """Cosine of the angle between the surface normal and the viewing ray, per pixel.

    With ``r = (x, y, 1)`` the ray of a pixel and ``P = z r`` its point, the
    normal ``dP/du x dP/dv`` is proportional to ``n = (-a, -c, a x + c y + z)``
    with ``a = fx dz/du`` and ``c = fy dz/dv``, and ``n . r = z``. Each depth
    derivative is the one-sided difference of smaller magnitude, so pixels next
    to a depth jump (or a missing pixel, which reads 0) keep their own
    surface's normal. Missing pixels give 0 or NaN. Returns ``ws.scratch[0]``.
    """
    # An infinite border makes the outward difference at the image edge never the smaller one.
    padded = cv2.copyMakeBorder(z, 1, 1, 1, 1, cv2.BORDER_CONSTANT, dst=ws.padded_inf, value=np.inf)
    dz_du = _smaller_difference(padded[1:-1, 2:], padded[1:-1, 1:-1], padded[1:-1, :-2], ws, 0)
    dz_dv = _smaller_difference(padded[2:, 1:-1], padded[1:-1, 1:-1], padded[:-2, 1:-1], ws, 1)
    normal_z = np.multiply(dz_du, grid.u_centred, out=ws.scratch[2])
    term = np.multiply(dz_dv, grid.v_centred, out=ws.scratch[3])
    normal_z += term
    normal_z += z
    normal_z *= normal_z
    dz_du *= np.float32(fx)
    dz_du *= dz_du
    dz_dv *= np.float32(fy)
    dz_dv *= dz_dv
    normal_z += dz_du
    normal_z += dz_dv
    normal_z *= grid.ray_norm_sq
    np.sqrt(normal_z, out=normal_z)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.divide(z, normal_z, out=ws.scratch[0])


def _smaller_difference(
    after: np.ndarray, here: np.ndarray, before: np.ndarray, ws: _Workspace, slot: int
) -> np.ndarray:
    """Of ``after - here`` and ``here - before``, the one of smaller magnitude, per pixel.

    Writes into ``ws.scratch[slot]`` (slot 0 or 1), using ``ws.scratch[2:5]`` and a mask.
    """
    forward = np.subtract(after, here, out=ws.scratch[2])
    backward = np.subtract(here, before, out=ws.scratch[slot])
    forward_size = np.abs(forward, out=ws.scratch[3])
    backward_size = np.abs(backward, out=ws.scratch[4])
    forward_smaller = np.less(forward_size, backward_size, out=ws.mask2)
    np.copyto(backward, forward, where=forward_smaller)
    return backward
