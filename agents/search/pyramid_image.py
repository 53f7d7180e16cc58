"""Gaussian image pyramid of an RGB-D patch image (the paper's eq. 2).

Each layer halves the previous one with ``cv2.pyrDown``: a separable
``[1, 4, 6, 4, 1] / 16`` binomial filter, then every second pixel. Output pixel
``i`` is centred on input pixel ``2 i`` (eq. 2: ``I_l(i) = sum w(m) I_{l-1}(2 i + m)``),
so a layer-0 coordinate ``u`` sits at ``u / 2^j`` in layer ``j`` and the layer's
pinhole is ``f / 2^j``, ``c / 2^j``. (The pixel-area mapping ``(u + 0.5) / 2^j - 0.5``
belongs to 2x2 box averaging and would shift every layer by a quarter pixel or more;
a test measures the convention on a blob.)

Depth has holes (0 = no reading): it is filtered with validity weights so
that holes do not drag depths towards zero (:mod:`agents.perception.downsampling`, which
the CNN's training shares).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import cv2
import numpy as np

from agents.perception.channels import channel_map
from agents.perception.downsampling import MIN_VALID_WEIGHT, pyr_down_depth
from agents.stages import timed

__all__ = ["MIN_VALID_WEIGHT", "ImageLayer", "build_pyramid", "crop_layer", "down_layer",
           "pyr_down_depth"]


@dataclass(eq=False)
class ImageLayer:
    """One layer of the pyramid of a patch image cropped from the observation.

    Attributes:
        rgb: ``(h, w, 3)`` uint8.
        depth: ``(h, w)`` float32 metres, 0 = no reading.
        intrinsics: ``(3, 3)`` pinhole of this layer's pixels (crop offset and scale applied).
        level: Pyramid level ``j`` (0 = full resolution).
        offset: ``(x, y)`` of the patch image's top-left pixel in the full observation.
        context: The larger layer of the same level this one was cut from (the whole
            observation for level 0), or None: an evaluator of rectangles reads around a
            rectangle what lies beyond the patch image (see :meth:`widest`).
    """

    rgb: np.ndarray
    depth: np.ndarray
    intrinsics: np.ndarray
    level: int = 0
    offset: tuple[int, int] = (0, 0)
    context: ImageLayer | None = field(default=None, repr=False)

    def widest(self) -> ImageLayer:
        """The largest layer of this level around this one: its context, else itself."""
        return self if self.context is None else self.context

    @property
    def scale(self) -> float:
        """``2^-level``: layer pixels per full-resolution pixel."""
        return 2.0**-self.level

    @property
    def anchor(self) -> tuple[float, float]:
        """Pixel (0, 0) of this layer in the whole observation's layer ``level``
        (``offset / 2^level``): the ``origin`` its patch grids are anchored to, so a rectangle
        gets the same features from any crop of the layer that holds its context."""
        factor = 2.0**-self.level
        return (self.offset[0] * factor, self.offset[1] * factor)

    @cached_property
    def channels(self) -> np.ndarray:
        """``(h, w, 7)`` float32 feature channels, computed on first use and then kept."""
        return timed("channel maps", channel_map, self.rgb, self.depth,
                     self.intrinsics.astype(np.float32))

    def crop(self, x0: int, y0: int, x1: int, y1: int) -> ImageLayer:
        """Sub-image inside inclusive layer-pixel bounds (clipped), same level and geometry."""
        rows, cols = self.depth.shape
        x0, y0 = max(int(x0), 0), max(int(y0), 0)
        x1, y1 = min(int(x1), cols - 1), min(int(y1), rows - 1)
        if x1 < x0 or y1 < y0:
            raise ValueError(f"crop ({x0}, {y0}, {x1}, {y1}) misses the {cols} x {rows} layer")
        k = self.intrinsics.copy()
        k[0, 2] -= x0
        k[1, 2] -= y0
        factor = 2**self.level
        return ImageLayer(
            rgb=np.ascontiguousarray(self.rgb[y0 : y1 + 1, x0 : x1 + 1]),
            depth=np.ascontiguousarray(self.depth[y0 : y1 + 1, x0 : x1 + 1]),
            intrinsics=k,
            level=self.level,
            offset=(self.offset[0] + x0 * factor, self.offset[1] + y0 * factor),
            context=self.widest(),
        )

    def to_image(self, rectangles) -> np.ndarray:
        """Rectangles ``(..., 5)`` in this layer's pixels -> full-observation pixels."""
        r = np.array(rectangles, dtype=np.float64)
        factor = 2.0**self.level
        r[..., 0] = r[..., 0] * factor + self.offset[0]
        r[..., 1] = r[..., 1] * factor + self.offset[1]
        r[..., 3:5] *= factor
        return r

    def from_image(self, rectangles) -> np.ndarray:
        """Rectangles ``(..., 5)`` in full-observation pixels -> this layer's pixels."""
        r = np.array(rectangles, dtype=np.float64)
        factor = 2.0**-self.level
        r[..., 0] = (r[..., 0] - self.offset[0]) * factor
        r[..., 1] = (r[..., 1] - self.offset[1]) * factor
        r[..., 3:5] *= factor
        return r


def crop_layer(rgb, depth, intrinsics, bounds) -> ImageLayer:
    """Level-0 layer of the patch image inside inclusive ``bounds = (x0, y0, x1, y1)``."""
    x0, y0, x1, y1 = (int(b) for b in bounds)
    k = np.array(intrinsics, dtype=np.float64)
    k[0, 2] -= x0
    k[1, 2] -= y0
    return ImageLayer(
        rgb=np.ascontiguousarray(rgb[y0 : y1 + 1, x0 : x1 + 1]),
        depth=np.ascontiguousarray(depth[y0 : y1 + 1, x0 : x1 + 1], dtype=np.float32),
        intrinsics=k,
        level=0,
        offset=(x0, y0),
        context=ImageLayer(rgb, depth, np.array(intrinsics, dtype=np.float64)),
    )


def down_layer(layer: ImageLayer) -> ImageLayer:
    """The next (coarser) layer."""
    k = layer.intrinsics.copy()
    k[:2] /= 2.0  # f / 2 and c / 2: pyrDown keeps every second pixel, starting at 0
    return ImageLayer(
        rgb=cv2.pyrDown(layer.rgb),
        depth=pyr_down_depth(layer.depth),
        intrinsics=k,
        level=layer.level + 1,
        offset=layer.offset,
    )


def build_pyramid(base: ImageLayer, levels: int) -> list[ImageLayer]:
    """``[layer 0, layer 1, ..., layer levels-1]`` starting from ``base``.

    Raises:
        ValueError: ``levels < 1``, or the top layer would be smaller than 2 x 2 pixels.
    """
    if int(levels) != levels or levels < 1:
        raise ValueError(f"pyramid levels must be an integer >= 1, got {levels!r}")
    rows, cols = base.depth.shape
    if min(rows, cols) / 2 ** (levels - 1) < 2:
        raise ValueError(
            f"a {levels}-layer pyramid needs a patch image of at least {2**levels} pixels a "
            f"side, got {cols} x {rows}"
        )
    layers = [base]
    for _ in range(levels - 1):
        layers.append(down_layer(layers[-1]))
    return layers
