"""Convention tests: hand-computed cases pinning each documented rule of pysot, pytracking and got10k."""

from __future__ import annotations

import numpy as np
import pytest

from toolkit.core.errors import ToolkitError
from toolkit.evaluation import kernels, reference
from toolkit.evaluation.conventions import get_convention

PYSOT = get_convention("pysot")


def curves(conv, gt, tr):
    gt, tr, denominator, _ = conv.prepare(np.asarray(gt, float), np.asarray(tr, float), "x.txt", False)
    return conv.curves(gt, tr, denominator)


def iou(gt, tr, convention=kernels.PYSOT):
    return kernels.frame_overlaps(np.asarray([gt], float), np.asarray([tr], float), convention)[0]


def test_iou_has_no_plus_one_pixel():
    assert iou([0, 0, 10, 10], [5, 5, 10, 10]) == 25 / 175  # E1
    assert iou([0, 0, 10, 10], [9, 0, 10, 10]) == 10 / 190  # E1b: one column, not two
    assert iou([0, 0, 10, 10], [10, 0, 10, 10]) == 0.0  # E1c: touching
    assert np.isnan(iou([0, 0, 10, 5], [0, 0, -10, 5]))  # E9: union 0 → NaN, a miss


def test_success_threshold_is_strict_and_last_point_is_zero():
    gt = [[0, 0, 10, 10]]
    s, _, _ = curves(PYSOT, gt, [[0, 0, 10, 5]])  # IoU exactly 0.5
    assert s[10] == 0.0 and s[9] == 1.0
    s, _, _ = curves(PYSOT, gt, gt)  # identical boxes
    assert s[:20].tolist() == [1.0] * 20 and s[20] == 0.0 and np.mean(s) == 20 / 21


def test_invalid_gt_miss_for_success_hit_for_precision():
    gt = [[np.nan] * 4, [0, 0, 0, 0], [50, 50, 0, 10], [10, 10, 20, 20], [30, 30, -5, 5]]
    tr = [[100, 100, 10, 10]] * 4 + [[10, 10, 20, 20]]
    tr[3] = [10, 10, 20, 20]
    s, p, n = curves(PYSOT, gt, tr)
    assert s[0] == 1 / 5  # E5: only row 3 is valid for success; the denominator stays 5
    assert p[0] == 3 / 5  # NaN and all-zero rows are precision hits even at 0 px; row 3 matches exactly
    # row 2 (w = 0, centre (49.5, 54.5) > 0) is scored normally for precision: a miss here
    assert reference.precision_curve(np.asarray(gt, float), np.asarray(tr, float)).tolist() == p.tolist()


def test_centre_and_precision_threshold_inclusive():
    gt = [[0, 0, 10, 10]]
    _, p, _ = curves(PYSOT, gt, [[20, 0, 10, 10]])  # centre error exactly 20 px
    assert p[20] == 1.0 and p[19] == 0.0


def test_normalised_precision_divides_before_subtracting():
    gt = [[10, 10, 50, 50]]
    _, _, n = curves(PYSOT, gt, [[20, 10, 50, 50]])  # shift 0.2·w gives 0.20000000000000007 in pysot
    assert n[20] == 0.0 and n[21] == 1.0
    g = get_convention("got10k")  # got10k subtracts first, then divides: exactly 0.2, a hit
    _, _, n = curves(g, gt, [[10, 10, 50, 50], [20, 10, 50, 50]][:1])
    assert n[0] == 1.0


def test_pysot_scores_frame_zero_as_written():
    s, _, _ = curves(PYSOT, [[0, 0, 10, 10], [0, 0, 10, 10]], [[100, 100, 5, 5], [0, 0, 10, 10]])
    assert s[0] == 0.5


def test_pytracking_rules():
    conv = get_convention("pytracking")
    assert conv.success_thresholds[13] == 0.6500000000000001 and PYSOT.success_thresholds[13] == 0.65
    # frame 0 overwritten with the GT; zero-size prediction repeats the previous box
    s, _, _ = curves(conv, [[1, 1, 10, 10]] * 3, [[100, 100, 5, 5], [1, 1, 10, 10], [50, 50, 0, 10]])
    assert s[0] == 1.0 and s.dtype == np.float32
    # x <= 0 in the GT makes the frame invalid (pysot only checks w and h)
    s, p, _ = curves(conv, [[0, 1, 10, 10]], [[0, 1, 10, 10]])
    assert s[0] == 0.0 and p[0] == 1.0
    with pytest.raises(ToolkitError, match="x.txt:2: the pytracking convention rejects NaN"):
        curves(conv, [[1, 1, 10, 10]] * 2, [[1, 1, 10, 10], [np.nan, 1, 10, 10]])


