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
  Gauss–Seidel smoothing, numba-compiled, full resolution; after the edge arrays and the hierarchy
  (one compiled call each), the whole iteration is one compiled call. It stops on a computed upper
  bound of ‖t − t_ref‖ (the residual, or near convergence a tighter complementary-energy bound) that
  guarantees ‖t − t_ref‖/‖t_ref‖ ≤ 1e-3 (see its docstring).
* :func:`assemble_matrix_loop` / :func:`solve_direct_loop` — a faithful port of how the widely used
  public Python LIME port assembles the matrix (a Python loop over pixels and their neighbours) and
  solves it; the benchmark's baseline.

The names in ``__all__`` are the public surface (the enhancer, the tests and
:mod:`enhancers.lime.measure` use them); the modules hold one job each:

* ``weights`` — W_d of strategies I–III and A_d;
* ``assembly`` — the coefficients as edge grids, and the sparse matrix (vectorised and loop port);
* ``direct`` — the direct sparse solves;
* ``multigrid`` — :func:`solve_multigrid`: the outer flexible CG and its stopping rule;
* ``hierarchy`` — the levels, the K-cycle's vectors and the coarsest factor as one named tuple;
* ``kcycle`` — the preconditioner, one K-cycle;
* ``smoothing`` — zebra line Gauss–Seidel; ``stencil`` — a level's five-point operator;
  ``transfer`` — coarsening, restriction, prolongation; ``dense`` — the coarsest level's solve;
* ``bound`` — the complementary-energy bound; ``vectors`` — dots and updates, serial and threaded.

The kernels are compiled with ``cache=True``. numba keys each cache entry on its own module file
only: a kernel whose callee in *another* module changed keeps its stale machine code, so after
editing a kernel delete ``enhancers/lime/solver/__pycache__`` (or touch the callers' modules).

Why this solver and how it was chosen (the measurements): ``docs/lime_solver.md``. The pieces are fixed
by the array shapes, so the result is the same bits on any number of threads (tested); speed:
``toolkit bench lime``.
"""

from __future__ import annotations

import numpy as np

from enhancers.lime.solver.assembly import assemble_matrix, assemble_matrix_loop
from enhancers.lime.solver.direct import solve_direct, solve_direct_loop
from enhancers.lime.solver.multigrid import solve_multigrid
from enhancers.lime.solver.weights import STRATEGIES, gaussian_window, smoothness_weights, strategy_weights

__all__ = ["SOLVERS", "STRATEGIES", "assemble_matrix", "assemble_matrix_loop", "gaussian_window",
           "refine_illumination", "smoothness_weights", "solve_direct", "solve_direct_loop", "solve_multigrid",
           "strategy_weights"]

SOLVERS = {"multigrid": solve_multigrid, "direct": solve_direct}


def refine_illumination(t_hat: np.ndarray, alpha: float = 0.15, strategy: int = 3, eps: float = 1e-3,
                        sigma: float = 2.0, solver: str = "multigrid") -> np.ndarray:
    """The refined illumination T (unclamped) for an initial map T̂ in [0, 1]."""
    if solver not in SOLVERS:
        raise ValueError(f"LIME solver must be one of {sorted(SOLVERS)}, got {solver!r}")
    a_h, a_v = smoothness_weights(t_hat, strategy, eps, sigma)
    return SOLVERS[solver](t_hat, a_h, a_v, alpha)
