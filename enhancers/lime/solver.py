"""LIME's illumination refinement: the smoothness weights and the solvers of its sped-up linear system.

LIME (Guo, Li, Ling, TIP 2017, Sec. III-B "sped-up solver") refines the initial illumination T̂ by
replacing ‖W_d ∘ ∇_d T‖₁ with the reweighted quadratic Σ_x W_d(x) (∇_d T(x))² / (|∇_d T̂(x)| + ε),
whose minimiser solves

    (I + α Σ_{d∈{h,v}} D_dᵀ diag(A_d) D_d) t = t̂,      A_d = W_d / (|∇_d T̂| + ε).

Conventions (ours, the paper does not fix them): T̂ is in [0, 1]; D_h, D_v are forward differences
between neighbouring pixels *inside* the image (no wrap-around, so the system is a graph Laplacian
plus the identity: symmetric, strictly diagonally dominant, positive definite). ``A_h`` has shape
H×(W−1) (edge between column j and j+1), ``A_v`` has shape (H−1)×W.

Solvers, same system, same weights:

* :func:`solve_direct` — vectorised sparse assembly + SuperLU with a symmetric minimum-degree
  ordering (scipy). The reference in tests and the benchmark.
* :func:`solve_multigrid` — the default: flexible conjugate gradients preconditioned by an
  aggregation multigrid K-cycle (Notay's Krylov-accelerated cycle) with alternating zebra line
  Gauss–Seidel smoothing, numba-compiled, full resolution; the whole solve is one compiled call. It
  stops on a computed upper bound of ‖t − t_ref‖ (the residual, or near convergence a tighter
  complementary-energy bound) that guarantees ‖t − t_ref‖/‖t_ref‖ ≤ 1e-3 (see its docstring).
* :func:`assemble_matrix_loop` — a faithful port of how the widely used public Python LIME port
  assembles the matrix (a Python loop over pixels and their neighbours); the benchmark's baseline.

Why this solver and how it was chosen (the measurements): ``docs/lime_solver.md``. The pieces are fixed
by the array shapes, so the result is the same bits on any number of threads (tested); speed:
``toolkit.bench.bench_lime``.
"""

from __future__ import annotations

import threading

import cv2
import numba as nb
from numba.typed import List
import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

STRATEGIES = (1, 2, 3)


# -- weights ----------------------------------------------------------------------------------------
def gaussian_window(sigma: float) -> np.ndarray:
    """Normalised 1-D Gaussian of standard deviation ``sigma``, truncated at ⌈3σ⌉ (window 13 at σ = 2)."""
    radius = max(1, int(np.ceil(3 * sigma)))
    return cv2.getGaussianKernel(2 * radius + 1, sigma, cv2.CV_64F).ravel()


def _window_sum(g: np.ndarray, kernel: np.ndarray) -> np.ndarray:
    # zero padding: Ω(x) only holds positions inside the image, as in the paper's Σ_{y∈Ω(x)}
    return cv2.sepFilter2D(g, cv2.CV_64F, kernel, kernel, borderType=cv2.BORDER_CONSTANT)


@nb.njit(cache=True, parallel=True)
def _window_weights(windowed, ones_r, ones_c, eps, gradient, eps2):
    """ones_r[i]·ones_c[j] / (|windowed| + eps), further divided by (|gradient| + eps2) when a gradient
    is given (one pass instead of numpy's five temporaries; a row per piece on numba's threads)."""
    h, w = windowed.shape
    out = np.empty((h, w))
    for i in nb.prange(h):
        for j in range(w):
            d = abs(windowed[i, j]) + eps
            if gradient.shape[0] > 0:
                d *= abs(gradient[i, j]) + eps2
            out[i, j] = ones_r[i] * ones_c[j] / d
    return out


def _strategy3(gradient: np.ndarray, eps: float, sigma: float, divide_by_gradient: bool) -> np.ndarray:
    kernel = gaussian_window(sigma)
    if gradient.size == 0:
        return np.ones_like(gradient) / (np.abs(gradient) + eps) if divide_by_gradient else np.ones_like(gradient)
    # the window sum of ones is separable: outer product of the 1-D sums
    r = len(kernel) // 2
    ones_r = np.convolve(np.ones(gradient.shape[0]), kernel)[r:r + gradient.shape[0]]
    ones_c = np.convolve(np.ones(gradient.shape[1]), kernel)[r:r + gradient.shape[1]]
    g = np.ascontiguousarray(gradient, dtype=np.float64)
    return _window_weights(_window_sum(g, kernel), ones_r, ones_c, float(eps),
                           g if divide_by_gradient else np.empty((0, 0)), float(eps))


def strategy_weights(gradient: np.ndarray, strategy: int, eps: float, sigma: float) -> np.ndarray:
    """W_d of the paper's three strategies for one direction's gradient ∇_d T̂ (forward differences).

    I: W = 1. II: W = 1 / (|∇_d T̂| + ε). III: W(x) = Σ_{y∈Ω(x)} G_σ(x, y) / (|Σ_{y∈Ω(x)} G_σ(x, y)
    ∇_d T̂(y)| + ε) — the absolute value of the *windowed* gradient (a textured patch whose
    gradients cancel gets a large weight, i.e. is smoothed; a consistent edge keeps a small one).
    The numerator is the Gaussian mass inside the image: 1 in the interior, less near the border.
    """
    if strategy == 1:
        return np.ones_like(gradient)
    if strategy == 2:
        return 1.0 / (np.abs(gradient) + eps)
    if strategy == 3:
        return _strategy3(gradient, eps, sigma, False)
    raise ValueError(f"LIME weight strategy must be 1, 2 or 3, got {strategy!r}")


def smoothness_weights(t_hat: np.ndarray, strategy: int = 3, eps: float = 1e-3,
                       sigma: float = 2.0) -> tuple[np.ndarray, np.ndarray]:
    """(A_h, A_v) = W_d / (|∇_d T̂| + ε): the coefficients of D_dᵀ diag(A_d) D_d."""
    t_hat = np.asarray(t_hat, dtype=np.float64)
    if strategy not in STRATEGIES:
        raise ValueError(f"LIME weight strategy must be 1, 2 or 3, got {strategy!r}")
    out = []
    for axis in (1, 0):
        g = np.diff(t_hat, axis=axis)
        if strategy == 3:  # fused: W_d and the division by |∇_d T̂| + ε in one pass
            out.append(_strategy3(g, eps, sigma, True))
        else:
            out.append(strategy_weights(g, strategy, eps, sigma) / (np.abs(g) + eps))
    return out[0], out[1]


# -- assembly ---------------------------------------------------------------------------------------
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


# -- reference: direct sparse solve -----------------------------------------------------------------
def solve_direct(t_hat: np.ndarray, a_h: np.ndarray, a_v: np.ndarray, alpha: float) -> np.ndarray:
    """The reference: SuperLU with a minimum-degree ordering of AᵀA+A (the matrix is symmetric, so
    this is the symmetric ordering; about 1.5× faster than the default COLAMD here)."""
    matrix = assemble_matrix(a_h, a_v, alpha)
    t = spla.spsolve(matrix, np.asarray(t_hat, np.float64).ravel(), permc_spec="MMD_AT_PLUS_A")
    return t.reshape(t_hat.shape)


