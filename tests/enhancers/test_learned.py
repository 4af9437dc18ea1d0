"""What the learned enhancers share: the network input conversion, torch's bilinear taps, and the CPU
frame path that upsamples bounded maps inside the iteration kernel instead of materialising them."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
import torch
import torch.nn.functional as F

from enhancers.darklighter.enhancer import DarkLighter
from enhancers.learned import bilinear_taps, to_network_input
from enhancers.zerodce.enhancer import ZeroDCE
from tests.conftest import shared_path


def test_network_input_is_the_float64_division_cast_to_float32():
    bgr = np.random.default_rng(0).integers(0, 256, (37, 53, 3), dtype=np.uint8)
    bgr[0, 0] = (0, 128, 255)
    expected = (bgr[:, :, ::-1] / 255.0).astype(np.float32).transpose(2, 0, 1)[None]
    x = to_network_input(bgr)
    assert x.dtype == torch.float32 and x.shape == (1, 3, 37, 53) and x.is_contiguous()
    assert np.array_equal(x.numpy(), expected)


@pytest.mark.parametrize("small, large", [((9, 7), (90, 150)), ((180, 320), (540, 960)), ((5, 5), (6, 17))])
def test_bilinear_taps_are_torchs_upsampling(small, large):
    maps = torch.rand(1, 4, *small, generator=torch.Generator().manual_seed(1))
    expected = F.interpolate(maps, size=large, mode="bilinear", align_corners=False)[0].numpy()
    (r0, r1, rw0, rw1), (c0, c1, cw0, cw1) = bilinear_taps(small[0], large[0]), bilinear_taps(small[1], large[1])
    assert r0.min() >= 0 and r1.max() == small[0] - 1 and c1.max() == small[1] - 1
    m = maps[0].numpy()
    rows = rw0[:, None] * m[:, r0] + rw1[:, None] * m[:, r1]
    ours = cw0 * rows[:, :, c0] + cw1 * rows[:, :, c1]
    assert np.abs(ours - expected).max() <= 5e-7  # a float64 scale is off by 1e-5 at 960 columns


@pytest.fixture(scope="module", params=["darklighter", "zerodce"])
def pair(request):
    """(fast, plain) enhancer with the authors' weights and maps bounded to a long side of 160."""
    cls, weights = {"darklighter": (DarkLighter, ("darklighter", "official_Epoch193.pth")),
                    "zerodce": (ZeroDCE, ("zerodce", "official_Epoch99.pth"))}[request.param]
    path = str(shared_path("reference", *weights))
    return cls(weights=path, map_size=160), cls(weights=path, map_size=160, fast=False)


@pytest.fixture(scope="module")
def night_frame():
    frame = cv2.imread(str(shared_path("data", "uavdark135_person11", "00001.jpg")))
    return cv2.resize(frame, (481, 271), interpolation=cv2.INTER_AREA)  # odd sizes: uneven taps


def test_frame_path_upsamples_inside_the_iteration_as_the_plain_module(pair, night_frame):
    fast, plain = pair
    x = to_network_input(night_frame)
    with torch.inference_mode():
        maps = fast.maps(fast.downscale(x, fast.map_scale(*night_frame.shape[:2])))
        expected = plain.enhance_tensor(x)[0].permute(1, 2, 0).numpy()[:, :, ::-1]
    as_float = fast.model.apply_maps_bgr(night_frame, maps, np.empty(night_frame.shape, np.float32))
    assert np.abs(as_float - expected).max() <= 1e-5
    # on the same maps, torch's resize and iteration: the kernel repeats their arithmetic
    with torch.inference_mode():
        resized = [F.interpolate(m, size=night_frame.shape[:2], mode="bilinear", align_corners=False) for m in maps]
        same_maps = fast.model.apply_maps(x, *resized).clamp(0, 1)[0].permute(1, 2, 0).numpy()[:, :, ::-1]
    assert np.abs(as_float - same_maps).max() <= 1e-6
    ours, theirs = fast(night_frame), plain(night_frame)
    assert ours.mean() > 2 * night_frame.mean()  # the night frame really is lit
    assert np.abs(ours.astype(int) - theirs).max() <= 1 and (ours != theirs).mean() < 1e-3  # rounding ties only


def test_frame_path_gives_the_same_bits_on_one_and_two_threads(pair, night_frame):
    import numba

    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("numba has a single thread here")
    fast, _ = pair
    saved = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = fast(night_frame)
        numba.set_num_threads(2)
        two = fast(night_frame)
    finally:
        numba.set_num_threads(saved)
    assert np.array_equal(one, two)
