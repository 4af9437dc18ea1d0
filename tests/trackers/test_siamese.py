"""The Siamese base: pysot's crop rules, windows, init convention, and the enhancer hook on the patches."""

from __future__ import annotations


import cv2
import numpy as np
import pytest

from tests.trackers.helpers import INIT_BOX, person11_frames
from toolkit.core.registry import create_enhancer, create_tracker
from trackers.siamese import get_subwindow, hanning_window, pysot_init_centre

# -- crop rules ---------------------------------------------------------------------------------------
def pysot_get_subwindow(im, pos, model_sz, original_sz, avg_chans):
    """pysot's SiameseTracker.get_subwindow, transcribed (the padded canvas of the whole frame)."""
    sz = original_sz
    c = (original_sz + 1) / 2
    xmin = np.floor(pos[0] - c + 0.5)
    xmax = xmin + sz - 1
    ymin = np.floor(pos[1] - c + 0.5)
    ymax = ymin + sz - 1
    left, top = int(max(0.0, -xmin)), int(max(0.0, -ymin))
    right, bottom = int(max(0.0, xmax - im.shape[1] + 1)), int(max(0.0, ymax - im.shape[0] + 1))
    xmin, xmax, ymin, ymax = xmin + left, xmax + left, ymin + top, ymax + top
    r, cols, k = im.shape
    if any([top, bottom, left, right]):
        te = np.zeros((r + top + bottom, cols + left + right, k), np.uint8)
        te[top:top + r, left:left + cols] = im
        if top:
            te[0:top, left:left + cols] = avg_chans
        if bottom:
            te[r + top:, left:left + cols] = avg_chans
        if left:
            te[:, 0:left] = avg_chans
        if right:
            te[:, cols + left:] = avg_chans
        patch = te[int(ymin):int(ymax + 1), int(xmin):int(xmax + 1)]
    else:
        patch = im[int(ymin):int(ymax + 1), int(xmin):int(xmax + 1)]
    if model_sz != original_sz:
        patch = cv2.resize(patch, (model_sz, model_sz))
    return patch


@pytest.mark.parametrize("centre, side", [((40.3, 30.5), 21), ((2.0, 3.7), 31), ((77.5, 58.2), 40),
                                           ((-5.0, 70.0), 64), ((40.0, 30.0), 150), ((10.5, 10.5), 12)])
def test_crop_matches_pysot_on_every_side(centre, side):
    rng = np.random.default_rng(side)
    image = rng.integers(0, 256, (60, 80, 3), np.uint8)
    average = image.mean(axis=(0, 1))
    expected = pysot_get_subwindow(image, centre, 32, side, average)
    ours = get_subwindow(image, *centre, 32, side, average.astype(np.uint8))
    assert np.array_equal(ours, expected)


def test_pad_value_is_truncated_channel_mean(tmp_path):
    tracker = create_tracker("nanotrack")
    frame = np.zeros((100, 100, 3), np.uint8)
    frame[:50] = (11, 12, 13)  # channel means 5.5, 6.0, 6.5: rounding would give 6/6/6 or 6/6/7
    tracker.init(frame, (0, 0, 30, 30))  # the template reaches out of the top-left corner
    assert tracker.template_crop[0, 0].tolist() == [5, 6, 6]


def test_init_centre_and_round_half_even():
    assert pysot_init_centre((1045, 518, 110, 366)) == (1100.0, 701.0)  # x + w/2: the golden's centre
    assert pysot_init_centre((10.25, 3.0, 7.5, 2.0)) == (14.0, 4.0)
    # square boxes: template side = round(2w) (context 0.5); 2.5 → 2 and 3.5 → 4 (ties to even),
    # where floor(x + 0.5) would give 3 and 4, and OpenCV's int() 2 and 3
    frame = np.full((40, 40, 3), 100, np.uint8)
    sides = {}
    for preset in ("authors", "opencv"):
        tracker = create_tracker("nanotrack", preset=preset)
        for w in (1.25, 1.75):
            tracker.init(frame, (20, 20, w, w))
            sides[preset, w] = tracker.template_side
    assert sides == {("authors", 1.25): 2, ("authors", 1.75): 4, ("opencv", 1.25): 2, ("opencv", 1.75): 3}


def test_windows():
    window = hanning_window(21)
    assert window.shape == (441,) and window[0] == 0 and window[220] == pytest.approx(1.0)
    tiled = hanning_window(21, 5)
    assert np.array_equal(tiled[441 * 3:441 * 4], window)
    # OpenCV's createHanningWindow is the square root of the outer product
    cv_window = cv2.createHanningWindow((16, 16), cv2.CV_32F).ravel()
    assert np.allclose(hanning_window(16, sqrt=True, dtype=np.float32), cv_window, atol=1e-6)
    assert not np.allclose(hanning_window(16), cv_window, atol=1e-2)


# -- the enhancer hook --------------------------------------------------------------------------------
class RecordingEnhancer:
    """Brightens the patch (RGB order is visible: red gets +0.2, blue nothing) and records its inputs."""

    name = "recording"

    def __init__(self):
        self.inputs = []

    def enhance_tensor(self, rgb):
        self.inputs.append(rgb.clone())
        out = rgb.clone()
        out[:, 0] += 0.2
        return out


def test_patch_enhancer_gets_rgb_unit_range_and_network_gets_bgr_255():
    frames = person11_frames(3)
    tracker = create_tracker("nanotrack")
    enhancer = RecordingEnhancer()
    tracker.set_enhancer(enhancer)
    tracker.init(frames[0], INIT_BOX)
    for frame in frames[1:]:
        tracker.track(frame)
    shapes = [tuple(t.shape) for t in enhancer.inputs]
    assert shapes == [(1, 3, 127, 127), (1, 3, 255, 255), (1, 3, 255, 255)]  # template once, every search crop
    crop = tracker.last["search_crop"]  # BGR uint8
    sent = enhancer.inputs[-1][0].numpy()
    assert np.allclose(sent[0], crop[..., 2] / 255.0) and np.allclose(sent[2], crop[..., 0] / 255.0)
    net = tracker.network_input(crop[None])[0]  # what the backbone got, in its BGR 0-255 layout
    assert np.allclose(net[2], np.clip(crop[..., 2] / 255.0 + 0.2, 0, 1) * 255, atol=1e-3)
    assert np.allclose(net[0], crop[..., 0], atol=1e-3)


def test_identity_enhancer_skips_conversion_exactly():
    crop = np.random.default_rng(0).integers(0, 256, (1, 127, 127, 3), np.uint8)
    for preset in ("authors", "opencv"):
        tracker = create_tracker("nanotrack", preset=preset)
        plain = tracker.network_input(crop)
        tracker.set_enhancer(create_enhancer("identity"))
        assert np.array_equal(tracker.network_input(crop), plain)
        order = slice(None, None, -1) if preset == "opencv" else slice(None)
        assert np.array_equal(plain[0], crop[0][..., order].transpose(2, 0, 1).astype(np.float32))
