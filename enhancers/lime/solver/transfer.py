"""Between levels: 2×2 aggregation (the Galerkin coarse operator PᵀAP), the restricted residual Pᵀ(b − A x)
and the piecewise-constant prolongation x += P x_c.

PᵀAP of a five-point operator is again one (mass summed, crossing edges summed), so every level keeps
the layout of :mod:`enhancers.lime.solver.stencil`."""

from __future__ import annotations

import numba as nb
import numpy as np

from enhancers.lime.solver.stencil import _residual_row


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


@nb.njit(cache=True)
def _prolong_add(x, xc):
    h, w = x.shape
    for i in range(h):
        for j in range(w):
            x[i, j] += xc[i >> 1, j >> 1]


@nb.njit(cache=True, parallel=True)
def _prolong_add_par(x, xc):
    h, w = x.shape
    for i in nb.prange(h):
        for j in range(w):
            x[i, j] += xc[i >> 1, j >> 1]
