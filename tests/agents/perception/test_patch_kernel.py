"""agents.perception.patch_kernel: the compiled sampling, copying and normalisation loops."""

import numpy as np

from agents.perception import patch_kernel
from agents.perception.patch_kernel import PATCH, PIXELS, copy_windows, sample_patches
from agents.perception.patches import normalize_patches, patch_features
from agents.perception.spec import FEATURE_DIM

HEIGHT, WIDTH = 50, 70


def linear_source():
    """An (H, W, 8) map whose channels are affine in (x, y): bilinear sampling is exact."""
    y, x = np.mgrid[0:HEIGHT, 0:WIDTH].astype(np.float32)
    planes = [x / WIDTH, y / HEIGHT, (x + 2 * y) / 200, 1.0 + 0.002 * x,
              0.1 + 0 * x, -0.2 + 0 * x, 0.97 + 0 * x, 1.0 + 0 * x]
    return np.ascontiguousarray(np.stack(planes, axis=2).astype(np.float32))


def expected_raw(x, y):
    """The 7 raw channels of linear_source at points (x, y)."""
    return np.stack([x / WIDTH, y / HEIGHT, (x + 2 * y) / 200, 1.0 + 0.002 * x,
                     np.full_like(x, 0.1), np.full_like(x, -0.2), np.full_like(x, 0.97)])


def run_sampler(source, geometry, normalise=False):
    out = np.full((len(geometry), FEATURE_DIM), np.nan, np.float32)
    sample_patches(source, np.asarray(geometry, np.float64), np.arange(len(geometry)), out,
                   np.float32(0.5), normalise, 0.05, np.float32(128 / 255), np.float32(4.0),
                   np.float32(50.0))
    return out.reshape(len(geometry), 7, PATCH, PATCH)


def test_sample_patches_is_exact_bilinear_on_an_affine_map():
    # Patch x along (cos 0.4, -sin 0.4) at 0.8 px per patch pixel, y across at 0.6 px.
    d = np.array([np.cos(0.4), -np.sin(0.4)])
    n = np.array([-d[1], d[0]])
    first = np.array([20.3, 12.7])
    geometry = [[*first, *(0.8 * d), *(0.6 * n)]]
    patch = run_sampler(linear_source(), geometry)[0]
    j, i = np.mgrid[0:PATCH, 0:PATCH]
    points = first + i[..., None] * 0.8 * d + j[..., None] * 0.6 * n
    np.testing.assert_allclose(patch, expected_raw(points[..., 0], points[..., 1]), atol=2e-6)


def test_sample_patches_reads_zero_outside_and_drops_unsupported_depth():
    source = linear_source()
    # Patch pixel (i, j) at (i - 12, 10 + j): columns i < 12 lie left of the map.
    patch = run_sampler(source, [[-12.0, 10.0, 1.0, 0.0, 0.0, 1.0]])[0]
    assert np.all(patch[:, :, :11] == 0.0)  # whole taps outside
    inside = patch[:, :, 13:]
    np.testing.assert_allclose(inside[3], np.broadcast_to(1.0 + 0.002 * np.arange(1, 12),
                                                          inside[3].shape), atol=1e-6)
    # At x = -0.5 half the bilinear support is outside: colour halves, depth and normals
    # are divided by the support (normalised convolution).
    half = run_sampler(source, [[-0.5, 10.0, 1.0, 0.0, 0.0, 1.0]])[0]
    np.testing.assert_allclose(half[1, :, 0], 0.5 * (10 + np.arange(PATCH)) / HEIGHT,
                               atol=1e-6)
    np.testing.assert_allclose(half[3, :, 0], 1.0, atol=1e-6)
    np.testing.assert_allclose(half[6, :, 0], 0.97, atol=1e-6)
    # Below half support, depth and normals read 0.
    quarter = run_sampler(source, [[-0.75, 10.0, 1.0, 0.0, 0.0, 1.0]])[0]
    assert np.all(quarter[3:, :, 0] == 0.0)


