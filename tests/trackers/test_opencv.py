"""Each OpenCV tracker follows a moving textured target (rendered with exact ground truth)."""

from __future__ import annotations

import numpy as np
import pytest

from toolkit.core.registry import create_dataset
from toolkit.run import RunSpec, track_sequence


def mean_iou(a: np.ndarray, b: np.ndarray) -> float:
    x1, y1 = np.maximum(a[:, 0], b[:, 0]), np.maximum(a[:, 1], b[:, 1])
    x2 = np.minimum(a[:, 0] + a[:, 2], b[:, 0] + b[:, 2])
    y2 = np.minimum(a[:, 1] + a[:, 3], b[:, 1] + b[:, 3])
    inter = np.clip(x2 - x1, 0, None) * np.clip(y2 - y1, 0, None)
    return float(np.mean(inter / (a[:, 2] * a[:, 3] + b[:, 2] * b[:, 3] - inter)))


@pytest.mark.parametrize("tracker", ["csrt", "kcf", "mosse", "mil"])
def test_tracker_follows_moving_target(tracker):
    sequence = create_dataset("rendered", sequences=3, frames=60).sequences[0]
    assert np.ptp(sequence.ground_truth[:, 0]) > 30  # the target really moves
    result = track_sequence(RunSpec(tracker), sequence)
    assert mean_iou(result.boxes, sequence.ground_truth) > 0.5
    # a tracker stuck at the first box would score far lower on the last frames
    assert mean_iou(result.boxes[-10:], sequence.ground_truth[-10:]) > 0.4


@pytest.mark.parametrize("tracker", ["csrt", "kcf", "mosse"])
def test_deterministic_trackers_repeat_exactly(tracker):
    """What --workers N == --workers 1 rests on; MIL is documented as not deterministic."""
    sequence = create_dataset("rendered", sequences=3, frames=60).sequences[1]
    first = track_sequence(RunSpec(tracker), sequence).boxes
    assert np.array_equal(first, track_sequence(RunSpec(tracker), sequence).boxes)