def test_got10k_drops_nan_frames_from_the_denominator():
    conv = get_convention("got10k")
    s, p, _ = curves(conv, [[0, 0, 10, 10], [np.nan] * 4, [0, 0, 10, 10]],
                     [[50, 50, 10, 10], [0, 0, 1, 1], [0, 0, 10, 10]])
    assert s[0] == 1.0 and p[0] == 1.0  # 2 frames scored; frame 0 overwritten by the GT


def test_property_identical_disjoint_monotone():
    rng = np.random.default_rng(3)
    gt = np.c_[rng.uniform(0, 500, (200, 2)), rng.uniform(5, 80, (200, 2))]
    for name in ("pysot", "pytracking", "got10k"):
        conv = get_convention(name)
        s, p, n = curves(conv, gt, gt)
        assert (s[:20] == 1).all() and (p == 1).all()
        far = gt + [1000, 1000, 0, 0]
        s_far, p_far, _ = curves(conv, gt, far)
        if name == "pysot":
            assert (s_far == 0).all() and (p_far == 0).all()
        noisy = np.c_[gt[:, :2] + rng.normal(0, 8, (200, 2)), gt[:, 2:] * rng.uniform(0.7, 1.3, (200, 2))]
        s, p, n = curves(conv, gt, noisy)
        assert (np.diff(s) <= 0).all() and (np.diff(p) >= 0).all() and (np.diff(n) >= 0).all()


def test_kernel_equals_numpy_reference_on_random_boxes():
    rng = np.random.default_rng(7)
    gt = np.round(np.c_[rng.uniform(-20, 300, (500, 2)), rng.uniform(-2, 40, (500, 2))], 1)
    tr = gt + np.round(rng.normal(0, 10, gt.shape), 2)
    gt[::37] = np.nan
    tr[::41] = np.nan
    s, p, n = curves(PYSOT, gt, tr)
    with np.errstate(all="ignore"):
        assert np.array_equal(s, reference.success_curve(gt, tr))
        assert np.array_equal(p, reference.precision_curve(gt, tr))
        assert np.array_equal(n, reference.norm_precision_curve(gt, tr))


@pytest.mark.parametrize("name, x_or_y_zero_is_valid", [("pytracking", False), ("pytracking_wh", True)])
def test_pytracking_versions_differ_only_in_which_gt_frames_are_valid(name, x_or_y_zero_is_valid):
    """Current pytracking needs x, y, w, h > 0; the copy bundled with SCT/UDAT needs w, h > 0 only.
    Frame 0 is overwritten with the GT; frames 1-3 are predicted exactly, frame 4 is missed."""
    conv = get_convention(name)
    gt = [[5, 5, 10, 10], [0, 4, 10, 10], [3, -2, 10, 10], [7, 7, 10, 10], [8, 8, 0, 10]]
    tr = [[50, 50, 9, 9], [0, 4, 10, 10], [3, -2, 10, 10], [7, 7, 10, 10], [8, 8, 10, 10]]
    s, p, n = curves(conv, gt, tr)
    # success at threshold 0: valid frames with IoU > 0 over all 5 frames; an invalid frame is a miss
    hits = 4 if x_or_y_zero_is_valid else 2  # frames 0 and 3; frames 1 (x = 0) and 2 (y < 0) by version
    assert s[0] == np.float32(hits / 5)
    # precision at 0 px: an invalid GT frame is a hit (uav dataset type); frame 4 (w = 0) is invalid in both
    assert p[0] == np.float32(5 / 5) and n[0] == np.float32(5 / 5)
    assert s.dtype == np.float32  # both store per-sequence curves in float32


def test_pytracking_wh_keeps_the_prediction_rules():
    conv = get_convention("pytracking_wh")
    with pytest.raises(ToolkitError, match="rejects NaN"):
        curves(conv, [[1, 1, 5, 5], [1, 1, 5, 5]], [[1, 1, 5, 5], [np.nan, 1, 5, 5]])
    s, _, _ = curves(conv, [[1, 1, 5, 5], [1, 1, 5, 5]], [[1, 1, 5, 5], [1, 1, 0, 5]])  # zero size repeats
    assert s[19] == 1.0
