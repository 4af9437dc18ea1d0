"""The coarsest level's exact solve: a dense Cholesky factor (float64) and its two triangular solves."""

from __future__ import annotations

import numba as nb
import numpy as np

from enhancers.lime.solver.stencil import _diagonal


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
