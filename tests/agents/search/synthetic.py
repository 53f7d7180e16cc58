"""Synthetic observations and analytic evaluators for the search tests."""

import numpy as np

from grasp_env.geometry.rectangles import wrap_angle

KINECT = np.array([[525.0, 0.0, 319.5], [0.0, 525.0, 239.5], [0.0, 0.0, 1.0]], dtype=np.float32)


def table_depth(distance=0.8, tilt=(0.02, -0.01), shape=(480, 640)):
    """Planar depth of a table ``distance`` metres away, slightly tilted (dz/dx, dz/dy)."""
    rows, cols = shape
    fx, fy, cx, cy = KINECT[0, 0], KINECT[1, 1], KINECT[0, 2], KINECT[1, 2]
    u, v = np.meshgrid(np.arange(cols), np.arange(rows))
    # Plane z = distance + tx * x + ty * y with x = z (u - cx) / fx, y = z (v - cy) / fy.
    denominator = 1.0 - tilt[0] * (u - cx) / fx - tilt[1] * (v - cy) / fy
    return (distance / denominator).astype(np.float32)


def observation(box=(260, 200, 330, 250), box_height=0.04, noise=0.0015, seed=0,
                holes=0.02):
    """Table plus one raised box (inclusive pixel bounds x0, y0, x1, y1), Kinect-like noise."""
    rng = np.random.default_rng(seed)
    depth = table_depth()
    x0, y0, x1, y1 = box
    depth[y0 : y1 + 1, x0 : x1 + 1] -= box_height
    depth += rng.normal(0.0, noise, depth.shape).astype(np.float32)
    depth[rng.random(depth.shape) < holes] = 0.0
    rgb = rng.integers(0, 255, (*depth.shape, 3), dtype=np.uint8)
    return {"rgb": rgb, "depth": depth, "intrinsics": KINECT.copy()}


class BumpEvaluator:
    """Smooth separable bump in full-image coordinates, maximal at ``target``.

    Undoes the search layer's scale and crop (the observation's ``"layer"``, see
    :mod:`agents.search.scoring`) and records every call as ``(level, rectangles in the
    pixels of the search's window)``.
    """

    def __init__(self, target, centre_sigma=40.0, angle_sigma=0.5, size_sigma=20.0):
        self.target = np.asarray(target, dtype=np.float64)
        self.centre_sigma = centre_sigma
        self.angle_sigma = angle_sigma
        self.size_sigma = size_sigma
        self.calls = []

    def full_resolution_score(self, rectangles):
        r = np.asarray(rectangles, dtype=np.float64)
        t = self.target
        centre = ((r[:, 0] - t[0]) ** 2 + (r[:, 1] - t[1]) ** 2) / self.centre_sigma**2
        angle = (wrap_angle(r[:, 2] - t[2]) / self.angle_sigma) ** 2
        size = ((r[:, 3] - t[3]) ** 2 + (r[:, 4] - t[4]) ** 2) / self.size_sigma**2
        return 20.0 * np.exp(-0.5 * (centre + angle + size))

    def score_rectangles(self, observation, rectangles):
        layer, window = observation["layer"], observation["window"]
        image = layer.to_image(rectangles)
        self.calls.append((layer.level, window.from_image(image)))
        return self.full_resolution_score(image)


def grid_rectangles(area, step, alpha, sizes):
    """All global-grid rectangles of an inclusive area, built independently of the package."""
    x0, y0, x1, y1 = area
    xs = np.arange(x0, x1 + 1, step)
    ys = np.arange(y0, y1 + 1, step)
    angles = wrap_angle(np.deg2rad(np.arange(0.0, 180.0, alpha)))
    sizes = np.asarray(sizes, dtype=np.float64)
    cx, cy, a, s = np.meshgrid(xs, ys, angles, np.arange(len(sizes)), indexing="ij")
    return np.stack(
        [cx.ravel(), cy.ravel(), a.ravel(), sizes[s.ravel(), 0], sizes[s.ravel(), 1]], axis=1
    )