def test_sample_patches_normalises_like_normalize_patches():
    rng = np.random.default_rng(0)
    source = rng.random((HEIGHT, WIDTH, 8), dtype=np.float32)
    source[..., 7] = 1.0
    source[..., 3] += 0.5
    geometry = [[10.0, 8.0, 0.9, 0.3, -0.3, 0.9], [30.0, 20.0, 0.5, 0.0, 0.0, 0.5]]
    raw = run_sampler(source, geometry)
    normalised = run_sampler(source, geometry, normalise=True)
    np.testing.assert_allclose(normalised.reshape(2, -1), normalize_patches(raw), atol=2e-5)


def test_copy_windows_copies_the_window_and_normalises_it():
    rng = np.random.default_rng(1)
    grids = rng.random((7, 40, 60), dtype=np.float32)
    grids[3] += 0.5  # valid depth
    starts = np.array([[0, 0], [16, 36], [5, 7]], dtype=np.int64)
    rows = np.array([2, 0, 1])  # written out of order
    out = np.full((3, FEATURE_DIM), np.nan, np.float32)
    shapes = np.array([[40, 60]], dtype=np.int64)
    offsets, group_of = np.zeros(1, np.int64), np.zeros(3, np.int64)
    copy_windows(grids.reshape(-1), offsets, shapes, group_of, starts, rows, out, False, 0.05,
                 np.float32(50.0))
    for k, (r0, c0) in enumerate(starts):
        window = grids[:, r0:r0 + PATCH, c0:c0 + PATCH]
        np.testing.assert_array_equal(out[rows[k]].reshape(7, PATCH, PATCH), window)
    normalised = out.copy()
    copy_windows(grids.reshape(-1), offsets, shapes, group_of, starts, rows, normalised, True,
                 0.05, np.float32(50.0))
    expected = normalize_patches(out.reshape(3, 7, PATCH, PATCH))
    expected[:, PIXELS:3 * PIXELS] = out[:, PIXELS:3 * PIXELS]  # U, V: normalised on the grid
    np.testing.assert_allclose(normalised, expected, atol=2e-5)


def test_split_and_unsplit_batches_agree(monkeypatch):
    """Small batches run on the calling thread, large ones split over the scoring workers."""
    rng = np.random.default_rng(2)
    channels = rng.random((80, 120, 7), dtype=np.float32)
    dense = np.column_stack([rng.uniform(20, 100, 60), rng.uniform(20, 60, 60),
                             np.full(60, 0.4), np.full(60, 30.0), np.full(60, 20.0)])
    sparse = np.array([[10.0, 10.0, 1.0, 10.0, 8.0], [110.0, 70.0, 1.0, 10.0, 8.0]])
    rectangles = np.vstack([dense, sparse])
    outputs = {}
    for threshold in (0, 10**12):  # everything split / nothing split
        monkeypatch.setattr(patch_kernel, "PARALLEL_MIN_SAMPLES", threshold)
        outputs[threshold] = [patch_features(channels, rectangles, fast=fast)
                              for fast in (False, True)]
    for parallel, serial in zip(outputs[0], outputs[10**12], strict=True):
        np.testing.assert_array_equal(parallel, serial)


def test_covered_spans_are_the_columns_the_windows_read():
    rng = np.random.default_rng(3)
    shapes = np.array([[60, 50], [40, 70]], dtype=np.int64)
    first_row = np.array([0, 60], dtype=np.int64)
    group_of = np.repeat([0, 1], 20)
    starts = np.column_stack([
        np.concatenate([rng.integers(0, 60 - PATCH + 1, 20), rng.integers(0, 40 - PATCH + 1, 20)]),
        np.concatenate([rng.integers(0, 50 - PATCH + 1, 20), rng.integers(0, 70 - PATCH + 1, 20)]),
    ]).astype(np.int64)
    spans = patch_kernel.covered_spans(shapes, first_row, group_of, starts)
    assert spans.shape == (100, 2)
    for g in range(2):
        read = np.zeros(shapes[g], bool)
        for r0, c0 in starts[group_of == g]:
            read[r0:r0 + PATCH, c0:c0 + PATCH] = True
        for r in range(shapes[g, 0]):
            low, high = spans[first_row[g] + r]
            columns = np.flatnonzero(read[r])
            if len(columns) == 0:
                assert low == high
            else:  # the tightest interval holding every column a window reads
                assert (low, high) == (columns[0], columns[-1] + 1)
