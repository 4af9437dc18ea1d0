"""The fast solver's stopping bound: an upper bound on rᵀA⁻¹r from the complementary energy of an explicit
splitting of the residual (tridiagonal solves per column, then per row), float64 on numba's threads."""

from __future__ import annotations

import numba as nb
import numpy as np

from enhancers.lime.solver.smoothing import _column_chunks, _column_factors
from enhancers.lime.solver.vectors import ROW_BLOCK, _dot_par, _n_blocks, _subtract_par, _sum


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
