"""Zero-DCE: the authors' checkpoint loads strictly and reproduces their goldens."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from enhancers.learned import load_weights, to_network_input
from enhancers.zerodce import DCENet, ZeroDCE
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
