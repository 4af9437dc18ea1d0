"""Zero-DCE++: the authors' checkpoint loads strictly and weights-only and reproduces their module in
LDEnhancer's tracking placement (golden.npz: reflect padding to a multiple of 12, the 1/12 curve,
BGR fed) through the faithful module, the fast path, ``enhance`` and ``enhance_tensor``; bad
checkpoints are one line; every mode runs; the static ONNX export agrees."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from enhancers.zerodce_pp.enhancer import ZeroDCEPP
from enhancers.zerodce_pp.model import padding, reflect_pad
from tests.conftest import shared_path
from tests.enhancers.placement_helpers import (FLOAT_TOLERANCE, GREY_LEVELS, bad_checkpoints, fed, golden, official,
                                               refuses_in_one_line, residuals, runs_in_every_mode)

CASES = (0, 2, 5)  # 127² (padded to 132), 287² (288), 185×333 (192×336): every padding shape, the small ones


@pytest.fixture(scope="module")
def reference():
    return golden("zerodce_pp")


@pytest.fixture(scope="module")
def enhancers():
    weights = str(official("zerodce_pp"))
    return {"faithful": ZeroDCEPP(weights=weights, fast=False), "fast": ZeroDCEPP(weights=weights)}


@pytest.mark.parametrize("path", ["faithful", "fast"])
@pytest.mark.parametrize("case", CASES)
def test_golden_in_the_tracking_placement(enhancers, reference, path, case):
    raw, enhanced, crop = residuals(enhancers[path], reference, case)
    assert raw <= FLOAT_TOLERANCE and enhanced <= GREY_LEVELS and crop <= GREY_LEVELS


def test_curve_at_one_twelfth_of_the_padded_crop(enhancers, reference):
    model = enhancers["faithful"].model
    assert enhancers["faithful"].num_parameters == 10_561
    assert [padding(n) for n in (127, 287, 185, 333, 540, 960)] == [5, 1, 7, 3, 0, 0]
    x = fed(reference["input_0"])
    with torch.inference_mode():
        padded = reflect_pad(x, 5, 5)
        down = model.downscale(padded)
        curve = model.curve(down)
        _, curve_full = model(padded)
    assert torch.equal(padded[:, :, 127:, :127], x.flip(2)[:, :, 1:6])  # reflection, bottom and right only
    assert np.abs(down[0].permute(1, 2, 0).numpy() - reference["x_down_0"]).max() <= FLOAT_TOLERANCE
    assert np.abs(curve[0].permute(1, 2, 0).numpy() - reference["x_r_lowres_0"]).max() <= FLOAT_TOLERANCE
    assert np.abs(curve_full[0].permute(1, 2, 0).numpy() - reference["x_r_full_0"]).max() <= FLOAT_TOLERANCE


def test_tiny_and_bgr_versus_rgb_crops(enhancers, reference):
    """Sides of 1–6 px (where the authors' reflection raises) are padded; fast = faithful there. The
    network is not channel-symmetric: feeding RGB (the image script) changes the crop."""
    for h, w in ((1, 1), (3, 14), (6, 25), (13, 2)):
        x = torch.rand(2, 3, h, w, generator=torch.Generator().manual_seed(h * w))
        assert (enhancers["fast"].network_output(x) - enhancers["faithful"].network_output(x)).abs().max() <= 1e-5
    rgb = ZeroDCEPP(weights=str(official("zerodce_pp")), channels="rgb")
    crop = reference["input_2"]
    assert np.abs(rgb(crop).astype(int) - reference["output_2"]).mean() > 2


def test_bad_checkpoints_are_one_line(tmp_path, capsys):
    other = shared_path("reference", "zerodce", "official_Epoch99.pth")  # Zero-DCE's, not Zero-DCE++'s
    for label, path in bad_checkpoints("zerodce_pp", other, tmp_path).items():
        line = refuses_in_one_line("zerodce_pp", path, tmp_path, capsys)
        expected = {"NaN": "NaN", "pickled payload": "pickled objects"}.get(label, "do not fit ZeroDCEPPNet")
        assert expected in line, (label, line)


def test_every_mode_on_a_rendered_sequence():
    runs_in_every_mode("zerodce_pp")


def test_static_onnx_export_matches(enhancers, reference, tmp_path):
    import onnxruntime as ort

    from toolkit.cli import main

    path = tmp_path / "zdcepp.onnx"
    assert main(["export", "--enhancer", "zerodce_pp", "--size", "127x127", "--out", str(path)]) == 0
    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    bgr = reference["input_0"]
    image = np.ascontiguousarray(fed(bgr).flip(1).numpy())  # the exported input is RGB/255
    enhanced, _ = session.run(None, {"image": image})
    expected = torch.from_numpy(reference["output_float_0"]).clamp(0, 1).numpy()[..., ::-1].transpose(2, 0, 1)
    assert np.abs(enhanced[0] - expected).max() <= FLOAT_TOLERANCE
    assert main(["export", "--enhancer", "zerodce_pp", "--dynamic-size", "--out", str(tmp_path / "d.onnx")]) == 2
