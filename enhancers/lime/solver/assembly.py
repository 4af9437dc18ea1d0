"""The system I + α Σ_d D_dᵀ diag(A_d) D_d: its coefficients as H×W edge grids, and as a sparse matrix
(vectorised, and as the public Python LIME port builds it)."""

from __future__ import annotations

import numba as nb
import numpy as np
import scipy.sparse as sp


def _edge_arrays(a_h: np.ndarray, a_v: np.ndarray, alpha: float) -> tuple[np.ndarray, np.ndarray]:
    """α·A_h and α·A_v padded to H×W (a zero edge past the last column / row)."""
    h, w = a_v.shape[0] + 1, a_h.shape[1] + 1
    east = np.zeros((h, w))
    east[:, :-1] = alpha * a_h
    south = np.zeros((h, w))
    south[:-1] = alpha * a_v
    return east, south


@nb.njit(cache=True, parallel=True)
def _edge_arrays_both(a_h, a_v, alpha):
    """:func:`_edge_arrays` in one pass, with float32 copies for the multigrid hierarchy."""
    h, w = a_v.shape[0] + 1, a_h.shape[1] + 1
    # np.empty, not np.zeros: calloc'ed pages would be faulted in afresh on every call
    east, south = np.empty((h, w)), np.empty((h, w))
    e32, s32 = np.empty((h, w), np.float32), np.empty((h, w), np.float32)
    for i in nb.prange(h):
        for j in range(w - 1):
            v = alpha * a_h[i, j]
            east[i, j] = v
            e32[i, j] = v
        east[i, w - 1] = 0.0
        e32[i, w - 1] = 0.0
        for j in range(w):
            v = alpha * a_v[i, j] if i < h - 1 else 0.0
            south[i, j] = v
            s32[i, j] = v
    return east, south, e32, s32


def assemble_matrix(a_h: np.ndarray, a_v: np.ndarray, alpha: float) -> sp.csc_matrix:
    """I + α Σ_d D_dᵀ diag(A_d) D_d as a sparse matrix, pixels in row-major order (vectorised)."""
    east, south = _edge_arrays(a_h, a_v, alpha)
    w = east.shape[1]
    e, s = east.ravel(), south.ravel()
    diag = 1.0 + e + s
    diag[1:] += e[:-1]
    diag[w:] += s[:-w]
    bands, offsets = [diag], [0]
    if w > 1:  # a single column has no horizontal edges (and offset 1 would collide with w)
        bands += [-e[:-1], -e[:-1]]
        offsets += [-1, 1]
    if diag.size > w:
        bands += [-s[:-w], -s[:-w]]
        offsets += [-w, w]
    return sp.diags(bands, offsets, shape=(diag.size, diag.size), format="csc")


def assemble_matrix_loop(a_h: np.ndarray, a_v: np.ndarray, alpha: float) -> sp.csc_matrix:
    """The same matrix, built as the public Python LIME port builds its own: one Python iteration per
    pixel, a dict of its neighbours, COO lists, then ``csr_matrix`` and ``I + α F``. Baseline only."""
    n, m = a_v.shape[0] + 1, a_h.shape[1] + 1
    row, column, data = [], [], []
    for p in range(n * m):
        i, j = p // m, p % m
        neighbours = {}
        if i - 1 >= 0:
            neighbours[(i - 1) * m + j] = a_v[i - 1, j]
        if i + 1 < n:
            neighbours[(i + 1) * m + j] = a_v[i, j]
        if j - 1 >= 0:
            neighbours[i * m + j - 1] = a_h[i, j - 1]
        if j + 1 < m:
            neighbours[i * m + j + 1] = a_h[i, j]
        diag = 0.0
        for q, weight in neighbours.items():
            row.append(p)
            column.append(q)
            data.append(-weight)
            diag += weight
        row.append(p)
        column.append(p)
        data.append(diag)
    f = sp.csr_matrix((data, (row, column)), shape=(n * m, n * m))
    return sp.csc_matrix(sp.diags([np.ones(n * m)], [0]) + alpha * f)
