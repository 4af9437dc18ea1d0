"""Grid-vector kernels of the multigrid solver (dots, axpys, CG updates, scalings), serial and on numba's
threads in pieces fixed by the array's shape, so that the result is the same bits on any thread count.

Levels of at least PARALLEL_MIN unknowns (the fine level and the next one or two) run their sweeps
and vector operations on numba's threads (``numba.set_num_threads`` / NUMBA_NUM_THREADS; the
runner's worker processes set 1); smaller ones stay on one (with the limit at 4096 the 287² and
960×540 timings were no better). The work is cut into pieces fixed by the array's shape alone
(blocks of ROW_BLOCK rows, pieces of columns) and sums are taken per piece, then added
in order: the result is the same bits on any number of threads.
"""

from __future__ import annotations

import numba as nb
import numpy as np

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
def _dot(a, b):
    # fastmath: lets the sum be reassociated (vectorised); float64 rounding stays ~1e-16 relative
    s = 0.0
    h, w = a.shape
    for i in range(h):
        for j in range(w):
            s += a[i, j] * b[i, j]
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


@nb.njit(cache=True, fastmath=True, parallel=True)
def _subtract_par(r, a, out):
    h, w = r.shape
    for i in nb.prange(h):
        for j in range(w):
            out[i, j] = r[i, j] - a[i, j]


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


@nb.njit(cache=True, fastmath=True, parallel=True)
def _cg_update_par(x, r, p, q, step):
    """:func:`_cg_update` on threads."""
    h = x.shape[0]
    n = _n_blocks(h)
    prr, pxx, pmax = np.empty(n), np.empty(n), np.empty(n)
    for k in nb.prange(n):
        prr[k], pxx[k], pmax[k] = _cg_update_rows(x, r, p, q, step, k * ROW_BLOCK, min(h, (k + 1) * ROW_BLOCK))
    return _sum(prr), _sum(pxx), pmax.max()


@nb.njit(cache=True)
def _axpy_into(p, z, beta):
    """p ← z + beta·p."""
    h, w = p.shape
    for i in range(h):
        for j in range(w):
            p[i, j] = z[i, j] + beta * p[i, j]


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


@nb.njit(cache=True, fastmath=True)
def _max_abs(a):
    m = 0.0
    h, w = a.shape
    for i in range(h):
        for j in range(w):
            m = max(m, abs(a[i, j]))
    return m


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
