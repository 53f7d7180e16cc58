"""agents.perception.fast_patches: the fast batch path against the reference path."""

import numpy as np
import pytest

import agents.perception.fast_patches as fast_patches
from agents.perception.patches import patch_features
from agents.perception.spec import DEPTH_CHANNEL, FEATURE_DIM
from tests.agents.perception.channel_maps import smooth_channels

pytestmark = pytest.mark.slow  # every test here takes seconds: the slow tier (-m slow)


def batch(rng, per_group, spread):
    """12 (angle, size) groups of ``per_group`` rectangles spread over ``spread`` pixels."""
    parts = []
    for angle in (-1.2, -0.3, 0.0, 0.7):
        for width, height in ((10.0, 5.0), (36.0, 28.0), (64.0, 28.0)):
            centre = rng.uniform(0, 160, (per_group, 2)) * spread / 160 + rng.uniform(-20, 100)
            parts.append(np.column_stack([centre, np.full(per_group, angle),
                                          np.full(per_group, width), np.full(per_group, height)]))
    return np.concatenate(parts)[rng.permutation(12 * per_group)]


@pytest.mark.parametrize("per_group, spread", [(200, 30.0), (6, 80.0), (40, 200.0)])
def test_fast_path_matches_reference_on_dense_and_sparse_groups(per_group, spread):
    # Dense groups (many rectangles close together) take the grid path, sparse ones (few,
    # spread wide) the point path; mixed sizes give several blurs; some reach outside.
    rng = np.random.default_rng(13)
    layer = smooth_channels(rng, 120, 160)
    layer[rng.random(layer.shape[:2]) < 0.05, DEPTH_CHANNEL] = 0.0  # holes
    rects = batch(rng, per_group, spread)
    reference = patch_features(layer, rects)
    buffer = np.full((len(rects), FEATURE_DIM), np.nan, np.float32)
    fast = patch_features(layer, rects, out=buffer, fast=True)
    assert fast is buffer and np.all(np.isfinite(fast))
    np.testing.assert_allclose(fast, reference, rtol=1e-5, atol=5e-4)
    wrong = patch_features(layer, rects[:, [1, 0, 2, 3, 4]], fast=True)  # the test can fail
    assert np.abs(wrong - reference).max() > 0.1




def corners_batch(rng, per_group, spread):
    """Every group's rectangles at the four corners of a wide box: sparse for any size."""
    del rng, per_group, spread
    corners = np.array([[5.0, 5.0], [155.0, 5.0], [5.0, 115.0], [155.0, 115.0]])
    return np.concatenate([np.column_stack([corners, np.full((4, 3), [angle, w, h])])
                           for angle in (-1.2, 0.0, 0.7)
                           for w, h in ((10.0, 5.0), (36.0, 28.0), (64.0, 28.0))])


@pytest.mark.parametrize("make_batch, path", [(batch, "dense"), (corners_batch, "sparse")])
def test_dense_groups_use_grids_and_sparse_ones_point_sampling(monkeypatch, make_batch, path):
    calls = {"dense": 0, "sparse": 0}
    dense, sparse = fast_patches._dense, fast_patches.sample_patches

    def count_dense(batch_geometry, groups, *rest):
        calls["dense"] += len(groups)
        return dense(batch_geometry, groups, *rest)

    def count_sparse(source, geometry, *rest):
        calls["sparse"] += len(geometry)
        return sparse(source, geometry, *rest)

    monkeypatch.setattr(fast_patches, "_dense", count_dense)
    monkeypatch.setattr(fast_patches, "sample_patches", count_sparse)
    rng = np.random.default_rng(15)
    layer = smooth_channels(rng, 120, 160)
    rects = make_batch(rng, 200, 30.0)
    np.testing.assert_allclose(patch_features(layer, rects, fast=True),
                               patch_features(layer, rects), rtol=1e-5, atol=5e-4)
    other = "sparse" if path == "dense" else "dense"
    assert calls[path] > 0 and calls[other] == 0
