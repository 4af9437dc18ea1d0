"""numba kernels for the per-sequence OPE curves (success, precision, normalised precision).

One pass over the frames computes, per frame, the IoU and both centre errors exactly as the chosen
convention defines them (pysot's float64 operation order, NaN propagation and validity rules are
spelled out in ``../shared/reference/README.md`` §3), then places the frame on each threshold axis
by binary search and accumulates a histogram, so the cost does not grow with the number of
thresholds. Compiled kernels are cached on disk (``cache=True``).
"""

from __future__ import annotations

import numpy as np
from numba import njit

PYSOT, PYTRACKING, GOT10K, PYTRACKING_WH = 0, 1, 2, 3


@njit(cache=True, inline="always", error_model="numpy")
def _np_maximum(a, b):
    # numpy's maximum: NaN in either operand propagates; ties keep the first operand
    return a if (a >= b or a != a) else b


@njit(cache=True, inline="always", error_model="numpy")
def _np_minimum(a, b):
    return a if (a <= b or a != a) else b


@njit(cache=True, inline="always", error_model="numpy")
def _pytracking_valid(gx, gy, gw, gh, convention):
    """Current pytracking: x, y, w and h all > 0; the copy bundled with the SCT/UDAT code: w, h > 0."""
    if convention == PYTRACKING_WH:
        return gw > 0 and gh > 0
    return gx > 0 and gy > 0 and gw > 0 and gh > 0


@njit(cache=True, inline="always", error_model="numpy")
def _iou(gx, gy, gw, gh, tx, ty, tw, th, convention):
    """IoU of one frame; −1 where the convention calls the ground truth invalid (never a hit)."""
    if convention == PYTRACKING or convention == PYTRACKING_WH:
        if not _pytracking_valid(gx, gy, gw, gh, convention):
            return -1.0
    elif convention == PYSOT:
        if not (gw > 0 and gh > 0):
            return -1.0
    # GOT10K: frames with NaN ground truth are removed before the kernel
    left = _np_maximum(gx, tx)
    right = _np_minimum(gx + gw, tx + tw)
    top = _np_maximum(gy, ty)
    bottom = _np_minimum(gy + gh, ty + th)
    inter = _np_maximum(0.0, right - left) * _np_maximum(0.0, bottom - top)
    union = gw * gh + tw * th - inter  # GT area plus tracker area, then the subtraction (pysot's order)
    if convention == GOT10K:
        return _np_minimum(_np_maximum(inter / (union + 2.220446049250313e-16), 0.0), 1.0)
    if convention == PYTRACKING or convention == PYTRACKING_WH:
        return inter / union  # not clamped to <= 1
    return _np_maximum(_np_minimum(1.0, inter / union), 0.0)


@njit(cache=True, inline="always", error_model="numpy")
def _center_error(gx, gy, gw, gh, tx, ty, tw, th, convention, normalised):
    """Centre distance of one frame (pixels, or GT-size units); −1 where the GT is invalid (a hit)."""
    gcx, gcy = gx + (gw - 1.0) / 2.0, gy + (gh - 1.0) / 2.0
    tcx, tcy = tx + (tw - 1.0) / 2.0, ty + (th - 1.0) / 2.0
    if convention == PYTRACKING or convention == PYTRACKING_WH:
        if not _pytracking_valid(gx, gy, gw, gh, convention):
            return -1.0
        if normalised:  # divide before subtracting, no epsilon
            gcx, gcy, tcx, tcy = gcx / gw, gcy / gh, tcx / gw, tcy / gh
        dx, dy = gcx - tcx, gcy - tcy
    elif convention == GOT10K:
        dx, dy = gcx - tcx, gcy - tcy
        if normalised:  # subtract first, then divide by max(1, GT size)
            dx, dy = dx / max(1.0, gw), dy / max(1.0, gh)
    else:
        if normalised:  # pysot: each centre divided by (GT size + 1e-16) before subtracting
            gcx, gcy = gcx / (gw + 1e-16), gcy / (gh + 1e-16)
            tcx, tcy = tcx / (gw + 1e-16), tcy / (gh + 1e-16)
        if not (gcx > 0 and gcy > 0):
            return -1.0
        dx, dy = gcx - tcx, gcy - tcy
    return np.sqrt(dx * dx + dy * dy)


