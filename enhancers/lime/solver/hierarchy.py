"""The multigrid hierarchy as one value: every level's operator and smoother factors, the K-cycle's
vectors on it, and the coarsest level's dense factor, built in one compiled call.

A level is a five-point operator on an H×W grid (:mod:`enhancers.lime.solver.stencil`), float32; the
next is its 2×2 aggregation (:mod:`enhancers.lime.solver.transfer`), down to at most ``coarsest``
unknowns. The per-level parts are named tuples in numba typed lists: compiled code takes them as they
are whatever the depth (a tuple of levels would be a new type, so a new compilation, per depth), and
reads them by name.
"""

from __future__ import annotations

import threading
from typing import NamedTuple

import numba as nb
import numpy as np
from numba.typed import List

from enhancers.lime.solver.dense import _dense_cholesky
from enhancers.lime.solver.smoothing import _column_factors, _row_factors
from enhancers.lime.solver.stencil import _diagonal
from enhancers.lime.solver.transfer import _coarsen


class Level(NamedTuple):
    """One grid: its operator (east[:, W−1] and south[H−1] are 0) and the Thomas factors of its rows'
    and columns' tridiagonal blocks, for the line smoother (:func:`~enhancers.lime.solver.smoothing._smooth`)."""

    mass: np.ndarray
    east: np.ndarray
    south: np.ndarray
    row_inv: np.ndarray
    row_c: np.ndarray
    col_inv: np.ndarray
    col_c: np.ndarray


class Scratch(NamedTuple):
    """The K-cycle's vectors on one level; their contents are never carried from one call to the next."""

    rhs: np.ndarray  # right-hand side: the restricted residual of the level above (level 0: the CG residual)
    x: np.ndarray  # the cycle's result here, prolonged into the level above
    c1: np.ndarray  # first flexible-CG step on this level: the next level's cycle applied to rhs
    v1: np.ndarray  # A c1
    r2: np.ndarray  # rhs − f1·v1: the second step's right-hand side
    c2: np.ndarray  # second step: the next level's cycle applied to r2
    v2: np.ndarray  # A c2


class Hierarchy(NamedTuple):
    """Everything one K-cycle reads and writes, fine level first."""

    levels: List  # typed List of Level
    scratch: List  # typed List of Scratch, one per level
    coarsest_factor: np.ndarray  # lower Cholesky factor of the last level's operator, float64
    dense_work: np.ndarray  # the vector of its triangular solves


def build_hierarchy(east: np.ndarray, south: np.ndarray, coarsest: int) -> Hierarchy:
    """The float32 hierarchy of the fine operator I + (east, south) edges, down to ≤ ``coarsest`` unknowns."""
    levels, factor = _levels(np.ones(east.shape, np.float32), east, south, coarsest)
    return Hierarchy(levels, _scratch_for(levels, (east.shape, coarsest)), factor, np.empty(factor.shape[0]))


@nb.njit(cache=True)
def _levels(mass, east, south, coarsest):
    # compiled, typed lists and all: filling a typed List from Python compiles numba's list methods
    # anew in every process, which numba's cache does not cover
    levels = List()
    while True:
        d = _diagonal(mass, east, south)
        row_inv, row_c = _row_factors(d, east)
        col_inv, col_c = _column_factors(d, south)
        levels.append(Level(mass, east, south, row_inv, row_c, col_inv, col_c))
        if mass.size <= coarsest:
            break
        mass, east, south = _coarsen(mass, east, south)
    factor = _dense_cholesky(mass.astype(np.float64), east.astype(np.float64), south.astype(np.float64))
    return levels, factor


_workspace = threading.local()


def _scratch_for(levels: List, key: tuple) -> List:
    """The scratch vectors, kept per thread for the last (fine shape, coarsest), which fixes every level's
    shape: consecutive frames of a video reuse them instead of allocating and page-faulting ~30 MB at
    960×540 each time."""
    cached = getattr(_workspace, "scratch", None)
    if cached is None or cached[0] != key:
        cached = (key, _new_scratch(levels))
        _workspace.scratch = cached
    return cached[1]


@nb.njit(cache=True)
def _new_scratch(levels):
    scratch = List()
    for level in levels:
        shape = level.mass.shape
        scratch.append(Scratch(np.empty(shape, np.float32), np.empty(shape, np.float32),
                               np.empty(shape, np.float32), np.empty(shape, np.float32),
                               np.empty(shape, np.float32), np.empty(shape, np.float32),
                               np.empty(shape, np.float32)))
    return scratch
