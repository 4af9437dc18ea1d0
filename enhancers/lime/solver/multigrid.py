"""The default solver: flexible CG preconditioned by the K-cycle, with a guaranteed stopping bound."""

from __future__ import annotations

import numba as nb
import numpy as np

from enhancers.lime.solver.assembly import _edge_arrays_both
from enhancers.lime.solver.bound import _bound_factors, _energy_bound
from enhancers.lime.solver.hierarchy import build_hierarchy
from enhancers.lime.solver.kcycle import _precond
from enhancers.lime.solver.stencil import _apply_dot_par, _apply_unit, _apply_unit_dot
from enhancers.lime.solver.vectors import (PARALLEL_MIN, _axpy_into, _axpy_into_par, _cg_update, _cg_update_par, _dot,
                                           _dot_any, _max_abs, _max_abs_par)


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
    into a pixel part and edge fluxes (:func:`~enhancers.lime.solver.bound._energy_bound`), 20–60×
    tighter than ‖r‖ and still a proof, which saves 3–5 iterations (it stays 5–17× above the actual
    error in the cases measured: that is the price of the guarantee). CG starts from c·t̂ with
    c = t̂ᵀt̂/t̂ᵀAt̂ (exact for a constant image; the A-norm error of t̂ itself is ~10× larger).
    ``info``, if given, receives ``iterations`` and ``residual`` (the bound β/‖t‖ reached). Uses
    numba's threads on the large levels (same bits on any thread count)."""
    b = np.ascontiguousarray(t_hat, dtype=np.float64)
    east, south, e32, s32 = _edge_arrays_both(np.ascontiguousarray(a_h, np.float64),
                                              np.ascontiguousarray(a_v, np.float64), float(alpha))
    hierarchy = build_hierarchy(e32, s32, coarsest)
    x, it, bound = _fcg(b, east, south, float(tol), int(max_iter), float(kcycle_tol), nb.get_num_threads() == 1,
                        hierarchy)
    if info is not None:
        info.update(iterations=int(it), residual=float(bound))
    return x


@nb.njit(cache=True)
def _fcg(b, east, south, tol, max_iter, ktol, one_thread, hierarchy):
    """Flexible CG from c·b, preconditioned by one K-cycle of the float32 hierarchy per step, until
    a guaranteed bound on ‖x − x_ref‖ is ≤ tol/(1 + tol)·‖x‖ (see :func:`solve_multigrid`)."""
    h, w = b.shape
    # the stopping bound's arrays, set up on its first use
    empty = np.empty((0, 0))
    factors = (empty, empty, empty, empty)
    w1, w2, w3, w4 = empty, empty, empty, empty
    x, r = _energy_start(b, east, south)
    z = np.empty((h, w))
    big = b.size >= PARALLEL_MIN
    rz, _ = _precond(r, _max_abs_par(r) if big else _max_abs(r), r, z, hierarchy, ktol, one_thread)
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
        step, rr, xx, rmax = _cg_step(x, r, p, q, rz, east, south, big)
        it += 1
        if rr <= limit * limit * xx:
            bound = np.sqrt(rr / max(xx, 1e-300))
            break
        rz_new, zq = _precond(r, rmax, q, z, hierarchy, ktol, one_thread)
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


@nb.njit(cache=True)
def _energy_start(b, east, south):
    """(x, b − A x) for x = c·b, c = bᵀb / bᵀAb: the multiple of b closest to the solution in the energy
    norm, much nearer than b itself (whose residual αLb is huge on the stiff edges), exact for a
    constant image."""
    h, w = b.shape
    r = np.empty((h, w))
    _apply_unit(b, east, south, r)
    bab = _dot(b, r)
    c = _dot(b, b) / bab if bab > 0 else 0.0
    x = np.empty((h, w))
    for i in range(h):
        for j in range(w):
            x[i, j] = c * b[i, j]
            r[i, j] = b[i, j] - c * r[i, j]
    return x, r


@nb.njit(cache=True)
def _cg_step(x, r, p, q, rz, east, south, big):
    """q = A p, step = rz / p·q, x += step·p, r −= step·q; returns (step, ‖r‖², ‖x‖², max |r|)."""
    if big:
        step = rz / _apply_dot_par(p, east, east, south, q, True)
        rr, xx, rmax = _cg_update_par(x, r, p, q, step)
    else:
        step = rz / _apply_unit_dot(p, east, south, q)
        rr, xx, rmax = _cg_update(x, r, p, q, step)
    return step, rr, xx, rmax
