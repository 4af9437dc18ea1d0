"""The preconditioner: one K-cycle (Notay's Krylov-accelerated multigrid cycle) over the float32 hierarchy,
applied to a float64 residual."""

from __future__ import annotations

import numba as nb
import numpy as np

from enhancers.lime.solver.dense import _dense_solve
from enhancers.lime.solver.smoothing import _smooth
from enhancers.lime.solver.stencil import _apply_dots, _apply_dots3, _apply_dots_par
from enhancers.lime.solver.transfer import _prolong_add, _prolong_add_par, _residual_restrict, _residual_restrict_par
from enhancers.lime.solver.vectors import (PARALLEL_MIN, _combine_par, _residual_update_par, _scale_into_par,
                                           _unscale_dots_par)


@nb.njit(cache=True, fastmath=True)
def _precond(r, scale, q, z, hierarchy, ktol, one_thread):
    """z ← one K-cycle applied to r (float64 in and out, float32 inside); returns (r·z, z·q).

    r is scaled by 1/scale (scale = max |r|) first, so that float32 neither underflows nor overflows
    (the cycle is homogeneous: M⁻¹(s r) = s M⁻¹r)."""
    h, w = r.shape
    top = hierarchy.scratch[0]
    b32, z32 = top.rhs, top.x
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
    _kcycle(hierarchy, ktol, one_thread)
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


@nb.njit(cache=True)
def _kcycle(hierarchy, ktol, one_thread):
    """scratch[0].x ← M⁻¹ scratch[0].rhs, one K-cycle (Notay): on each level, pre-smoothing, the residual
    restricted to the next level, there two flexible-CG steps each preconditioned by the next level's
    cycle (the second skipped when the first reduced the residual below ktol), prolongation,
    post-smoothing.

    Written as a loop over an explicit per-level state (``coarse_step``: the first or second coarse step in
    progress) rather than by recursion: numba cannot reload recursive functions from its cache."""
    levels, scratch = hierarchy.levels, hierarchy.scratch
    n = len(levels)
    last = n - 1
    coarse_step = np.zeros(n, np.int64)
    f1s, rho1s = np.zeros(n), np.zeros(n)  # the first step's coefficients, which the second needs
    lev = 0
    entering = True
    while True:
        if entering:
            b, x = _cycle_vectors(scratch[lev], lev, coarse_step[lev])
            if lev == last:  # a single level: the solve is exact
                _dense_solve(hierarchy.coarsest_factor, b, x, hierarchy.dense_work)
                return
            k = lev + 1
            _presmooth_restrict(levels[lev], b, x, scratch[k].rhs, one_thread)
            if k == last:
                _dense_solve(hierarchy.coarsest_factor, scratch[k].rhs, scratch[k].x, hierarchy.dense_work)
            else:
                coarse_step[k] = 1
                lev = k
                continue
        else:
            k = lev + 1
            if coarse_step[k] == 1:
                f1, rho1, second = _first_coarse_step(levels[k], scratch[k], ktol)
                if second:
                    f1s[k], rho1s[k] = f1, rho1
                    coarse_step[k] = 2
                    lev = k
                    entering = True
                    continue
            else:
                _second_coarse_step(levels[k], scratch[k], f1s[k], rho1s[k])
        # level lev's coarse correction is in scratch[lev + 1].x
        b, x = _cycle_vectors(scratch[lev], lev, coarse_step[lev])
        _prolong_postsmooth(levels[lev], b, x, scratch[lev + 1].x, one_thread)
        if lev == 0:
            return
        lev -= 1
        entering = False


@nb.njit(cache=True)
def _cycle_vectors(s, lev, coarse_step):
    """(right-hand side, result) of the cycle now running on level ``lev``: below the fine level, the
    first coarse step solves for c1 from rhs, the second for c2 from r2."""
    if lev == 0:
        return s.rhs, s.x
    if coarse_step == 1:
        return s.rhs, s.c1
    return s.r2, s.c2


@nb.njit(cache=True)
def _presmooth_restrict(level, b, x, coarse_rhs, one_thread):
    """x ← the pre-smoother from 0 on A x = b; coarse_rhs ← Pᵀ(b − A x)."""
    x[:] = 0.0
    _smooth(x, b, level, False, one_thread)
    if x.size >= PARALLEL_MIN:
        _residual_restrict_par(x, b, level.mass, level.east, level.south, coarse_rhs)
    else:
        _residual_restrict(x, b, level.mass, level.east, level.south, coarse_rhs)


@nb.njit(cache=True)
def _prolong_postsmooth(level, b, x, coarse_x, one_thread):
    """x += P coarse_x, then the post-smoother on A x = b."""
    if x.size >= PARALLEL_MIN:
        _prolong_add_par(x, coarse_x)
    else:
        _prolong_add(x, coarse_x)
    _smooth(x, b, level, True, one_thread)


@nb.njit(cache=True)
def _first_coarse_step(level, s, ktol):
    """With c1 (the next level's cycle on rhs) done: v1 = A c1, f1 = c1·rhs / c1·v1, r2 = rhs − f1·v1.
    Returns (f1, c1·v1, whether a second step is due: ‖r2‖ > ktol·‖rhs‖); if not, x = f1·c1."""
    rk, xk, c1, v1, r2 = s.rhs, s.x, s.c1, s.v1, s.r2
    hk, wk = rk.shape
    big = rk.size >= PARALLEL_MIN
    if big:
        rho1, a1, rr = _apply_dots_par(c1, level.mass, level.east, level.south, v1, c1, v1, c1, rk, rk, rk)
        f1 = a1 / rho1
        r2r2 = _residual_update_par(rk, f1, v1, r2)
    else:
        rho1, a1, rr = _apply_dots(c1, level.mass, level.east, level.south, v1, rk)
        f1 = a1 / rho1
        r2r2 = 0.0
        for i in range(hk):
            for j in range(wk):
                v = rk[i, j] - f1 * v1[i, j]
                r2[i, j] = v
                r2r2 += v * v
    if r2r2 > ktol * ktol * rr:
        return f1, rho1, True
    if big:
        _combine_par(xk, f1, c1, 0.0, c1)
    else:
        for i in range(hk):
            for j in range(wk):
                xk[i, j] = f1 * c1[i, j]
    return f1, rho1, False


@nb.njit(cache=True)
def _second_coarse_step(level, s, f1, rho1):
    """With c2 (the next level's cycle on r2) done: x = the combination of c1 and c2 that minimises the
    energy error, c2 made A-orthogonal to c1 (flexible CG's second step)."""
    xk, c1, v1, r2, c2, v2 = s.x, s.c1, s.v1, s.r2, s.c2, s.v2
    hk, wk = xk.shape
    big = xk.size >= PARALLEL_MIN
    if big:
        gamma, beta, a2 = _apply_dots_par(c2, level.mass, level.east, level.south, v2, c2, v1, c2, v2, c2, r2)
    else:
        gamma, beta, a2 = _apply_dots3(c2, level.mass, level.east, level.south, v2, v1, r2)
    rho2 = beta - gamma * gamma / rho1
    g1, g2 = f1 - gamma * a2 / (rho1 * rho2), a2 / rho2
    if big:
        _combine_par(xk, g1, c1, g2, c2)
    else:
        for i in range(hk):
            for j in range(wk):
                xk[i, j] = g1 * c1[i, j] + g2 * c2[i, j]
