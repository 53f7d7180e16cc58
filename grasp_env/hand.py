"""The parallel-jaw hand and its grasp rule, in one place (numpy only, no simulator).

Every part of the project that asks "where do the fingers go, how wide must the hand open,
is it too wide" asks this module: the env's pose and refusal
(:mod:`grasp_env.geometry.grasp_pose`, :mod:`grasp_env.env`), the grasp hints
(:mod:`grasp_env.objects.grasp_hints`), the search agents' finger clearance
(``agents.search.clearance``) and the CNN's crops (``agents.perception.crops``). The agents'
numba kernel for the same rule is :mod:`grasp_env.hand_kernel`; a test holds it to the
numpy reference here.

The rule, for an image rectangle ``[cx, cy, angle, width, height]``:

- **surface**: the grasped surface's height is the :data:`SURFACE_PERCENTILE` percentile of
  the heights under the rectangle's central strip (:data:`CENTRAL_STRIP` of it, sampled on a
  :data:`SAMPLES` grid, each sample read at the nearest pixel, :func:`strip_pixels`);
- **grasp height**: the pad centres go :attr:`HandGeometry.grasp_depth` below it, never
  below the pad floor (:meth:`HandGeometry.grasp_height`);
- **opening**: the rectangle's width at that height in metres; the jaws open
  :attr:`HandGeometry.opening_margin` wider, at most fully (:meth:`HandGeometry.half_opening`);
- **too wide**: an opening beyond :attr:`HandGeometry.max_opening` (:meth:`HandGeometry.too_wide`);
- **footprints**: the open pads' centres stand :meth:`HandGeometry.pad_reach` either side of
  the grasp centre along the closing axis, the palm's box over the centre.

A hand is data: the robot reads it from its model (``Robot.hand``) and the env publishes it
(``env.unwrapped.hand``, ``info["hand"]`` as :meth:`HandGeometry.as_dict`).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

# The grasp rule's default numbers (the gantry gripper's; a hand may set its own).
GRASP_DEPTH = 0.02  # pad centres go this far below the surface the jaws close around ...
PAD_FLOOR_CLEARANCE = 0.002  # ... but the pad bottoms stay this far above the table
OPENING_MARGIN = 0.01  # the jaws open this much wider than the grasp asks

# The grasp surface is the top of what lies under the rectangle's central strip: a high
# percentile of the heights of the samples is robust to Kinect speckle but still finds
# thin tops.
SURFACE_PERCENTILE = 90.0
# Fraction of the rectangle (along, across the closing axis) searched for the surface.
CENTRAL_STRIP = (0.5, 0.8)
SAMPLES = (15, 9)


@dataclass(frozen=True)
class HandGeometry:
    """A parallel-jaw hand's sizes (metres) and its grasp rule.

    The hand's frame is its tool centre point (TCP): the point midway between the pad
    centres, z up, the jaws closing along x.

    Attributes:
        max_opening: Distance between the pads' inner faces when fully open.
        pad_thickness: Pad extent along the closing direction.
        pad_length: Pad extent across the closing direction (the rectangle's ``height``).
        pad_height: Pad extent along the vertical.
        palm_height: Height of the palm's centre above the TCP (the palm collides, so a
            grasp that lowers it onto the object is blocked).
        palm_half_size: The palm box's half sizes: along the closing direction, across it,
            vertical.
        grasp_depth: The pad centres go this far below the surface the jaws close around ...
        pad_floor_clearance: ... but the pad bottoms stay this far above the table.
        opening_margin: The jaws open this much wider than the grasp asks.
    """

    max_opening: float
    pad_thickness: float
    pad_length: float
    pad_height: float
    palm_height: float
    palm_half_size: tuple[float, float, float]
    grasp_depth: float = GRASP_DEPTH
    pad_floor_clearance: float = PAD_FLOOR_CLEARANCE
    opening_margin: float = OPENING_MARGIN

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            values = value if isinstance(value, tuple) else (value,)
            if f.name == "palm_half_size" and len(values) != 3:
                raise ValueError(f"HandGeometry.palm_half_size must be 3 numbers, got {value!r}")
            for v in values:
                if isinstance(v, bool) or not isinstance(v, int | float) or not np.isfinite(v) \
                        or v < 0:
                    raise ValueError(f"HandGeometry.{f.name} must be finite numbers >= 0 "
                                     f"metres, got {value!r}")
        if self.max_opening <= 0 or self.pad_length <= 0 or self.pad_height <= 0:
            raise ValueError("HandGeometry: max_opening, pad_length and pad_height must be > 0")

    @classmethod
    def from_dict(cls, values) -> HandGeometry:
        """The hand :meth:`as_dict` wrote (``info["hand"]``, a results or weight file's).

        Raises:
            ValueError: if ``values`` is not such a mapping.
        """
        if isinstance(values, HandGeometry):
            return values
        names = {f.name for f in fields(cls)}
        if not isinstance(values, dict) or not set(values) <= names \
                or not {"max_opening", "pad_thickness", "pad_length", "pad_height",
                        "palm_height", "palm_half_size"} <= set(values):
            raise ValueError(f"a hand must be a HandGeometry or a mapping of {sorted(names)} "
                             f"(metres), got {values!r}")
        palm = values["palm_half_size"]
        try:
            palm = tuple(float(v) for v in palm)
        except TypeError:
            raise ValueError(f"HandGeometry.palm_half_size must be 3 numbers, got {palm!r}") \
                from None
        return cls(**{**values, "palm_half_size": palm})

    def as_dict(self) -> dict:
        """The hand as plain numbers (metres): what ``info["hand"]`` and the files record."""
        out = {f.name: getattr(self, f.name) for f in fields(self)}
        out["palm_half_size"] = [float(v) for v in self.palm_half_size]
        return {k: (float(v) if not isinstance(v, list) else v) for k, v in out.items()}

    @property
    def jaw_clearance(self) -> float:
        """Distance from the TCP to each open pad's inner face."""
        return self.max_opening / 2

    @property
    def pad_floor(self) -> float:
        """Lowest height of the pad centres above the table."""
        return self.pad_height / 2 + self.pad_floor_clearance

    @property
    def footprint_reach(self) -> float:
        """How far (metres, on the table) the open hand's footprint (pads and palm)
        reaches from the grasp centre."""
        return float(max(np.hypot(self.max_opening / 2 + self.pad_thickness,
                                  self.pad_length / 2),
                         np.hypot(*self.palm_half_size[:2])))

    def too_wide(self, opening):
        """Whether a grasp of ``opening`` (metres; a number or an array) is wider than the
        jaws open: the env refuses it (``too_wide``)."""
        return np.asarray(opening) > self.max_opening

    def half_opening(self, opening):
        """How far each open pad's inner face stands from the TCP when the jaws open for a
        grasp of ``opening`` (metres): :attr:`opening_margin` wider, at most fully open."""
        return np.minimum(0.5 * (np.asarray(opening) + self.opening_margin), self.max_opening / 2)

    def pad_reach(self, opening):
        """How far each open pad's centre stands from the TCP along the closing axis for a
        grasp of ``opening``: the pads' footprints are centred there."""
        return self.half_opening(opening) + 0.5 * self.pad_thickness

    def grasp_height(self, surface_z, table_z: float = 0.0):
        """Height of the pad centres (the TCP) for a grasp whose jaws close around
        ``surface_z`` (a number or an array of them)."""
        return np.maximum(np.asarray(surface_z) - self.grasp_depth, table_z + self.pad_floor)

    def finger_footprints(self, centre, axis, opening) -> dict:
        """Where the open hand stands on the table for a grasp at ``centre`` (2 numbers,
        metres) closing along the unit ``axis`` with ``opening``: boxes as
        ``(centre, axis, extent along, extent across)`` for ``"pads"`` (two) and
        ``"palm"``."""
        centre, axis = np.asarray(centre, np.float64), np.asarray(axis, np.float64)
        reach = float(self.pad_reach(opening))
        pad = (self.pad_thickness, self.pad_length)
        return {"pads": [(centre + side * reach * axis, axis, *pad) for side in (-1.0, 1.0)],
                "palm": (centre, axis, 2 * self.palm_half_size[0], 2 * self.palm_half_size[1])}


def strip_points(centre, along, width: float, height: float, fractions=CENTRAL_STRIP,
                 samples=SAMPLES) -> np.ndarray:
    """``(n, 2)`` points of a ``samples`` grid spanning ``fractions`` of a rectangle of
    ``width`` along the unit vector ``along`` and ``height`` across it, about ``centre``:
    the points whose surface the rule reads (in pixels for an image; the grasp hints use
    the same strip in metres on the object)."""
    across = np.array([-along[1], along[0]])
    s = np.linspace(-0.5, 0.5, samples[0]) * width * fractions[0]
    t = np.linspace(-0.5, 0.5, samples[1]) * height * fractions[1]
    grid = s[:, None, None] * along + t[None, :, None] * across
    return grid.reshape(-1, 2) + np.asarray(centre, dtype=np.float64)


def strip_pixels(rectangle) -> np.ndarray:
    """``(n, 2)`` integer pixels ``(x, y)`` of a rectangle's strip samples, each rounded to
    its nearest pixel (``np.rint``)."""
    cx, cy, angle, width, height = (float(v) for v in rectangle)
    along = np.array([np.cos(angle), -np.sin(angle)])  # rectangles.closing_direction
    return np.rint(strip_points((cx, cy), along, width, height)).astype(int)


def strip_percentile(values, mask=None, percentile: float = SURFACE_PERCENTILE):
    """The rule's percentile of ``values`` (numpy's linear rule): of a 1-D array, or of
    each row's ``mask``-ed values of a 2-D one.

    An empty strip (no values; a row with none masked) has no surface to read: NaN, as
    :func:`strip_surface` and the kernel's ``percentile`` give. Its callers take NaN as no
    grasp there: a grasp hint whose strip reads NaN does not fit (the height it was cut at
    is never within a step of NaN), an image rectangle without a surface has no depth.
    """
    values = np.asarray(values)
    if mask is None:
        if not values.shape[-1]:
            return np.full(values.shape[:-1], np.nan)[()]
        return np.percentile(values, percentile, axis=-1)
    count = np.maximum(mask.sum(axis=1), 1)
    ordered = np.sort(np.where(mask, values, np.inf), axis=1)
    ordered[~mask.any(axis=1)] = np.nan  # an empty row: NaN, not inf - inf
    position = (count - 1) * percentile / 100
    below = np.floor(position).astype(int)
    above = np.minimum(below + 1, count - 1)
    rows = np.arange(len(values))
    low, high = ordered[rows, below], ordered[rows, above]
    return low + (high - low) * (position - below)


def strip_surface(image, rectangle, origin=(0, 0), floor: float = -np.inf,
                  percentile: float = SURFACE_PERCENTILE) -> float:
    """The rule's surface read off an image: the ``percentile`` of ``image``'s values at
    the rectangle's strip pixels (rounded in the whole frame, of which ``image`` starts at
    integer ``origin``), counting values that are finite and above ``floor``; NaN where
    there is none. The numpy reference of :func:`grasp_env.hand_kernel.strip_surface`."""
    pixels = strip_pixels(np.asarray(rectangle, np.float64) + [origin[0], origin[1], 0, 0, 0])
    pixels = pixels - np.asarray(origin, int)
    rows, cols = image.shape
    inside = (pixels[:, 0] >= 0) & (pixels[:, 0] < cols) & (pixels[:, 1] >= 0) \
        & (pixels[:, 1] < rows)
    values = image[pixels[inside, 1], pixels[inside, 0]].astype(np.float64)
    values = values[np.isfinite(values) & (values > floor)]
    return float(np.percentile(values, percentile)) if len(values) else float("nan")
