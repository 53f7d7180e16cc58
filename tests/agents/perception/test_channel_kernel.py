"""agents.perception.channel_kernel: the compiled loops of the channel map."""

import numpy as np

from agents.perception.channel_kernel import assemble, weighted_points


def test_weighted_points_deprojects_and_marks_missing_depth():
    depth = np.array([[1.0, 2.0, 0.0], [-1.0, np.nan, np.inf]], dtype=np.float32)
    out = np.full((2, 3, 4), np.nan, np.float32)
    clean = weighted_points(depth, np.float32(2.0), np.float32(4.0), np.float32(1.0),
                            np.float32(0.0), out)
    np.testing.assert_array_equal(clean, [[1.0, 2.0, 0.0], [0.0, 0.0, 0.0]])
    np.testing.assert_array_equal(out[..., 3], [[1, 1, 0], [0, 0, 0]])
    # (z (u - cx) / fx, z (v - cy) / fy, z) at (v, u) = (0, 1): (0, 0, 2).
    np.testing.assert_array_equal(out[0, 1, :3], [0.0, 0.0, 2.0])
    np.testing.assert_array_equal(out[0, 0, :3], [-0.5, 0.0, 1.0])
    assert np.all(out[1] == 0.0)  # missing points weigh nothing


def plane_inputs(rows=12, cols=14):
    """Blurred weighted points of the plane z = 1 + 0.1 x seen by a unit pinhole."""
    v, u = np.mgrid[0:rows, 0:cols].astype(np.float32)
    x, y = u - cols / 2, v - rows / 2
    z = np.ones_like(x)
    blurred = np.stack([x, y, z + 0.1 * x, np.ones_like(x)], axis=2).astype(np.float32)
    yuv = np.full((rows, cols, 3), 51, np.uint8)
    return yuv, np.ones((rows, cols), np.float32), blurred


def test_assemble_gives_unit_normals_inside_and_zero_at_the_border():
    yuv, clean, blurred = plane_inputs()
    out = np.full((*clean.shape, 7), np.nan, np.float32)
    assemble(yuv, clean, blurred, 2, np.float32(0.5), out)
    np.testing.assert_allclose(out[..., :3], 0.2)
    inside = out[2:-2, 2:-2, 4:7]
    expected = np.array([0.1, 0.0, -1.0]) / np.linalg.norm([0.1, 0.0, -1.0])  # faces the camera
    np.testing.assert_allclose(inside, np.broadcast_to(expected, inside.shape), atol=1e-6)
    border = np.ones(clean.shape, bool)
    border[2:-2, 2:-2] = False
    assert np.all(out[border][:, 4:7] == 0.0)


def test_assemble_drops_normals_without_support():
    yuv, clean, blurred = plane_inputs()
    blurred[6, 9, 3] = 0.4  # below min_support: it and the pixels 2 away lose their normal
    out = np.empty((*clean.shape, 7), np.float32)
    assemble(yuv, clean, blurred, 2, np.float32(0.5), out)
    for v, u in ((6, 9), (6, 7), (6, 11), (4, 9), (8, 9)):
        assert np.all(out[v, u, 4:7] == 0.0), (v, u)
    assert np.linalg.norm(out[6, 8, 4:7]) > 0.99  # a neighbour that does not use (6, 9)
