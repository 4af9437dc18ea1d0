"""The multigrid smoother: zebra line Gauss–Seidel (every row, then every column, a tridiagonal solve) with
Thomas factors computed once per level, on one thread or on numba's in column pieces."""

from __future__ import annotations

import numba as nb
import numpy as np

from enhancers.lime.solver.vectors import PARALLEL_MIN


@nb.njit(cache=True, parallel=True)
def _row_factors(d, east):
    """Thomas-algorithm factors of every row's tridiagonal block (they depend on the level's operator
    only, so each sweep is left with multiply-adds, no divisions); eight rows at a time, whose
    recurrences are independent, to hide the division latency."""
    h, w = d.shape
    row_inv = np.empty((h, w), d.dtype)
    row_c = np.empty((h, w), d.dtype)
    for k in nb.prange((h + 7) // 8):
        i0 = 8 * k
        i1 = min(i0 + 8, h)
        for i in range(i0, i1):
            row_inv[i, 0] = 1.0 / d[i, 0]
            row_c[i, 0] = east[i, 0] * row_inv[i, 0]
        for j in range(1, w):
            for i in range(i0, i1):
                v = 1.0 / (d[i, j] - east[i, j - 1] * row_c[i, j - 1])
                row_inv[i, j] = v
                row_c[i, j] = east[i, j] * v
    return row_inv, row_c


@nb.njit(cache=True, parallel=True)
def _column_factors(d, south):
    h, w = d.shape
    col_inv = np.empty((h, w), d.dtype)
    col_c = np.empty((h, w), d.dtype)
    n, width = _column_chunks(w)
    for k in nb.prange(n):  # pieces of columns, each swept row by row along memory
        # unsigned: no wrap-around test, vectorised (see _column_piece)
        j0 = np.uint64(min(w, k * width))
        j1 = np.uint64(min(w, k * width + width))
        for j in range(j0, j1):
            col_inv[0, j] = 1.0 / d[0, j]
            col_c[0, j] = south[0, j] * col_inv[0, j]
        for i in range(1, h):
            for j in range(j0, j1):
                col_inv[i, j] = 1.0 / (d[i, j] - south[i - 1, j] * col_c[i - 1, j])
                col_c[i, j] = south[i, j] * col_inv[i, j]
    return col_inv, col_c


@nb.njit(cache=True)
def _column_chunks(w):
    """Column pieces for the threads: 2 per started 1024 columns, of even width (a function of the
    width alone; wide pieces keep the row-by-row sweep streaming along memory)."""
    n = 2 * ((w + 1023) // 1024)
    width = (w + n - 1) // n
    return n, width + (width & 1)


@nb.njit(cache=True, fastmath=True)
def _row_line(x, b, east, south, inv, c, i):
    h, w = x.shape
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


@nb.njit(cache=True, fastmath=True)
def _row_quad(x, b, east, south, inv, c, i0, i1, i2, i3):
    """Four interior rows of one parity solved interleaved (independent Thomas recurrences)."""
    w = x.shape[1]
    x[i0, 0] = (b[i0, 0] + south[i0 - 1, 0] * x[i0 - 1, 0] + south[i0, 0] * x[i0 + 1, 0]) * inv[i0, 0]
    x[i1, 0] = (b[i1, 0] + south[i1 - 1, 0] * x[i1 - 1, 0] + south[i1, 0] * x[i1 + 1, 0]) * inv[i1, 0]
    x[i2, 0] = (b[i2, 0] + south[i2 - 1, 0] * x[i2 - 1, 0] + south[i2, 0] * x[i2 + 1, 0]) * inv[i2, 0]
    x[i3, 0] = (b[i3, 0] + south[i3 - 1, 0] * x[i3 - 1, 0] + south[i3, 0] * x[i3 + 1, 0]) * inv[i3, 0]
    for j in range(1, w):
        x[i0, j] = (b[i0, j] + south[i0 - 1, j] * x[i0 - 1, j] + south[i0, j] * x[i0 + 1, j]
                    + east[i0, j - 1] * x[i0, j - 1]) * inv[i0, j]
        x[i1, j] = (b[i1, j] + south[i1 - 1, j] * x[i1 - 1, j] + south[i1, j] * x[i1 + 1, j]
                    + east[i1, j - 1] * x[i1, j - 1]) * inv[i1, j]
        x[i2, j] = (b[i2, j] + south[i2 - 1, j] * x[i2 - 1, j] + south[i2, j] * x[i2 + 1, j]
                    + east[i2, j - 1] * x[i2, j - 1]) * inv[i2, j]
        x[i3, j] = (b[i3, j] + south[i3 - 1, j] * x[i3 - 1, j] + south[i3, j] * x[i3 + 1, j]
                    + east[i3, j - 1] * x[i3, j - 1]) * inv[i3, j]
    for j in range(w - 2, -1, -1):
        x[i0, j] += c[i0, j] * x[i0, j + 1]
        x[i1, j] += c[i1, j] * x[i1, j + 1]
        x[i2, j] += c[i2, j] * x[i2, j + 1]
        x[i3, j] += c[i3, j] * x[i3, j + 1]


@nb.njit(cache=True, fastmath=True)
def _row_lines(x, b, east, south, inv, c, first):
    """Gauss–Seidel on whole rows of one parity (zebra): each row is a tridiagonal solve. Rows of one
    parity only read rows of the other, so they are solved in place, in any order; interior ones four
    at a time, interleaved (:func:`_row_quad`), so that the four Thomas recurrences overlap instead of
    waiting on each other's latency (~2.5× faster than one row at a time)."""
    h, w = x.shape
    i = first
    while i < h:
        if i == 0 or i + 6 >= h - 1 or w < 2:
            _row_line(x, b, east, south, inv, c, i)
            i += 2
            continue
        _row_quad(x, b, east, south, inv, c, i, i + 2, i + 4, i + 6)
        i += 8


@nb.njit(cache=True, fastmath=True, parallel=True)
def _row_lines_par(x, b, east, south, inv, c, first):
    """:func:`_row_lines` on threads: blocks of four rows of one parity (rows first + 8k + 0, 2, 4, 6)."""
    h, w = x.shape
    n = (h - first + 7) // 8
    for k in nb.prange(n):
        i = first + 8 * k
        if i == 0 or i + 6 >= h - 1 or w < 2:
            for m in range(4):
                if i + 2 * m < h:
                    _row_line(x, b, east, south, inv, c, i + 2 * m)
        else:
            _row_quad(x, b, east, south, inv, c, i, i + 2, i + 4, i + 6)


@nb.njit(cache=True, fastmath=True)
def _column_piece(x, b, east, south, inv, c, first, j0, j1, t):
    """Zebra Gauss–Seidel on the columns of parity ``first`` in [j0, j1) (j0 even), all swept together
    row by row so that memory access stays row-major: each row's elimination step is computed for
    every column of the piece along memory and kept for this parity's columns only (their
    neighbours, of the other parity, are read but not written in this pass). ``t`` has one entry per
    column of the level.

    The column indices are unsigned on purpose: with a signed start that numba cannot prove
    non-negative, every ``[j − 1]`` carries a wrap-around test that stops LLVM vectorising the loop
    (measured 3× slower)."""
    h, w = x.shape
    one = np.uint64(1)
    lo, hi, wu = np.uint64(j0), np.uint64(j1), np.uint64(w)
    inner_lo, inner_hi = max(lo, one), min(hi, wu - one)  # columns with both horizontal neighbours
    for i in range(h):
        if w == 1:
            t[0] = b[i, 0]
        else:
            if j0 == 0:
                t[0] = b[i, 0] + east[i, 0] * x[i, 1]
            for j in range(inner_lo, inner_hi):
                t[j] = b[i, j] + east[i, j - one] * x[i, j - one] + east[i, j] * x[i, j + one]
            if j1 == w:
                t[w - 1] = b[i, w - 1] + east[i, w - 2] * x[i, w - 2]
        if i > 0:
            for j in range(lo, hi):
                t[j] = (t[j] + south[i - 1, j] * x[i - 1, j]) * inv[i, j]
        else:
            for j in range(lo, hi):
                t[j] = t[j] * inv[i, j]
        for j in range(lo + np.uint64(first), hi, np.uint64(2)):
            x[i, j] = t[j]
    for i in range(h - 2, -1, -1):
        for j in range(lo, hi):
            t[j] = x[i, j] + c[i, j] * x[i + 1, j]
        for j in range(lo + np.uint64(first), hi, np.uint64(2)):
            x[i, j] = t[j]


@nb.njit(cache=True)
def _column_lines(x, b, east, south, inv, c, first):
    """Zebra Gauss–Seidel on the columns of one parity (they do not couple), on one thread."""
    _column_piece(x, b, east, south, inv, c, first, 0, x.shape[1], np.empty(x.shape[1], x.dtype))


@nb.njit(cache=True, fastmath=True, parallel=True)
def _column_lines_par(x, b, east, south, inv, c, first):
    """:func:`_column_lines` on threads: pieces of columns (columns of one parity do not couple, so
    the pieces are independent, and each column's arithmetic is the serial sweep's, bit for bit)."""
    w = x.shape[1]
    n, width = _column_chunks(w)
    for k in nb.prange(n):
        j0 = min(w, k * width)
        _column_piece(x, b, east, south, inv, c, first, j0, min(w, j0 + width), np.empty(w, x.dtype))


@nb.njit(cache=True)
def _column_lines_any(x, b, east, south, inv, c, first, one_thread):
    """On one thread the whole width in one piece (splitting it costs ~15 % there), else the threaded
    pieces: the same expression per element either way, so the same bits (tested). (``one_thread`` is passed
    down from Python: numba.get_num_threads() inside a kernel would keep it out of the cache.)"""
    if one_thread:
        _column_lines(x, b, east, south, inv, c, first)
    else:
        _column_lines_par(x, b, east, south, inv, c, first)


@nb.njit(cache=True)
def _smooth(x, b, level, post, one_thread):
    """Symmetric zebra line Gauss–Seidel on ``level``: even then odd rows, even then odd columns; the
    post-smoother runs the same sweeps in the reverse order, so the cycle is a symmetric operator."""
    east, south = level.east, level.south
    ri, rc, ci, cc = level.row_inv, level.row_c, level.col_inv, level.col_c
    if x.size >= PARALLEL_MIN:
        if not post:
            _row_lines_par(x, b, east, south, ri, rc, 0)
            _row_lines_par(x, b, east, south, ri, rc, 1)
            _column_lines_any(x, b, east, south, ci, cc, 0, one_thread)
            _column_lines_any(x, b, east, south, ci, cc, 1, one_thread)
        else:
            _column_lines_any(x, b, east, south, ci, cc, 1, one_thread)
            _column_lines_any(x, b, east, south, ci, cc, 0, one_thread)
            _row_lines_par(x, b, east, south, ri, rc, 1)
            _row_lines_par(x, b, east, south, ri, rc, 0)
    elif not post:
        _row_lines(x, b, east, south, ri, rc, 0)
        _row_lines(x, b, east, south, ri, rc, 1)
        _column_lines(x, b, east, south, ci, cc, 0)
        _column_lines(x, b, east, south, ci, cc, 1)
    else:
        _column_lines(x, b, east, south, ci, cc, 1)
        _column_lines(x, b, east, south, ci, cc, 0)
        _row_lines(x, b, east, south, ri, rc, 1)
        _row_lines(x, b, east, south, ri, rc, 0)