@njit(cache=True, error_model="numpy")
def frame_overlaps(gt, tr, convention):
    """IoU per frame (see ``_iou``)."""
    out = np.empty(gt.shape[0])
    for i in range(gt.shape[0]):
        out[i] = _iou(gt[i, 0], gt[i, 1], gt[i, 2], gt[i, 3], tr[i, 0], tr[i, 1], tr[i, 2], tr[i, 3], convention)
    return out


@njit(cache=True, inline="always")
def _count_below(thresholds, value, spacing):
    """Number of thresholds strictly below ``value`` (ascending, roughly ``spacing`` apart).

    A guess from the spacing, corrected by exact comparisons: O(1) per frame, exact for any
    thresholds (pysot's are not the doubles nearest to k/20).
    """
    m = thresholds.shape[0]
    guess = value * (1.0 / spacing)
    if guess <= 0.0:
        k = 0
    elif guess >= m:
        k = m
    else:
        k = int(guess)
    while k < m and thresholds[k] < value:
        k += 1
    while k > 0 and thresholds[k - 1] >= value:
        k -= 1
    return k


@njit(cache=True, inline="always", error_model="numpy")
def _greater_from_hist(hist, denominator):
    m = hist.shape[0] - 1
    curve = np.empty(m)
    count = 0
    for k in range(m - 1, -1, -1):
        count += hist[k + 1]  # values with more than k thresholds below them exceed threshold k
        curve[k] = count / denominator
    return curve


@njit(cache=True, inline="always", error_model="numpy")
def _less_equal_from_hist(hist, denominator):
    m = hist.shape[0] - 1
    curve = np.empty(m)
    count = 0
    for k in range(m):
        count += hist[k]  # values with at most k thresholds below them are <= threshold k
        curve[k] = count / denominator
    return curve


@njit(cache=True, error_model="numpy")
def sequence_curves(gt, tr, convention, success_thresholds, precision_thresholds, norm_thresholds, denominator):
    """The three curves of one sequence in one pass over its frames (frames already aligned)."""
    ms, mp, mn = success_thresholds.shape[0], precision_thresholds.shape[0], norm_thresholds.shape[0]
    hs, hp, hn = np.zeros(ms + 1, np.int64), np.zeros(mp + 1, np.int64), np.zeros(mn + 1, np.int64)
    ss = (success_thresholds[ms - 1] - success_thresholds[0]) / (ms - 1)
    sp = (precision_thresholds[mp - 1] - precision_thresholds[0]) / (mp - 1)
    sn = (norm_thresholds[mn - 1] - norm_thresholds[0]) / (mn - 1)
    for i in range(gt.shape[0]):
        gx, gy, gw, gh = gt[i, 0], gt[i, 1], gt[i, 2], gt[i, 3]
        tx, ty, tw, th = tr[i, 0], tr[i, 1], tr[i, 2], tr[i, 3]
        iou = _iou(gx, gy, gw, gh, tx, ty, tw, th, convention)
        err = _center_error(gx, gy, gw, gh, tx, ty, tw, th, convention, False)
        nerr = _center_error(gx, gy, gw, gh, tx, ty, tw, th, convention, True)
        if iou == iou:  # NaN is a miss at every threshold
            hs[_count_below(success_thresholds, iou, ss)] += 1
        if err == err:
            hp[_count_below(precision_thresholds, err, sp)] += 1
        if nerr == nerr:
            hn[_count_below(norm_thresholds, nerr, sn)] += 1
    return (_greater_from_hist(hs, denominator), _less_equal_from_hist(hp, denominator),
            _less_equal_from_hist(hn, denominator))
