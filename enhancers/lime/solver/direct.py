"""The direct sparse solves: the reference (SuperLU) and the public port's path (the benchmark's baseline)."""

from __future__ import annotations

import numpy as np
import scipy.sparse.linalg as spla

from enhancers.lime.solver.assembly import assemble_matrix, assemble_matrix_loop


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
