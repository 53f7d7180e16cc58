"""One Gaussian-pyramid step of an RGB-D image (the paper's eq. 2), holes in the depth kept.

``cv2.pyrDown`` filters with the separable ``[1, 4, 6, 4, 1] / 16`` binomial and keeps
every second pixel, so output pixel ``i`` is centred on input pixel ``2 i``: a coordinate
``u`` becomes ``u / 2`` and the pinhole ``f / 2``, ``c / 2``. Depth has holes (0 = no
reading): it is filtered with validity weights so that holes do not drag depths towards 0.
The search's pyramid (:mod:`agents.search.pyramid_image`) and the CNN's training on
pyramid layers (:mod:`agents.learning.cnn_training`) both downsample with these.
"""

from __future__ import annotations

import cv2
import numpy as np

# A downsampled depth pixel whose filter support is less than this valid is a hole.
MIN_VALID_WEIGHT = 0.25


def pyr_down_depth(depth: np.ndarray) -> np.ndarray:
    """``cv2.pyrDown`` of a depth image, ignoring missing (0 or non-finite) readings."""
    depth = np.asarray(depth, dtype=np.float32)
    valid = (np.isfinite(depth) & (depth > 0)).astype(np.float32)
    weighted = cv2.pyrDown(np.where(valid > 0, depth, 0.0).astype(np.float32))
    weight = cv2.pyrDown(valid)
    out = np.zeros_like(weighted)
    ok = weight >= MIN_VALID_WEIGHT
    out[ok] = weighted[ok] / weight[ok]
    return out


def down_observation(observation: dict) -> dict:
    """The next (coarser) layer of an observation dict (``rgb``, ``depth``, ``intrinsics``)."""
    k = np.array(observation["intrinsics"], dtype=np.float64)
    k[:2] /= 2.0  # f / 2 and c / 2: pyrDown keeps every second pixel, starting at 0
    return {"rgb": cv2.pyrDown(np.ascontiguousarray(observation["rgb"])),
            "depth": pyr_down_depth(observation["depth"]), "intrinsics": k}
