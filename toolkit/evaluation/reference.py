"""A straightforward numpy implementation of pysot's OPE definitions (per-threshold loops).

The baseline ``toolkit bench eval`` times the numba kernels against, and an independent
cross-check in the tests. Written from the rules in ``../shared/reference/README.md`` §3.
"""

from __future__ import annotations

import numpy as np


def overlap_ratio(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    left = np.maximum(a[:, 0], b[:, 0])
    right = np.minimum(a[:, 0] + a[:, 2], b[:, 0] + b[:, 2])
    top = np.maximum(a[:, 1], b[:, 1])
    bottom = np.minimum(a[:, 1] + a[:, 3], b[:, 1] + b[:, 3])
    inter = np.maximum(0, right - left) * np.maximum(0, bottom - top)
    union = a[:, 2] * a[:, 3] + b[:, 2] * b[:, 3] - inter
    with np.errstate(divide="ignore", invalid="ignore"):
        iou = inter / union
    return np.maximum(np.minimum(1, iou), 0)


def centers(boxes: np.ndarray) -> np.ndarray:
    return np.stack([boxes[:, 0] + (boxes[:, 2] - 1) / 2, boxes[:, 1] + (boxes[:, 3] - 1) / 2], axis=1)


def success_curve(gt: np.ndarray, tr: np.ndarray) -> np.ndarray:
    thresholds = np.arange(0, 1.05, 0.05)
    iou = -np.ones(len(gt))
    mask = np.sum(gt[:, 2:] > 0, axis=1) == 2
    iou[mask] = overlap_ratio(gt[mask], tr[mask])
    curve = np.zeros(len(thresholds))
    for i, t in enumerate(thresholds):
        curve[i] = np.sum(iou > t) / float(len(gt))
    return curve


def _error_curve(gt_c: np.ndarray, tr_c: np.ndarray, thresholds: np.ndarray) -> np.ndarray:
    dist = -np.ones(len(gt_c))
    mask = np.sum(gt_c > 0, axis=1) == 2
    dist[mask] = np.sqrt(np.sum(np.power(gt_c[mask] - tr_c[mask], 2), axis=1))
    curve = np.zeros(len(thresholds))
    for i, t in enumerate(thresholds):
        curve[i] = np.sum(dist <= t) / float(len(gt_c))
    return curve


def precision_curve(gt: np.ndarray, tr: np.ndarray) -> np.ndarray:
    return _error_curve(centers(gt), centers(tr), np.arange(0, 51, 1))


def norm_precision_curve(gt: np.ndarray, tr: np.ndarray) -> np.ndarray:
    wh = gt[:, 2:4] + 1e-16
    return _error_curve(centers(gt) / wh, centers(tr) / wh, np.arange(0, 51, 1) / 100)