def solve_direct_loop(t_hat: np.ndarray, a_h: np.ndarray, a_v: np.ndarray, alpha: float) -> np.ndarray:
    """The public port's path (loop assembly, then spsolve with scipy's default ordering). Baseline."""
    matrix = assemble_matrix_loop(a_h, a_v, alpha)
    return spla.spsolve(matrix, np.asarray(t_hat, np.float64).ravel()).reshape(t_hat.shape)


# -- fast: K-cycle aggregation multigrid, numba kernels ---------------------------------------------
# A level is (mass, east, south) on an H×W grid: (A x)_p = mass_p x_p + Σ_edges w (x_p − x_q).
# Coarsening aggregates 2×2 blocks with piecewise-constant interpolation; PᵀAP of such an operator is
# again of this form (mass summed, crossing edges summed), so every level keeps the 5-point layout.
# The whole solve (hierarchy set-up, the K-cycle on every level, the coarsest level's dense Cholesky
# solve and the outer flexible CG with its stopping bound) is one compiled call: no Python per cycle.

@nb.njit(cache=True, fastmath=True)
def _apply(x, mass, east, south, y):
    """y = A x. Boundaries peeled and the vertical couplings added row-wise, so that every inner loop
    runs branch-free along memory (vectorised)."""
    _apply_rows(x, mass, east, south, y, 0, x.shape[0], False)


@nb.njit(cache=True, fastmath=True)
def _apply_unit(x, east, south, y):
    """y = A x for the fine level, whose mass is 1 (no mass array to stream)."""
    _apply_rows(x, east, east, south, y, 0, x.shape[0], True)


@nb.njit(cache=True, fastmath=True)
def _apply_dots(c, mass, east, south, v, r):
    """v = A c; returns (c·v, c·r, r·r)."""
    _apply(c, mass, east, south, v)
    h, w = c.shape
    a, b, d = 0.0, 0.0, 0.0
    for i in range(h):
        for j in range(w):
            a += c[i, j] * v[i, j]
            b += c[i, j] * r[i, j]
            d += r[i, j] * r[i, j]
    return a, b, d


@nb.njit(cache=True, fastmath=True)
def _apply_dots3(c2, mass, east, south, v2, v1, r2):
    """v2 = A c2; returns (c2·v1, c2·v2, c2·r2)."""
    _apply(c2, mass, east, south, v2)
    h, w = c2.shape
    a, b, d = 0.0, 0.0, 0.0
    for i in range(h):
        for j in range(w):
            a += c2[i, j] * v1[i, j]
            b += c2[i, j] * v2[i, j]
            d += c2[i, j] * r2[i, j]
    return a, b, d


@nb.njit(cache=True, parallel=True)
def _diagonal(mass, east, south):
    h, w = mass.shape
    d = np.empty_like(mass)
    for i in nb.prange(h):
        for j in range(w):
            d[i, j] = mass[i, j]
        for j in range(w):
            if j + 1 < w:
                d[i, j] += east[i, j]
            if j > 0:
                d[i, j] += east[i, j - 1]
            if i + 1 < h:
                d[i, j] += south[i, j]
            if i > 0:
                d[i, j] += south[i - 1, j]
    return d


@nb.njit(cache=True, parallel=True)
def _coarsen(mass, east, south):
    h, w = mass.shape
    hc, wc = (h + 1) // 2, (w + 1) // 2
    mc = np.zeros((hc, wc), mass.dtype)
    ec = np.zeros((hc, wc), mass.dtype)
    sc = np.zeros((hc, wc), mass.dtype)
    for ic in nb.prange(hc):  # a coarse row (two fine rows, in order) per piece
        for i in range(2 * ic, min(h, 2 * ic + 2)):
            for j in range(w):
                mc[ic, j >> 1] += mass[i, j]
                if (j & 1) == 1 and j + 1 < w:
                    ec[ic, j >> 1] += east[i, j]
                if (i & 1) == 1 and i + 1 < h:
                    sc[ic, j >> 1] += south[i, j]
    return mc, ec, sc


@nb.njit(cache=True, fastmath=True)
def _residual_restrict(x, b, mass, east, south, rc):
    """rc ← Pᵀ(b − A x) (2×2 sums of the residual) in one pass, without storing the fine residual."""
    h, w = x.shape
    rc[:] = 0.0
    t = np.empty(w, x.dtype)
    for i in range(h):
        _residual_row(x, b, mass, east, south, t, i)
        ic = i >> 1
        for jc in range(w >> 1):
            rc[ic, jc] += t[2 * jc] + t[2 * jc + 1]
        if w & 1:
            rc[ic, w >> 1] += t[w - 1]


@nb.njit(cache=True)
def _prolong_add(x, xc):
    h, w = x.shape
    for i in range(h):
        for j in range(w):
            x[i, j] += xc[i >> 1, j >> 1]


