"""A level's five-point operator, (A x)_p = mass_p x_p + Σ_edges w (x_p − x_q): products (with the dots the
K-cycle and CG need fused in), residual rows and the diagonal."""

from __future__ import annotations

import numba as nb
import numpy as np

from enhancers.lime.solver.vectors import ROW_BLOCK, _dot, _dot_rows, _n_blocks, _sum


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
def _apply_unit_dot(p, east, south, q):
    """q = A p (unit mass); returns p·q."""
    _apply_unit(p, east, south, q)
    return _dot(p, q)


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
