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
  Gauss–Seidel smoothing, numba-compiled, full resolution. It stops on a residual that provably
  bounds ‖t − t_ref‖/‖t_ref‖ by 1e-3 (see its docstring).
* :func:`assemble_matrix_loop` — a faithful port of how the widely used public Python LIME port
  assembles the matrix (a Python loop over pixels and their neighbours); the benchmark's baseline.

Why this solver: the weights span about five orders of magnitude (α·A_d from ~2 across real edges to
~1.5e5 where T̂ is flat after 8-bit quantisation), so the solution couples pixels hundreds of pixels
apart. Measured at 271×287 (LIME image 1): Jacobi-PCG has 10 % error after 400 iterations;
CG preconditioned and warm-started by the DCT solve of the constant-weight problem (geometric-mean
weight) still has 1.2e-3 error after 300; point red-black Gauss–Seidel aggregation V-cycles need
30–50 PCG iterations (point smoothing fails on the strongly anisotropic couplings along edges).
Line smoothing plus the K-cycle gets below 1e-3 in 8 iterations. See ``toolkit.bench.bench_lime``.
"""

from __future__ import annotations

import cv2
import numba as nb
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
        kernel = gaussian_window(sigma)
        # the window sum of ones is separable: outer product of the 1-D sums
        if gradient.size == 0:
            return np.ones_like(gradient)
        r = len(kernel) // 2
        ones_r = np.convolve(np.ones(gradient.shape[0]), kernel)[r:r + gradient.shape[0]]
        ones_c = np.convolve(np.ones(gradient.shape[1]), kernel)[r:r + gradient.shape[1]]
        return np.outer(ones_r, ones_c) / (np.abs(_window_sum(gradient, kernel)) + eps)
    raise ValueError(f"LIME weight strategy must be 1, 2 or 3, got {strategy!r}")


def smoothness_weights(t_hat: np.ndarray, strategy: int = 3, eps: float = 1e-3,
                       sigma: float = 2.0) -> tuple[np.ndarray, np.ndarray]:
    """(A_h, A_v) = W_d / (|∇_d T̂| + ε): the coefficients of D_dᵀ diag(A_d) D_d."""
    t_hat = np.asarray(t_hat, dtype=np.float64)
    out = []
    for axis in (1, 0):
        g = np.diff(t_hat, axis=axis)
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
# A level is (mass, east, south, diag) on an H×W grid: (A x)_p = mass_p x_p + Σ_edges w (x_p − x_q).
# Coarsening aggregates 2×2 blocks with piecewise-constant interpolation; PᵀAP of such an operator is
# again of this form (mass summed, crossing edges summed), so every level keeps the 5-point layout.

@nb.njit(cache=True)
def _apply(x, mass, east, south, y):
    h, w = x.shape
    for i in range(h):
        for j in range(w):
            xc = x[i, j]
            v = mass[i, j] * xc
            if j + 1 < w:
                v += east[i, j] * (xc - x[i, j + 1])
            if j > 0:
                v += east[i, j - 1] * (xc - x[i, j - 1])
            if i + 1 < h:
                v += south[i, j] * (xc - x[i + 1, j])
            if i > 0:
                v += south[i - 1, j] * (xc - x[i - 1, j])
            y[i, j] = v


@nb.njit(cache=True)
def _residual(x, b, mass, east, south, r):
    _apply(x, mass, east, south, r)
    h, w = x.shape
    for i in range(h):
        for j in range(w):
            r[i, j] = b[i, j] - r[i, j]


@nb.njit(cache=True)
def _diagonal(mass, east, south):
    h, w = mass.shape
    d = mass.copy()
    for i in range(h):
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


@nb.njit(cache=True)
def _coarsen(mass, east, south):
    h, w = mass.shape
    hc, wc = (h + 1) // 2, (w + 1) // 2
    mc = np.zeros((hc, wc), mass.dtype)
    ec = np.zeros((hc, wc), mass.dtype)
    sc = np.zeros((hc, wc), mass.dtype)
    for i in range(h):
        for j in range(w):
            mc[i >> 1, j >> 1] += mass[i, j]
            if (j & 1) == 1 and j + 1 < w:
                ec[i >> 1, j >> 1] += east[i, j]
            if (i & 1) == 1 and i + 1 < h:
                sc[i >> 1, j >> 1] += south[i, j]
    return mc, ec, sc


@nb.njit(cache=True)
def _restrict(r, rc):
    rc[:] = 0.0
    h, w = r.shape
    for i in range(h):
        for j in range(w):
            rc[i >> 1, j >> 1] += r[i, j]


@nb.njit(cache=True)
def _prolong_add(x, xc):
    h, w = x.shape
    for i in range(h):
        for j in range(w):
            x[i, j] += xc[i >> 1, j >> 1]


@nb.njit(cache=True)
def _line_factors(d, east, south):
    """Thomas-algorithm factors of every row's and every column's tridiagonal block (they depend
    on the level's operator only, so each sweep is left with multiply-adds, no divisions)."""
    h, w = d.shape
    row_inv = np.empty((h, w), d.dtype)
    row_c = np.empty((h, w), d.dtype)
    for i in range(h):
        row_inv[i, 0] = 1.0 / d[i, 0]
        row_c[i, 0] = east[i, 0] * row_inv[i, 0]
        for j in range(1, w):
            row_inv[i, j] = 1.0 / (d[i, j] - east[i, j - 1] * row_c[i, j - 1])
            row_c[i, j] = east[i, j] * row_inv[i, j]
    col_inv = np.empty((h, w), d.dtype)
    col_c = np.empty((h, w), d.dtype)
    for j in range(w):
        col_inv[0, j] = 1.0 / d[0, j]
        col_c[0, j] = south[0, j] * col_inv[0, j]
    for i in range(1, h):
        for j in range(w):
            col_inv[i, j] = 1.0 / (d[i, j] - south[i - 1, j] * col_c[i - 1, j])
            col_c[i, j] = south[i, j] * col_inv[i, j]
    return row_inv, row_c, col_inv, col_c


@nb.njit(cache=True)
def _row_lines(x, b, east, south, inv, c, first, reverse):
    """Gauss–Seidel on whole rows of one parity (zebra): each row is a tridiagonal solve. The rows
    of one parity only read rows of the other, so the forward pass can write into ``x`` in place."""
    h, w = x.shape
    n = (h - first + 1) // 2
    for k in range(n):
        i = first + 2 * (n - 1 - k if reverse else k)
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


@nb.njit(cache=True)
def _column_lines(x, b, east, south, inv, c, first):
    """Zebra Gauss–Seidel on columns of one parity, all swept together row by row so that memory
    access stays row-major and the inner loop vectorises (columns of one parity do not couple)."""
    h, w = x.shape
    for i in range(h):
        for j in range(first, w, 2):
            rhs = b[i, j]
            if j > 0:
                rhs += east[i, j - 1] * x[i, j - 1]
            if j + 1 < w:
                rhs += east[i, j] * x[i, j + 1]
            if i > 0:
                rhs += south[i - 1, j] * x[i - 1, j]
            x[i, j] = rhs * inv[i, j]
    for i in range(h - 2, -1, -1):
        for j in range(first, w, 2):
            x[i, j] += c[i, j] * x[i + 1, j]


@nb.njit(cache=True)
def _dot(a, b):
    s = 0.0
    h, w = a.shape
    for i in range(h):
        for j in range(w):
            s += a[i, j] * b[i, j]
    return s


class MultigridPreconditioner:
    """Aggregation multigrid with Notay's K-cycle; its application is a fixed symmetric operator up to
    the K-cycle's inner Krylov steps, hence the flexible CG outside."""

    def __init__(self, mass, east, south, coarsest: int = 2500, kcycle_tol: float = 0.25,
                 dtype=np.float32):
        # float32 halves the memory traffic of the sweeps; the preconditioner needs no more
        # precision (the outer CG, in float64, corrects its rounding like any other inexactness)
        mass, east, south = (np.ascontiguousarray(a, dtype) for a in (mass, east, south))
        self.dtype = dtype
        self.levels = []
        while True:
            d = _diagonal(mass, east, south)
            self.levels.append((mass, east, south, _line_factors(d, east, south)))
            if mass.size <= coarsest or min(mass.shape) < 3:
                break
            mass, east, south = _coarsen(mass, east, south)
        mass, east, south, _ = self.levels[-1]
        # the coarsest level (a few thousand unknowns) is solved exactly: its sparse LU costs ~1 ms
        a_h, a_v = east[:, :-1], south[:-1]
        lumped = assemble_matrix(a_h.astype(np.float64), a_v.astype(np.float64), 1.0) + sp.diags(mass.ravel() - 1.0)
        self.coarse_lu = spla.splu(sp.csc_matrix(lumped), permc_spec="MMD_AT_PLUS_A")
        self.kcycle_tol = kcycle_tol

    @staticmethod
    def _smooth_pre(x, b, f, east, south):
        row_inv, row_c, col_inv, col_c = f
        _row_lines(x, b, east, south, row_inv, row_c, 0, False)
        _row_lines(x, b, east, south, row_inv, row_c, 1, False)
        _column_lines(x, b, east, south, col_inv, col_c, 0)
        _column_lines(x, b, east, south, col_inv, col_c, 1)

    @staticmethod
    def _smooth_post(x, b, f, east, south):
        # the reverse order of the pre-smoother keeps the cycle symmetric (CG needs an SPD operator)
        row_inv, row_c, col_inv, col_c = f
        _column_lines(x, b, east, south, col_inv, col_c, 1)
        _column_lines(x, b, east, south, col_inv, col_c, 0)
        _row_lines(x, b, east, south, row_inv, row_c, 1, True)
        _row_lines(x, b, east, south, row_inv, row_c, 0, True)

    def __call__(self, r):
        """z ≈ A⁻¹ r, in float64 like ``r``."""
        return self.cycle(r.astype(self.dtype)).astype(np.float64)

    def cycle(self, b, level: int = 0):
        mass, east, south, d = self.levels[level]
        if level == len(self.levels) - 1:
            return self.coarse_lu.solve(b.ravel().astype(np.float64)).reshape(b.shape).astype(self.dtype)
        x = np.zeros_like(b)
        self._smooth_pre(x, b, d, east, south)
        r = np.empty_like(b)
        _residual(x, b, mass, east, south, r)
        rc = np.empty_like(self.levels[level + 1][0])
        _restrict(r, rc)
        _prolong_add(x, self._krylov(rc, level + 1))
        self._smooth_post(x, b, d, east, south)
        return x

    def _krylov(self, r, level: int):
        """Two flexible-CG steps on the coarse level (Notay 2008), each preconditioned by its cycle;
        the second is skipped when the first already reduced the residual enough."""
        if level == len(self.levels) - 1:
            return self.coarse_lu.solve(r.ravel().astype(np.float64)).reshape(r.shape).astype(self.dtype)
        mass, east, south, _ = self.levels[level]
        c1 = self.cycle(r, level)
        v1 = np.empty_like(r)
        _apply(c1, mass, east, south, v1)
        rho1, a1 = _dot(c1, v1), _dot(c1, r)
        r2 = r - (a1 / rho1) * v1
        if _dot(r2, r2) <= self.kcycle_tol ** 2 * _dot(r, r):
            return (a1 / rho1) * c1
        c2 = self.cycle(r2, level)
        v2 = np.empty_like(r)
        _apply(c2, mass, east, south, v2)
        gamma, beta, a2 = _dot(c2, v1), _dot(c2, v2), _dot(c2, r2)
        rho2 = beta - gamma * gamma / rho1
        return (a1 / rho1 - gamma * a2 / (rho1 * rho2)) * c1 + (a2 / rho2) * c2


def solve_multigrid(t_hat: np.ndarray, a_h: np.ndarray, a_v: np.ndarray, alpha: float,
                    tol: float = 9.9e-4, max_iter: int = 200, info: dict | None = None) -> np.ndarray:
    """Flexible CG from t̂, preconditioned by :class:`MultigridPreconditioner`, until
    ‖t̂ − A t‖ ≤ tol·‖t‖.

    That stop *guarantees* ‖t − t_ref‖/‖t_ref‖ ≤ tol/(1 − tol) (≤ 1e-3 by default, up to rounding):
    A = I + αL with L a positive semi-definite graph Laplacian has smallest eigenvalue 1 (the
    constant vector), so ‖A⁻¹‖₂ = 1 and the error is never larger than the residual. For strategy
    III the actual error is ~100× below the bound; strategy I converges in a few iterations, and
    strategy II, whose weights reach 1/ε², takes the most. ``info`` receives ``iterations`` and
    ``residual`` (‖r‖/‖t‖)."""
    b = np.ascontiguousarray(t_hat, dtype=np.float64)
    east, south = _edge_arrays(a_h, a_v, alpha)
    mass = np.ones_like(b)
    precond = MultigridPreconditioner(mass, east, south)
    x = b.copy()
    r = np.empty_like(b)
    _residual(x, b, mass, east, south, r)
    z = precond(r)
    p = z.copy()
    rz = _dot(r, z)
    q = np.empty_like(b)
    it, rr, xx = 0, _dot(r, r), _dot(x, x)
    while rr > tol * tol * xx and it < max_iter:
        _apply(p, mass, east, south, q)
        step = rz / _dot(p, q)
        x += step * p
        r_old = r.copy()
        r -= step * q
        it += 1
        rr, xx = _dot(r, r), _dot(x, x)
        if rr <= tol * tol * xx:
            break
        z = precond(r)
        rz_new = _dot(r, z)
        # Polak–Ribière β: CG stays correct with the (slightly nonlinear) K-cycle preconditioner
        p = z + (_dot(z, r - r_old) / rz) * p
        rz = rz_new
    if info is not None:
        info.update(iterations=it, residual=float(np.sqrt(rr / max(xx, 1e-300))))
    return x


SOLVERS = {"multigrid": solve_multigrid, "direct": solve_direct}


def refine_illumination(t_hat: np.ndarray, alpha: float = 0.15, strategy: int = 3, eps: float = 1e-3,
                        sigma: float = 2.0, solver: str = "multigrid") -> np.ndarray:
    """The refined illumination T (unclamped) for an initial map T̂ in [0, 1]."""
    if solver not in SOLVERS:
        raise ValueError(f"LIME solver must be one of {sorted(SOLVERS)}, got {solver!r}")
    a_h, a_v = smoothness_weights(t_hat, strategy, eps, sigma)
    return SOLVERS[solver](t_hat, a_h, a_v, alpha)