@nb.njit(cache=True, parallel=True)
def _row_factors(d, east):
    """Thomas-algorithm factors of every row's tridiagonal block (they depend on the level's operator
    only, so each sweep is left with multiply-adds, no divisions); eight rows at a time, whose
    recurrences are independent, to hide the division latency."""
    h, w = d.shape
    row_inv = np.empty((h, w), d.dtype)
    row_c = np.empty((h, w), d.dtype)
    for k in nb.prange((h + 7) // 8):
        i0 = 8 * k
        i1 = min(i0 + 8, h)
        for i in range(i0, i1):
            row_inv[i, 0] = 1.0 / d[i, 0]
            row_c[i, 0] = east[i, 0] * row_inv[i, 0]
        for j in range(1, w):
            for i in range(i0, i1):
                v = 1.0 / (d[i, j] - east[i, j - 1] * row_c[i, j - 1])
                row_inv[i, j] = v
                row_c[i, j] = east[i, j] * v
    return row_inv, row_c


@nb.njit(cache=True, parallel=True)
def _column_factors(d, south):
    h, w = d.shape
    col_inv = np.empty((h, w), d.dtype)
    col_c = np.empty((h, w), d.dtype)
    n, width = _column_chunks(w)
    for k in nb.prange(n):  # pieces of columns, each swept row by row along memory
        # unsigned: no wrap-around test, vectorised (see _column_piece)
        j0 = np.uint64(min(w, k * width))
        j1 = np.uint64(min(w, k * width + width))
        for j in range(j0, j1):
            col_inv[0, j] = 1.0 / d[0, j]
            col_c[0, j] = south[0, j] * col_inv[0, j]
        for i in range(1, h):
            for j in range(j0, j1):
                col_inv[i, j] = 1.0 / (d[i, j] - south[i - 1, j] * col_c[i - 1, j])
                col_c[i, j] = south[i, j] * col_inv[i, j]
    return col_inv, col_c


@nb.njit(cache=True, fastmath=True)
def _row_line(x, b, east, south, inv, c, i):
    h, w = x.shape
    prev = 0.0
    for j in range(w):
        rhs = b[i, j]
        if i > 0:
            rhs += south[i - 1, j] * x[i - 1, j]
        if i + 1 < h:
            rhs += south[i, j] * x[i + 1, j]
        if j > 0:
            rhs += east[i, j - 1] * prev
        prev = rhs * inv[i, j]
        x[i, j] = prev
    for j in range(w - 2, -1, -1):
        x[i, j] += c[i, j] * x[i, j + 1]

@nb.njit(cache=True, fastmath=True)
def _row_lines(x, b, east, south, inv, c, first):
    """Gauss–Seidel on whole rows of one parity (zebra): each row is a tridiagonal solve. Rows of one
    parity only read rows of the other, so they are solved in place, in any order; interior ones four
    at a time, interleaved (:func:`_row_quad`), so that the four Thomas recurrences overlap instead of
    waiting on each other's latency (~2.5× faster than one row at a time)."""
    h, w = x.shape
    i = first
    while i < h:
        if i == 0 or i + 6 >= h - 1 or w < 2:
            _row_line(x, b, east, south, inv, c, i)
            i += 2
            continue
        _row_quad(x, b, east, south, inv, c, i, i + 2, i + 4, i + 6)
        i += 8


@nb.njit(cache=True, fastmath=True)
def _column_piece(x, b, east, south, inv, c, first, j0, j1, t):
    """Zebra Gauss–Seidel on the columns of parity ``first`` in [j0, j1) (j0 even), all swept together
    row by row so that memory access stays row-major: each row's elimination step is computed for
    every column of the piece along memory and kept for this parity's columns only (their
    neighbours, of the other parity, are read but not written in this pass). ``t`` has one entry per
    column of the level.

    The column indices are unsigned on purpose: with a signed start that numba cannot prove
    non-negative, every ``[j − 1]`` carries a wrap-around test that stops LLVM vectorising the loop
    (measured 3× slower)."""
    h, w = x.shape
    one = np.uint64(1)
    lo, hi, wu = np.uint64(j0), np.uint64(j1), np.uint64(w)
    inner_lo, inner_hi = max(lo, one), min(hi, wu - one)  # columns with both horizontal neighbours
    for i in range(h):
        if w == 1:
            t[0] = b[i, 0]
        else:
            if j0 == 0:
                t[0] = b[i, 0] + east[i, 0] * x[i, 1]
            for j in range(inner_lo, inner_hi):
                t[j] = b[i, j] + east[i, j - one] * x[i, j - one] + east[i, j] * x[i, j + one]
            if j1 == w:
                t[w - 1] = b[i, w - 1] + east[i, w - 2] * x[i, w - 2]
        if i > 0:
            for j in range(lo, hi):
                t[j] = (t[j] + south[i - 1, j] * x[i - 1, j]) * inv[i, j]
        else:
            for j in range(lo, hi):
                t[j] = t[j] * inv[i, j]
        for j in range(lo + np.uint64(first), hi, np.uint64(2)):
            x[i, j] = t[j]
    for i in range(h - 2, -1, -1):
        for j in range(lo, hi):
            t[j] = x[i, j] + c[i, j] * x[i + 1, j]
        for j in range(lo + np.uint64(first), hi, np.uint64(2)):
            x[i, j] = t[j]


@nb.njit(cache=True)
def _column_lines(x, b, east, south, inv, c, first):
    """Zebra Gauss–Seidel on the columns of one parity (they do not couple), on one thread."""
    _column_piece(x, b, east, south, inv, c, first, 0, x.shape[1], np.empty(x.shape[1], x.dtype))


@nb.njit(cache=True, fastmath=True)
def _dot(a, b):
    # fastmath: lets the sum be reassociated (vectorised); float64 rounding stays ~1e-16 relative
    s = 0.0
    h, w = a.shape
    for i in range(h):
        for j in range(w):
            s += a[i, j] * b[i, j]
    return s


# -- the large levels on numba's threads ------------------------------------------------------------
# Levels of at least PARALLEL_MIN unknowns (the fine level and the next one or two) run their sweeps
# and vector operations on numba's threads (``numba.set_num_threads`` / NUMBA_NUM_THREADS; the
# runner's worker processes set 1); smaller ones stay on one (with the limit at 4096 the 287² and
# 960×540 timings were no better). The work is cut into pieces fixed by the array's shape alone
# (blocks of ROW_BLOCK rows, pieces of columns) and sums are taken per piece, then added
# in order: the result is the same bits on any number of threads.
PARALLEL_MIN = 16384
ROW_BLOCK = 8


@nb.njit(cache=True)
def _n_blocks(h):
    return (h + ROW_BLOCK - 1) // ROW_BLOCK


@nb.njit(cache=True)
def _sum(parts):
    s = 0.0
    for v in parts:
        s += v
    return s


@nb.njit(cache=True, fastmath=True)
def _dot_rows(a, b, i0, i1):
    s = 0.0
    for i in range(i0, i1):
        for j in range(a.shape[1]):
            s += a[i, j] * b[i, j]
    return s


@nb.njit(cache=True, fastmath=True, parallel=True)
def _dot_par(a, b):
    h = a.shape[0]
    parts = np.empty(_n_blocks(h))
    for k in nb.prange(_n_blocks(h)):
        parts[k] = _dot_rows(a, b, k * ROW_BLOCK, min(h, (k + 1) * ROW_BLOCK))
    return _sum(parts)


@nb.njit(cache=True)
def _dot_any(a, b):
    return _dot_par(a, b) if a.size >= PARALLEL_MIN else _dot(a, b)


@nb.njit(cache=True, fastmath=True)
def _apply_rows(x, mass, east, south, y, i0, i1, unit):
    """Rows i0..i1−1 of y = A x (``unit``: the mass is 1 and ``mass`` is not read)."""
    h, w = x.shape
    for i in range(i0, i1):
        if w == 1:
            y[i, 0] = x[i, 0] if unit else mass[i, 0] * x[i, 0]
        elif unit:
            y[i, 0] = x[i, 0] + east[i, 0] * (x[i, 0] - x[i, 1])
            for j in range(1, w - 1):
                xc = x[i, j]
                y[i, j] = xc + east[i, j] * (xc - x[i, j + 1]) + east[i, j - 1] * (xc - x[i, j - 1])
            y[i, w - 1] = x[i, w - 1] + east[i, w - 2] * (x[i, w - 1] - x[i, w - 2])
        else:
            y[i, 0] = mass[i, 0] * x[i, 0] + east[i, 0] * (x[i, 0] - x[i, 1])
            for j in range(1, w - 1):
                xc = x[i, j]
                y[i, j] = (mass[i, j] * xc + east[i, j] * (xc - x[i, j + 1])
                           + east[i, j - 1] * (xc - x[i, j - 1]))
            y[i, w - 1] = mass[i, w - 1] * x[i, w - 1] + east[i, w - 2] * (x[i, w - 1] - x[i, w - 2])
        if i + 1 < h:
            for j in range(w):
                y[i, j] += south[i, j] * (x[i, j] - x[i + 1, j])
        if i > 0:
            for j in range(w):
                y[i, j] += south[i - 1, j] * (x[i, j] - x[i - 1, j])


@nb.njit(cache=True, fastmath=True, parallel=True)
def _apply_dot_par(x, mass, east, south, y, unit):
    """y = A x; returns x·y."""
    h = x.shape[0]
    parts = np.empty(_n_blocks(h))
    for k in nb.prange(_n_blocks(h)):
        i0, i1 = k * ROW_BLOCK, min(h, (k + 1) * ROW_BLOCK)
        _apply_rows(x, mass, east, south, y, i0, i1, unit)
        parts[k] = _dot_rows(x, y, i0, i1)
    return _sum(parts)


@nb.njit(cache=True, fastmath=True, parallel=True)
def _apply_dots_par(c, mass, east, south, v, a1, b1, a2, b2, a3, b3):
    """:func:`_apply_dots` / :func:`_apply_dots3` on threads: v = A c; returns (a1·b1, a2·b2, a3·b3),
    which may involve v (each piece's rows of v are done before its dots)."""
    h = c.shape[0]
    n = _n_blocks(h)
    pa, pb, pd = np.empty(n), np.empty(n), np.empty(n)
    for k in nb.prange(n):
        i0, i1 = k * ROW_BLOCK, min(h, (k + 1) * ROW_BLOCK)
        _apply_rows(c, mass, east, south, v, i0, i1, False)
        pa[k] = _dot_rows(a1, b1, i0, i1)
        pb[k] = _dot_rows(a2, b2, i0, i1)
        pd[k] = _dot_rows(a3, b3, i0, i1)
    return _sum(pa), _sum(pb), _sum(pd)


@nb.njit(cache=True, fastmath=True)
def _axpy_rows(y, a, x, i0, i1):
    """y ← y − a·x on rows i0..i1−1; returns Σ y² over those rows."""
    s = 0.0
    for i in range(i0, i1):
        for j in range(y.shape[1]):
            v = y[i, j] - a * x[i, j]
            y[i, j] = v
            s += v * v
    return s


@nb.njit(cache=True, fastmath=True, parallel=True)
def _residual_update_par(rk, f1, v1, r2):
    """r2 = rk − f1·v1; returns ‖r2‖²."""
    h = rk.shape[0]
    parts = np.empty(_n_blocks(h))
    for k in nb.prange(_n_blocks(h)):
        i0, i1 = k * ROW_BLOCK, min(h, (k + 1) * ROW_BLOCK)
        for i in range(i0, i1):
            for j in range(rk.shape[1]):
                r2[i, j] = rk[i, j]
        parts[k] = _axpy_rows(r2, f1, v1, i0, i1)
    return _sum(parts)


@nb.njit(cache=True, fastmath=True, parallel=True)
def _combine_par(x, g1, c1, g2, c2):
    """x = g1·c1 + g2·c2."""
    h, w = x.shape
    for i in nb.prange(h):
        for j in range(w):
            x[i, j] = g1 * c1[i, j] + g2 * c2[i, j]


@nb.njit(cache=True, fastmath=True)
def _row_quad(x, b, east, south, inv, c, i0, i1, i2, i3):
    """Four interior rows of one parity solved interleaved (independent Thomas recurrences)."""
    w = x.shape[1]
    x[i0, 0] = (b[i0, 0] + south[i0 - 1, 0] * x[i0 - 1, 0] + south[i0, 0] * x[i0 + 1, 0]) * inv[i0, 0]
    x[i1, 0] = (b[i1, 0] + south[i1 - 1, 0] * x[i1 - 1, 0] + south[i1, 0] * x[i1 + 1, 0]) * inv[i1, 0]
    x[i2, 0] = (b[i2, 0] + south[i2 - 1, 0] * x[i2 - 1, 0] + south[i2, 0] * x[i2 + 1, 0]) * inv[i2, 0]
    x[i3, 0] = (b[i3, 0] + south[i3 - 1, 0] * x[i3 - 1, 0] + south[i3, 0] * x[i3 + 1, 0]) * inv[i3, 0]
    for j in range(1, w):
        x[i0, j] = (b[i0, j] + south[i0 - 1, j] * x[i0 - 1, j] + south[i0, j] * x[i0 + 1, j]
                    + east[i0, j - 1] * x[i0, j - 1]) * inv[i0, j]
        x[i1, j] = (b[i1, j] + south[i1 - 1, j] * x[i1 - 1, j] + south[i1, j] * x[i1 + 1, j]
                    + east[i1, j - 1] * x[i1, j - 1]) * inv[i1, j]
        x[i2, j] = (b[i2, j] + south[i2 - 1, j] * x[i2 - 1, j] + south[i2, j] * x[i2 + 1, j]
                    + east[i2, j - 1] * x[i2, j - 1]) * inv[i2, j]
        x[i3, j] = (b[i3, j] + south[i3 - 1, j] * x[i3 - 1, j] + south[i3, j] * x[i3 + 1, j]
                    + east[i3, j - 1] * x[i3, j - 1]) * inv[i3, j]
    for j in range(w - 2, -1, -1):
        x[i0, j] += c[i0, j] * x[i0, j + 1]
        x[i1, j] += c[i1, j] * x[i1, j + 1]
        x[i2, j] += c[i2, j] * x[i2, j + 1]
        x[i3, j] += c[i3, j] * x[i3, j + 1]


@nb.njit(cache=True, fastmath=True, parallel=True)
def _row_lines_par(x, b, east, south, inv, c, first):
    """:func:`_row_lines` on threads: blocks of four rows of one parity (rows first + 8k + 0, 2, 4, 6)."""
    h, w = x.shape
    n = (h - first + 7) // 8
    for k in nb.prange(n):
        i = first + 8 * k
        if i == 0 or i + 6 >= h - 1 or w < 2:
            for m in range(4):
                if i + 2 * m < h:
                    _row_line(x, b, east, south, inv, c, i + 2 * m)
        else:
            _row_quad(x, b, east, south, inv, c, i, i + 2, i + 4, i + 6)


@nb.njit(cache=True, fastmath=True, parallel=True)
def _column_lines_par(x, b, east, south, inv, c, first):
    """:func:`_column_lines` on threads: pieces of columns (columns of one parity do not couple, so
    the pieces are independent, and each column's arithmetic is the serial sweep's, bit for bit)."""
    w = x.shape[1]
    n, width = _column_chunks(w)
    for k in nb.prange(n):
        j0 = min(w, k * width)
        _column_piece(x, b, east, south, inv, c, first, j0, min(w, j0 + width), np.empty(w, x.dtype))


@nb.njit(cache=True)
def _column_lines_any(x, b, east, south, inv, c, first, one_thread):
    """On one thread the whole width in one piece (splitting it costs ~15 % there), else the threaded
    pieces: the same expression per element either way, so the same bits (tested). (``one_thread`` is passed
    down from Python: numba.get_num_threads() inside a kernel would keep it out of the cache.)"""
    if one_thread:
        _column_lines(x, b, east, south, inv, c, first)
    else:
        _column_lines_par(x, b, east, south, inv, c, first)


@nb.njit(cache=True)
def _column_chunks(w):
    """Column pieces for the threads: 2 per started 1024 columns, of even width (a function of the
    width alone; wide pieces keep the row-by-row sweep streaming along memory)."""
    n = 2 * ((w + 1023) // 1024)
    width = (w + n - 1) // n
    return n, width + (width & 1)


@nb.njit(cache=True, fastmath=True, parallel=True)
def _residual_restrict_par(x, b, mass, east, south, rc):
    """:func:`_residual_restrict` on threads, one coarse row (two fine rows) per piece."""
    h, w = x.shape
    for ic in nb.prange(rc.shape[0]):
        t = np.empty(w, x.dtype)
        for jc in range(rc.shape[1]):
            rc[ic, jc] = 0.0
        for i in range(2 * ic, min(h, 2 * ic + 2)):
            _residual_row(x, b, mass, east, south, t, i)
            for jc in range(w >> 1):
                rc[ic, jc] += t[2 * jc] + t[2 * jc + 1]
            if w & 1:
                rc[ic, w >> 1] += t[w - 1]


@nb.njit(cache=True, fastmath=True)
def _residual_row(x, b, mass, east, south, t, i):
    """t = row i of b − A x."""
    h, w = x.shape
    if w == 1:
        t[0] = b[i, 0] - mass[i, 0] * x[i, 0]
    else:
        t[0] = b[i, 0] - mass[i, 0] * x[i, 0] - east[i, 0] * (x[i, 0] - x[i, 1])
        for j in range(1, w - 1):
            xc = x[i, j]
            t[j] = (b[i, j] - mass[i, j] * xc - east[i, j] * (xc - x[i, j + 1])
                    - east[i, j - 1] * (xc - x[i, j - 1]))
        t[w - 1] = b[i, w - 1] - mass[i, w - 1] * x[i, w - 1] - east[i, w - 2] * (x[i, w - 1] - x[i, w - 2])
    if i + 1 < h:
        for j in range(w):
            t[j] -= south[i, j] * (x[i, j] - x[i + 1, j])
    if i > 0:
        for j in range(w):
            t[j] -= south[i - 1, j] * (x[i, j] - x[i - 1, j])


@nb.njit(cache=True, parallel=True)
def _prolong_add_par(x, xc):
    h, w = x.shape
    for i in nb.prange(h):
        for j in range(w):
            x[i, j] += xc[i >> 1, j >> 1]


@nb.njit(cache=True, fastmath=True, parallel=True)
def _cg_update_par(x, r, p, q, step):
    """:func:`_cg_update` on threads."""
    h = x.shape[0]
    n = _n_blocks(h)
    prr, pxx, pmax = np.empty(n), np.empty(n), np.empty(n)
    for k in nb.prange(n):
        prr[k], pxx[k], pmax[k] = _cg_update_rows(x, r, p, q, step, k * ROW_BLOCK, min(h, (k + 1) * ROW_BLOCK))
    return _sum(prr), _sum(pxx), pmax.max()


@nb.njit(cache=True, fastmath=True, parallel=True)
def _axpy_into_par(p, z, beta):
    h, w = p.shape
    for i in nb.prange(h):
        for j in range(w):
            p[i, j] = z[i, j] + beta * p[i, j]


@nb.njit(cache=True, fastmath=True, parallel=True)
def _scale_into_par(r, inv, b32):
    h, w = r.shape
    for i in nb.prange(h):
        for j in range(w):
            b32[i, j] = r[i, j] * inv


@nb.njit(cache=True, fastmath=True, parallel=True)
def _unscale_dots_par(z32, scale, r, q, z):
    """z = scale·z32; returns (r·z, z·q)."""
    h, w = r.shape
    n = _n_blocks(h)
    prz, pzq = np.empty(n), np.empty(n)
    for k in nb.prange(n):
        rz, zq = 0.0, 0.0
        for i in range(k * ROW_BLOCK, min(h, (k + 1) * ROW_BLOCK)):
            for j in range(w):
                v = z32[i, j] * scale
                z[i, j] = v
                rz += r[i, j] * v
                zq += v * q[i, j]
        prz[k], pzq[k] = rz, zq
    return _sum(prz), _sum(pzq)


@nb.njit(cache=True, fastmath=True, parallel=True)
def _max_abs_par(a):
    h, w = a.shape
    parts = np.empty(_n_blocks(h))
    for k in nb.prange(_n_blocks(h)):
        m = 0.0
        for i in range(k * ROW_BLOCK, min(h, (k + 1) * ROW_BLOCK)):
            for j in range(w):
                m = max(m, abs(a[i, j]))
        parts[k] = m
    return parts.max()


@nb.njit(cache=True)
def _dense_cholesky(mass, east, south):
    """Lower Cholesky factor of a (small) level's operator as a dense matrix, float64."""
    h, w = mass.shape
    n = h * w
    a = np.zeros((n, n))
    d = _diagonal(mass, east, south)
    for i in range(h):
        for j in range(w):
            p = i * w + j
            a[p, p] = d[i, j]
            if j + 1 < w:
                a[p, p + 1] = a[p + 1, p] = -east[i, j]
            if i + 1 < h:
                a[p, p + w] = a[p + w, p] = -south[i, j]
    for k in range(n):
        s = a[k, k]
        for m in range(k):
            s -= a[k, m] * a[k, m]
        a[k, k] = np.sqrt(s)
        for i in range(k + 1, n):
            s = a[i, k]
            for m in range(k):
                s -= a[i, m] * a[k, m]
            a[i, k] = s / a[k, k]
    return a


@nb.njit(cache=True)
def _dense_solve(chol, b, x, tmp):
    n = chol.shape[0]
    bf, xf = b.ravel(), x.ravel()
    for i in range(n):
        s = bf[i]
        for m in range(i):
            s -= chol[i, m] * tmp[m]
        tmp[i] = s / chol[i, i]
    for i in range(n - 1, -1, -1):
        s = tmp[i]
        for m in range(i + 1, n):
            s -= chol[m, i] * tmp[m]
        tmp[i] = s / chol[i, i]
    for i in range(n):
        xf[i] = tmp[i]


def _hierarchy(mass, east, south, coarsest):
    """Levels (mass, east, south, line factors) down to at most ``coarsest`` unknowns, and the dense
    Cholesky factor of the last one, as numba typed lists (one entry per level)."""
    ms, es, ss, ri, rc, ci, cc = (List() for _ in range(7))
    while True:
        ms.append(mass)
        es.append(east)
        ss.append(south)
        d = _diagonal(mass, east, south)
        for lst, arr in zip((ri, rc, ci, cc), _row_factors(d, east) + _column_factors(d, south)):
            lst.append(arr)
        if mass.size <= coarsest:
            break
        mass, east, south = _coarsen(mass, east, south)
    chol = _dense_cholesky(mass.astype(np.float64), east.astype(np.float64), south.astype(np.float64))
    return (ms, es, ss, ri, rc, ci, cc, chol) + _work_lists(tuple(m.shape for m in ms))


_workspace = threading.local()


def _work_lists(shapes: tuple) -> tuple:
    """The K-cycle's scratch arrays (7 per level, contents never reused between calls), kept per thread
    for the last hierarchy shape: consecutive frames of a video reuse them instead of allocating and
    page-faulting ~30 MB at 960×540 each time."""
    cached = getattr(_workspace, "lists", None)
    if cached is None or cached[0] != shapes:
        cached = (shapes, tuple(List([np.empty(shape, np.float32) for shape in shapes]) for _ in range(7)))
        _workspace.lists = cached
    return cached[1]


@nb.njit(cache=True)
def _smooth(x, b, east, south, ri, rc, ci, cc, post, one_thread):
    """Symmetric zebra line Gauss–Seidel: even then odd rows, even then odd columns; the post-smoother
    runs the same sweeps in the reverse order, so the cycle is a symmetric operator."""
    if x.size >= PARALLEL_MIN:
        if not post:
            _row_lines_par(x, b, east, south, ri, rc, 0)
            _row_lines_par(x, b, east, south, ri, rc, 1)
            _column_lines_any(x, b, east, south, ci, cc, 0, one_thread)
            _column_lines_any(x, b, east, south, ci, cc, 1, one_thread)
        else:
            _column_lines_any(x, b, east, south, ci, cc, 1, one_thread)
            _column_lines_any(x, b, east, south, ci, cc, 0, one_thread)
            _row_lines_par(x, b, east, south, ri, rc, 1)
            _row_lines_par(x, b, east, south, ri, rc, 0)
    elif not post:
        _row_lines(x, b, east, south, ri, rc, 0)
        _row_lines(x, b, east, south, ri, rc, 1)
        _column_lines(x, b, east, south, ci, cc, 0)
        _column_lines(x, b, east, south, ci, cc, 1)
    else:
        _column_lines(x, b, east, south, ci, cc, 1)
        _column_lines(x, b, east, south, ci, cc, 0)
        _row_lines(x, b, east, south, ri, rc, 1)
        _row_lines(x, b, east, south, ri, rc, 0)


@nb.njit(cache=True)
def _kcycle(ms, es, ss, ri, rc, ci, cc, chol, wb, wx, wc1, wv1, wr2, wc2, wv2, tmp, ktol, which, f1s, rho1s,
            one_thread):
    """wx[0] ← M⁻¹ wb[0], one K-cycle (Notay): on each level, pre-smoothing, the residual restricted
    to the next level, there two flexible-CG steps each preconditioned by the next level's cycle (the
    second skipped when the first reduced the residual below ktol), prolongation, post-smoothing.

    Written as a loop over an explicit per-level state (``which``: the first or second coarse step in
    progress) rather than by recursion: numba cannot reload recursive functions from its cache."""
    last = len(ms) - 1
    lev = 0
    entering = True
    while True:
        if entering:
            if lev == 0:
                b, x = wb[0], wx[0]
            elif which[lev] == 1:
                b, x = wb[lev], wc1[lev]
            else:
                b, x = wr2[lev], wc2[lev]
            if lev == last:  # a single level: the solve is exact
                _dense_solve(chol, b, x, tmp)
                return
            x[:] = 0.0
            _smooth(x, b, es[lev], ss[lev], ri[lev], rc[lev], ci[lev], cc[lev], False, one_thread)
            k = lev + 1
            if x.size >= PARALLEL_MIN:
                _residual_restrict_par(x, b, ms[lev], es[lev], ss[lev], wb[k])
            else:
                _residual_restrict(x, b, ms[lev], es[lev], ss[lev], wb[k])
            if k == last:
                _dense_solve(chol, wb[k], wx[k], tmp)
            else:
                which[k] = 1
                lev = k
                continue
        else:
            k = lev + 1
            rk, xk, c1, v1, r2 = wb[k], wx[k], wc1[k], wv1[k], wr2[k]
            hk, wk = rk.shape
            big = rk.size >= PARALLEL_MIN
            if which[k] == 1:
                if big:
                    rho1, a1, rr = _apply_dots_par(c1, ms[k], es[k], ss[k], v1, c1, v1, c1, rk, rk, rk)
                    f1 = a1 / rho1
                    r2r2 = _residual_update_par(rk, f1, v1, r2)
                else:
                    rho1, a1, rr = _apply_dots(c1, ms[k], es[k], ss[k], v1, rk)
                    f1 = a1 / rho1
                    r2r2 = 0.0
                    for i in range(hk):
                        for j in range(wk):
                            v = rk[i, j] - f1 * v1[i, j]
                            r2[i, j] = v
                            r2r2 += v * v
                if r2r2 > ktol * ktol * rr:
                    f1s[k], rho1s[k] = f1, rho1
                    which[k] = 2
                    lev = k
                    entering = True
                    continue
                if big:
                    _combine_par(xk, f1, c1, 0.0, c1)
                else:
                    for i in range(hk):
                        for j in range(wk):
                            xk[i, j] = f1 * c1[i, j]
            else:
                c2, v2 = wc2[k], wv2[k]
                f1, rho1 = f1s[k], rho1s[k]
                if big:
                    gamma, beta, a2 = _apply_dots_par(c2, ms[k], es[k], ss[k], v2, c2, v1, c2, v2, c2, r2)
                else:
                    gamma, beta, a2 = _apply_dots3(c2, ms[k], es[k], ss[k], v2, v1, r2)
                rho2 = beta - gamma * gamma / rho1
                g1, g2 = f1 - gamma * a2 / (rho1 * rho2), a2 / rho2
                if big:
                    _combine_par(xk, g1, c1, g2, c2)
                else:
                    for i in range(hk):
                        for j in range(wk):
                            xk[i, j] = g1 * c1[i, j] + g2 * c2[i, j]
        # level lev's coarse correction is in wx[lev + 1]: prolong and post-smooth
        if lev == 0:
            b, x = wb[0], wx[0]
        elif which[lev] == 1:
            b, x = wb[lev], wc1[lev]
        else:
            b, x = wr2[lev], wc2[lev]
        if x.size >= PARALLEL_MIN:
            _prolong_add_par(x, wx[lev + 1])
        else:
            _prolong_add(x, wx[lev + 1])
        _smooth(x, b, es[lev], ss[lev], ri[lev], rc[lev], ci[lev], cc[lev], True, one_thread)
        if lev == 0:
            return
        lev -= 1
        entering = False


@nb.njit(cache=True, parallel=True)
def _column_solve2_par(inv, c, south, b1, b2, x1, x2):
    """:func:`_column_solve2` on threads, by pieces of columns (each column's recurrence is the serial
    one, so the bits are too)."""
    w = b1.shape[1]
    n, width = _column_chunks(w)
    for k in nb.prange(n):
        j0 = min(w, k * width)
        _column_solve2_piece(inv, c, south, b1, b2, x1, x2, j0, min(w, j0 + width))


@nb.njit(cache=True, fastmath=True)
def _column_solve2_piece(inv, c, south, b1, b2, x1, x2, j0, j1):
    h = b1.shape[0]
    j0, j1 = np.uint64(j0), np.uint64(j1)  # unsigned: no wrap-around test, vectorised (see _column_piece)
    for j in range(j0, j1):
        x1[0, j] = b1[0, j] * inv[0, j]
        x2[0, j] = b2[0, j] * inv[0, j]
    for i in range(1, h):
        for j in range(j0, j1):
            x1[i, j] = (b1[i, j] + south[i - 1, j] * x1[i - 1, j]) * inv[i, j]
            x2[i, j] = (b2[i, j] + south[i - 1, j] * x2[i - 1, j]) * inv[i, j]
    for i in range(h - 2, -1, -1):
        for j in range(j0, j1):
            x1[i, j] += c[i, j] * x1[i + 1, j]
            x2[i, j] += c[i, j] * x2[i + 1, j]


@nb.njit(cache=True, fastmath=True, parallel=True)
def _row_solve_par(inv, c, east, b, x):
    """x = H_h⁻¹ b for H_h = I + αL_h (row-tridiagonal, Thomas factors (inv, c)), float64, a row each."""
    h, w = b.shape
    for i in nb.prange(h):
        x[i, 0] = b[i, 0] * inv[i, 0]
        for j in range(1, w):
            x[i, j] = (b[i, j] + east[i, j - 1] * x[i, j - 1]) * inv[i, j]
        for j in range(w - 2, -1, -1):
            x[i, j] += c[i, j] * x[i, j + 1]


@nb.njit(cache=True, parallel=True)
def _horizontal_apply_par(x, east, y):
    """y = αL_h x (the horizontal edges' Laplacian), a row each."""
    h, w = x.shape
    for i in nb.prange(h):
        y[i, 0] = 0.0
        for j in range(w - 1):
            f = east[i, j] * (x[i, j] - x[i, j + 1])
            y[i, j] += f
            y[i, j + 1] = -f


@nb.njit(cache=True, parallel=True)
def _vertical_apply_par(x, south, y):
    """y = αL_v x (the vertical edges' Laplacian), a row each."""
    h, w = x.shape
    for i in nb.prange(h):
        for j in range(w):
            v = 0.0
            if i + 1 < h:
                v += south[i, j] * (x[i, j] - x[i + 1, j])
            if i > 0:
                v += south[i - 1, j] * (x[i, j] - x[i - 1, j])
            y[i, j] = v


@nb.njit(cache=True, fastmath=True, parallel=True)
def _split_energy_par(r, w1, w2, w3, s, y):
    """y = w2 − s·w3 (= H_v⁻¹ρ, ρ = r − s·w1); returns ρ·y."""
    h, w = r.shape
    parts = np.empty(_n_blocks(h))
    for k in nb.prange(_n_blocks(h)):
        acc = 0.0
        for i in range(k * ROW_BLOCK, min(h, (k + 1) * ROW_BLOCK)):
            for j in range(w):
                v = w2[i, j] - s * w3[i, j]
                y[i, j] = v
                acc += (r[i, j] - s * w1[i, j]) * v
        parts[k] = acc
    return _sum(parts)


@nb.njit(cache=True, fastmath=True, parallel=True)
def _subtract_par(r, a, out):
    h, w = r.shape
    for i in nb.prange(h):
        for j in range(w):
            out[i, j] = r[i, j] - a[i, j]


@nb.njit(cache=True, parallel=True)
def _bound_factors(east, south):
    """Thomas factors of H_v = I + αL_v (per column) and H_h = I + αL_h (per row), float64, for
    :func:`_energy_bound`."""
    h, w = east.shape
    d_v, d_h = np.empty((h, w)), np.empty((h, w))
    for i in nb.prange(h):
        for j in range(w):
            v = 1.0 + south[i, j]
            if i > 0:
                v += south[i - 1, j]
            d_v[i, j] = v
            u = 1.0 + east[i, j]
            if j > 0:
                u += east[i, j - 1]
            d_h[i, j] = u
    vinv, vc = _column_factors(d_v, south)
    hinv, hc = np.empty((h, w)), np.empty((h, w))
    for i in nb.prange(h):
        hinv[i, 0] = 1.0 / d_h[i, 0]
        hc[i, 0] = east[i, 0] * hinv[i, 0]
        for j in range(1, w):
            hinv[i, j] = 1.0 / (d_h[i, j] - east[i, j - 1] * hc[i, j - 1])
            hc[i, j] = east[i, j] * hinv[i, j]
    return vinv, vc, hinv, hc


@nb.njit(cache=True)
def _energy_bound(r, z, east, south, factors, w1, w2, w3, y):
    """An upper bound on rᵀA⁻¹r (= ‖e‖²_A, e = A⁻¹r the error) from the complementary energy.

    For A = I + Bᵀ K B (B the edges' incidence, K = α·A_d > 0), rᵀA⁻¹r = min ‖u‖² + fᵀK⁻¹f over all
    splittings r = u + Bᵀf. Taking the horizontal fluxes f_h = K_h B_h δ for δ = s·z and the best
    vertical ones (one tridiagonal solve per column, H_v = I + αL_v) gives, for every s,
    rᵀA⁻¹r ≤ ρᵀH_v⁻¹ρ + s² zᵀ(αL_h)z with ρ = r − s·αL_h z; s is chosen to minimise it. Exact at δ = e.
    Then one block step the other way: keeping those vertical fluxes f_v = K_v B_v y (y = H_v⁻¹ρ)
    and taking the best horizontal ones (a tridiagonal solve per row) gives a second bound
    ρ'ᵀH_h⁻¹ρ' + yᵀ(αL_v)y, ρ' = r − αL_v y: measured 25–30 % tighter. The smaller is returned."""
    vinv, vc, hinv, hc = factors
    _horizontal_apply_par(z, east, w1)  # αL_h z
    _column_solve2_par(vinv, vc, south, r, w1, w2, w3)  # H_v⁻¹ r, H_v⁻¹ αL_h z
    zlz = _dot_par(z, w1)
    num = _dot_par(w1, w2)
    den = _dot_par(w1, w3) + zlz
    s = num / den if den > 0 else 0.0
    first = max(s * s * zlz + _split_energy_par(r, w1, w2, w3, s, y), 0.0)
    _vertical_apply_par(y, south, w1)  # αL_v y
    vertical = _dot_par(y, w1)
    _subtract_par(r, w1, w2)  # ρ' = r − αL_v y
    _row_solve_par(hinv, hc, east, w2, w3)
    second = max(_dot_par(w2, w3) + vertical, 0.0)
    return min(first, second)


@nb.njit(cache=True, fastmath=True)
def _cg_update_rows(x, r, p, q, step, i0, i1):
    """x += step·p, r −= step·q on rows i0..i1−1; returns (‖r‖², ‖x‖², max |r|) over them."""
    rr, xx, rmax = 0.0, 0.0, 0.0
    for i in range(i0, i1):
        for j in range(x.shape[1]):
            xv = x[i, j] + step * p[i, j]
            rv = r[i, j] - step * q[i, j]
            x[i, j] = xv
            r[i, j] = rv
            rr += rv * rv
            xx += xv * xv
            rmax = max(rmax, abs(rv))
    return rr, xx, rmax


@nb.njit(cache=True, fastmath=True)
def _cg_update(x, r, p, q, step):
    """x += step·p, r −= step·q; returns (‖r‖², ‖x‖², max |r|)."""
    return _cg_update_rows(x, r, p, q, step, 0, x.shape[0])


@nb.njit(cache=True)
def _axpy_into(p, z, beta):
    """p ← z + beta·p."""
    h, w = p.shape
    for i in range(h):
        for j in range(w):
            p[i, j] = z[i, j] + beta * p[i, j]


@nb.njit(cache=True, fastmath=True)
def _precond(r, scale, q, z, ms, es, ss, ri, rc, ci, cc, chol, wb, wx, wc1, wv1, wr2, wc2, wv2, tmp, ktol,
             one_thread):
    """z ← one K-cycle applied to r (float64 in and out, float32 inside); returns (r·z, z·q).

    r is scaled by 1/scale (scale = max |r|) first, so that float32 neither underflows nor overflows
    (the cycle is homogeneous: M⁻¹(s r) = s M⁻¹r)."""
    h, w = r.shape
    b32, z32 = wb[0], wx[0]
    if scale == 0.0:
        z[:] = 0.0
        return 0.0, 0.0
    inv = 1.0 / scale
    big = r.size >= PARALLEL_MIN
    if big:
        _scale_into_par(r, inv, b32)
    else:
        for i in range(h):
            for j in range(w):
                b32[i, j] = r[i, j] * inv
    n = len(ms)
    _kcycle(ms, es, ss, ri, rc, ci, cc, chol, wb, wx, wc1, wv1, wr2, wc2, wv2, tmp, ktol,
            np.zeros(n, np.int64), np.zeros(n), np.zeros(n), one_thread)
    if big:
        return _unscale_dots_par(z32, scale, r, q, z)
    rz, zq = 0.0, 0.0
    for i in range(h):
        for j in range(w):
            v = z32[i, j] * scale
            z[i, j] = v
            rz += r[i, j] * v
            zq += v * q[i, j]
    return rz, zq


@nb.njit(cache=True, fastmath=True)
def _max_abs(a):
    m = 0.0
    h, w = a.shape
    for i in range(h):
        for j in range(w):
            m = max(m, abs(a[i, j]))
    return m


@nb.njit(cache=True, fastmath=True)
def _apply_unit_dot(p, east, south, q):
    """q = A p (unit mass); returns p·q."""
    _apply_unit(p, east, south, q)
    return _dot(p, q)


@nb.njit(cache=True)
def _fcg(b, east, south, tol, max_iter, ktol, one_thread, ms, es, ss, ri, rc, ci, cc, chol, wb, wx, wc1, wv1,
         wr2, wc2, wv2):
    """Flexible CG from x = b, preconditioned by one K-cycle of the float32 hierarchy per step, until
    a guaranteed bound on ‖x − x_ref‖ is ≤ tol/(1 + tol)·‖x‖ (see :func:`solve_multigrid`)."""
    h, w = b.shape
    tmp = np.empty(chol.shape[0])
    # the stopping bound's arrays, set up on its first use
    empty = np.empty((0, 0))
    factors = (empty, empty, empty, empty)
    w1, w2, w3, w4 = empty, empty, empty, empty
    # start from the multiple of t̂ closest in the energy norm (c = t̂ᵀt̂ / t̂ᵀAt̂): much nearer than t̂
    # itself, whose residual αLt̂ is huge on the stiff edges, and exact for a constant image
    r = np.empty((h, w))
    _apply_unit(b, east, south, r)
    bab = _dot(b, r)
    c = _dot(b, b) / bab if bab > 0 else 0.0
    x = np.empty((h, w))
    for i in range(h):
        for j in range(w):
            x[i, j] = c * b[i, j]
            r[i, j] = b[i, j] - c * r[i, j]
    z = np.empty((h, w))
    big = b.size >= PARALLEL_MIN
    rz, _ = _precond(r, _max_abs_par(r) if big else _max_abs(r), r, z, ms, es, ss, ri, rc, ci, cc, chol, wb, wx,
                     wc1, wv1, wr2, wc2, wv2, tmp, ktol, one_thread)
    p = z.copy()
    q = np.empty((h, w))
    limit = tol / (1.0 + tol)
    it, bound, ratio = 0, np.inf, 40.0  # ‖r‖ / bound: 20–60 measured; 40 · 1.5 waits for ‖r‖ ≤ 0.06‖t‖
    xx = _dot_any(x, x)
    rr = _dot_any(r, r)
    while it < max_iter:
        bound = np.sqrt(rr / max(xx, 1e-300))  # ‖e‖ ≤ ‖r‖ since λ_min(A) = 1
        if bound <= limit:
            break
        if big:
            step = rz / _apply_dot_par(p, east, east, south, q, True)
            rr, xx, rmax = _cg_update_par(x, r, p, q, step)
        else:
            step = rz / _apply_unit_dot(p, east, south, q)
            rr, xx, rmax = _cg_update(x, r, p, q, step)
        it += 1
        if rr <= limit * limit * xx:
            bound = np.sqrt(rr / max(xx, 1e-300))
            break
        rz_new, zq = _precond(r, rmax, q, z, ms, es, ss, ri, rc, ci, cc, chol, wb, wx, wc1, wv1, wr2, wc2,
                              wv2, tmp, ktol, one_thread)
        rel = np.sqrt(rr / max(xx, 1e-300))
        if rel <= 1.5 * ratio * limit:
            # ‖e‖ ≤ ‖e‖_A = √(rᵀA⁻¹r): the complementary-energy bound, 20–60× tighter than ‖r‖;
            # evaluated only once ‖r‖ over the last measured ratio predicts a stop (~1/3 of a cycle)
            if w1.shape[0] == 0:
                factors = _bound_factors(east, south)
                w1, w2, w3, w4 = np.empty((h, w)), np.empty((h, w)), np.empty((h, w)), np.empty((h, w))
            bound = np.sqrt(_energy_bound(r, z, east, south, factors, w1, w2, w3, w4) / max(xx, 1e-300))
            if bound <= limit:
                break
            ratio = rel / max(bound, 1e-300)
        # Polak–Ribière β (r − r_old = −step·q): CG stays correct with the K-cycle preconditioner
        beta = -step * zq / rz
        if big:
            _axpy_into_par(p, z, beta)
        else:
            _axpy_into(p, z, beta)
        rz = rz_new
    return x, it, bound


def solve_multigrid(t_hat: np.ndarray, a_h: np.ndarray, a_v: np.ndarray, alpha: float,
                    tol: float = 1e-3, max_iter: int = 200, info: dict | None = None,
                    coarsest: int = 150, kcycle_tol: float = 0.25) -> np.ndarray:
    """Flexible CG from t̂, preconditioned by an aggregation-multigrid K-cycle (float32, zebra line
    Gauss–Seidel smoothing, dense Cholesky on the coarsest level of ≤ ``coarsest`` unknowns), until a
    *guaranteed* bound β ≥ ‖t − t_ref‖ satisfies β ≤ tol/(1 + tol)·‖t‖, hence ‖t − t_ref‖/‖t_ref‖ ≤ tol.

    The bound: A = I + αL with L a positive semi-definite graph Laplacian has λ_min(A) = 1 (the
    constant vector), so ‖e‖² ≤ eᵀAe = rᵀA⁻¹r ≤ ‖r‖² (r the residual). ‖r‖ alone is ~1000× above the
    actual error (the residual lives on the stiff, large-weight edges, which A⁻¹ shrinks); near
    convergence rᵀA⁻¹r is bounded instead by the complementary energy of an explicit splitting of r
    into a pixel part and edge fluxes (:func:`_energy_bound`), 20–60× tighter than ‖r‖ and still a
    proof, which saves 3–5 iterations (it stays 5–17× above the actual error in the cases measured:
    that is the price of the guarantee). CG starts from c·t̂ with c = t̂ᵀt̂/t̂ᵀAt̂ (exact for a constant image; the A-norm
    error of t̂ itself is ~10× larger). ``info`` receives ``iterations`` and ``residual`` (the bound
    β/‖t‖ reached). Uses numba's threads on the large levels (same bits on any thread count)."""
    b = np.ascontiguousarray(t_hat, dtype=np.float64)
    east, south, e32, s32 = _edge_arrays_both(np.ascontiguousarray(a_h, np.float64),
                                              np.ascontiguousarray(a_v, np.float64), float(alpha))
    levels = _hierarchy(np.ones(b.shape, np.float32), e32, s32, coarsest)
    x, it, bound = _fcg(b, east, south, float(tol), int(max_iter), float(kcycle_tol), nb.get_num_threads() == 1,
                        *levels)
    if info is not None:
        info.update(iterations=int(it), residual=float(bound))
    return x


SOLVERS = {"multigrid": solve_multigrid, "direct": solve_direct}


def refine_illumination(t_hat: np.ndarray, alpha: float = 0.15, strategy: int = 3, eps: float = 1e-3,
                        sigma: float = 2.0, solver: str = "multigrid") -> np.ndarray:
    """The refined illumination T (unclamped) for an initial map T̂ in [0, 1]."""
    if solver not in SOLVERS:
        raise ValueError(f"LIME solver must be one of {sorted(SOLVERS)}, got {solver!r}")
    a_h, a_v = smoothness_weights(t_hat, strategy, eps, sigma)
    return SOLVERS[solver](t_hat, a_h, a_v, alpha)
