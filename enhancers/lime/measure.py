"""The LIME plug-in's measurement API: the refinement problems and the steps that ``toolkit bench lime``
times and checks, so that a benchmark calls these documented functions rather than the solver's modules.

A :class:`Problem` is one image's linear system with LIME's default weights (strategy III, σ 2,
ε 1e-3). The methods, by name:

* refinement (weights + solve, from T̂: what a frame pays), :data:`REFINEMENTS`:
  ``"loop port"`` (the public Python port: loop assembly + scipy's default spsolve),
  ``"reference"`` (vectorised assembly + SuperLU, the reference), ``"multigrid"`` (the default);
* assembly alone, :data:`ASSEMBLIES`: ``"loop port"``, ``"vectorised"``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from enhancers.lime.solver import (assemble_matrix, assemble_matrix_loop, smoothness_weights, solve_direct,
                                   solve_direct_loop, solve_multigrid)

ALPHA = 0.15  # LIME's default α

REFINEMENTS = {"loop port": solve_direct_loop, "reference": solve_direct, "multigrid": solve_multigrid}
ASSEMBLIES = {"loop port": assemble_matrix_loop, "vectorised": assemble_matrix}


@dataclass(frozen=True)
class Problem:
    """T̂ = max-RGB / 255 of one BGR image and its smoothness coefficients (A_h, A_v), for α = ``alpha``."""

    t_hat: np.ndarray
    a_h: np.ndarray
    a_v: np.ndarray
    alpha: float = ALPHA

    @classmethod
    def from_bgr(cls, bgr: np.ndarray, alpha: float = ALPHA) -> Problem:
        t_hat = bgr.max(axis=2).astype(np.float64) / 255.0
        return cls(t_hat, *smoothness_weights(t_hat), alpha)


@dataclass(frozen=True)
class Accuracy:
    """The multigrid solution against the direct reference on one problem."""

    iterations: int
    guaranteed: float  # the proven bound on ‖t − t_ref‖/‖t‖ at which the solver stopped
    relative_error: float  # measured ‖t − t_ref‖/‖t_ref‖


def timed_refinement(problem: Problem, method: str) -> Callable[[], np.ndarray]:
    """A call that refines ``problem.t_hat`` by ``method`` (a key of :data:`REFINEMENTS`), weights included."""
    solve = REFINEMENTS[method]
    return lambda: solve(problem.t_hat, *smoothness_weights(problem.t_hat), problem.alpha)


def timed_assembly(problem: Problem, method: str) -> Callable[[], object]:
    """A call that assembles ``problem``'s sparse matrix by ``method`` (a key of :data:`ASSEMBLIES`)."""
    assemble = ASSEMBLIES[method]
    return lambda: assemble(problem.a_h, problem.a_v, problem.alpha)


def multigrid_accuracy(problem: Problem) -> Accuracy:
    """Solves ``problem`` by the multigrid and by the direct reference, and compares them. The first call
    in a process also loads (or compiles) the multigrid's kernels: call it before timing."""
    info: dict = {}
    fast = solve_multigrid(problem.t_hat, problem.a_h, problem.a_v, problem.alpha, info=info)
    ref = solve_direct(problem.t_hat, problem.a_h, problem.a_v, problem.alpha)
    return Accuracy(int(info["iterations"]), float(info["residual"]),
                    float(np.linalg.norm(fast - ref) / np.linalg.norm(ref)))
