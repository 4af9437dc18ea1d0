"""Zero-DCE: the authors' checkpoint loads strictly and reproduces their goldens; the pruned, fused
inference path matches the faithful module."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from enhancers.learned import DEAD_WEIGHT, to_network_input
from toolkit.core.weights import load_weights
from enhancers.zerodce.enhancer import DCENet, ZeroDCE
from tests.conftest import shared_path


@pytest.fixture(scope="module")
def official():
    return shared_path("reference", "zerodce", "official_Epoch99.pth")


@pytest.fixture(scope="module")
def golden():
    return np.load(shared_path("reference", "zerodce", "golden.npz"))


@pytest.mark.parametrize("case", range(4))
def test_golden_outputs_and_curve_maps(official, golden, case):
    model = DCENet().eval()
    assert load_weights(model, official) == 21_037  # |w| < 1e-30 flushed; goldens unchanged
    with torch.inference_mode():
        halfway, out, curves = model(to_network_input(golden[f"case{case}_input_bgr"]))
    rows, cols = golden[f"case{case}_aux_rows"], golden[f"case{case}_aux_cols"]

    def sub(t):
        return t.numpy()[:, :, rows][:, :, :, cols]

    assert np.abs(out.numpy() - golden[f"case{case}_output"]).max() <= 1e-5
    assert np.abs(sub(halfway) - golden[f"case{case}_enhance_image_1"]).max() <= 1e-5
    assert np.abs(sub(curves) - golden[f"case{case}_r"]).max() <= 1e-5


def test_enhancer_lights_a_night_crop(official, golden):
    enhancer = ZeroDCE(weights=str(official))
    night = golden["case1_input_bgr"]
    out = enhancer(night)
    assert out.shape == night.shape and out.dtype == np.uint8 and out.mean() > 2 * night.mean()
    assert enhancer.num_parameters == 79_416 and enhancer.learned


@pytest.fixture(scope="module")
def enhancer(official):
    return ZeroDCE(weights=str(official))


def test_dead_filters_are_pruned(enhancer):
    model = enhancer.model
    dead = [int((getattr(model, f"e_conv{i}").weight.abs().amax((1, 2, 3)) < DEAD_WEIGHT).sum()) for i in range(1, 7)]
    assert dead == [4, 3, 3, 6, 6, 4]
    for i in range(1, 7):  # relu(bias) = 0 for every dead filter once denormals are flushed
        conv = getattr(model, f"e_conv{i}")
        assert (conv.bias[conv.weight.abs().amax((1, 2, 3)) < DEAD_WEIGHT] <= 0).all()
    assert enhancer.fast.constant_kept == 0
    assert (enhancer.fast.macs_per_pixel, enhancer.fast.full_macs_per_pixel) == (58_950, 79_200)


@pytest.mark.parametrize("onednn", [True, False])
def test_fast_path_matches_the_plain_module(enhancer, golden, onednn):
    fast = enhancer.fast
    saved, fast.oneDNN = fast.oneDNN, fast.oneDNN and onednn
    try:
        gen = torch.Generator().manual_seed(1)
        inputs = [torch.rand(1, 3, 41, 29, generator=gen), torch.rand(2, 3, 24, 16, generator=gen) * 0.2]
        # the four golden cases (127² to 320×200) on oneDNN; the slower fallback on the smallest
        inputs += [to_network_input(golden[f"case{c}_input_bgr"]) for c in (range(4) if onednn else [0])]
        with torch.inference_mode():
            for x in inputs:
                (plain,), (quick,) = enhancer.model.maps(x), enhancer.maps(x)
                assert quick.shape == plain.shape and (quick - plain).abs().max() <= 1e-5
                out = enhancer.model.apply_maps(x, quick)
                assert (out - enhancer.model.apply_maps(x, plain)).abs().max() <= 1e-5
    finally:
        fast.oneDNN = saved
