"""SparseRows.apply against the dense product, for every kind of row it treats apart."""

import numpy as np
import pytest

from brdf_slices.core.reconstruct import operator


def random_rows(rng, n_rows, n_samples, k):
    """Rows with 0 entries, copies (one entry of weight 1), one scaled entry, all-one weights
    on several entries, and rows longer than MAIN_WIDTH (kept as extras)."""
    idx = rng.integers(0, n_samples, (n_rows, k))
    w = rng.normal(size=(n_rows, k))
    w[rng.random((n_rows, k)) < 0.4] = 0.0
    kind = np.arange(n_rows) % 5
    w[kind == 0] = 0.0
    w[kind == 1, 1:] = 0.0
    w[kind == 1, 0] = 1.0
    w[kind == 2, :2] = 1.0
    return idx, w


@pytest.mark.parametrize("n_c", [1, 2, 3, 4])
@pytest.mark.parametrize("compact", [True, False])
def test_sparse_rows_apply_is_the_dense_product(n_c, compact):
    rng = np.random.default_rng(n_c)
    n_rows, n_samples, k = 700, 90, operator.MAIN_WIDTH + 3
    idx, w = random_rows(rng, n_rows, n_samples, k)
    dense = np.zeros((n_rows, n_samples))
    np.add.at(dense, (np.repeat(np.arange(n_rows), k), idx.ravel()), w.ravel())
    rows = operator.SparseRows(idx, w, compact=compact)
    if compact:
        assert rows.extra_rows.size > 0
    for samples_t in (rng.normal(size=(n_c, n_samples)), rng.normal(size=(n_c, n_samples))):   # the plan reused
        np.testing.assert_allclose(rows.apply(samples_t), samples_t @ dense.T, rtol=0, atol=1e-12)
    copies = np.flatnonzero((np.count_nonzero(w, axis=1) == 1) & (w[:, 0] == 1))
    np.testing.assert_array_equal(rows.apply(samples_t)[:, copies], samples_t[:, idx[copies, 0]])
