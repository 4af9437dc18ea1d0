"""HighlightNet: the authors' checkpoint loads strictly and weights-only and reproduces their module
in LDEnhancer's tracking placement (golden.npz, with its levels, r map and transformer tokens)
through the faithful module, the fast path, ``enhance`` and ``enhance_tensor``; bad checkpoints are
one line; every mode runs; the ONNX export (levels as tensors, any size) agrees."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from enhancers.highlightnet.enhancer import HighlightNet
from tests.conftest import shared_path
from tests.enhancers.placement_helpers import (FLOAT_TOLERANCE, GREY_LEVELS, bad_checkpoints, fed, golden, official,
                                               refuses_in_one_line, residuals, runs_in_every_mode)

CASES = (0, 5)  # the 127² template and the odd 185×333 crop (the larger ones take the fast path's time)


@pytest.fixture(scope="module")
def reference():
    return golden("highlightnet")


@pytest.fixture(scope="module")
def enhancers():
    weights = str(official("highlightnet"))
    return {"faithful": HighlightNet(weights=weights, fast=False), "fast": HighlightNet(weights=weights)}


@pytest.mark.parametrize("path", ["faithful", "fast"])
@pytest.mark.parametrize("case", CASES)
def test_golden_in_the_tracking_placement(enhancers, reference, path, case):
    raw, enhanced, crop = residuals(enhancers[path], reference, case)
    assert raw <= FLOAT_TOLERANCE and enhanced <= GREY_LEVELS and crop <= GREY_LEVELS


def test_intermediates_and_the_unclamped_soft_truncation(enhancers, reference):
    model = enhancers["faithful"].model
    assert enhancers["faithful"].num_parameters == 14_951
    with torch.inference_mode():
        v = model.mean_channel(fed(reference["input_0"]))
        r, levels, tokens = model.exponent_map(v), model.levels(v), model.tokens(v)
    assert np.abs(r[0, 0].numpy() - reference["r_map_0"]).max() <= FLOAT_TOLERANCE
    assert np.abs(levels[0].numpy() - reference["level_0"]).max() <= FLOAT_TOLERANCE
    assert np.abs(tokens[:, 0].numpy() - reference["tf_out_0"]).max() <= FLOAT_TOLERANCE
    raw = enhancers["fast"].network_output(fed(reference["input_0"]))
    assert raw.min() < 0 < 1 < raw.max()  # not clamped by the network: the pipeline clamps


def test_batches_use_each_images_own_levels(enhancers, reference):
    crops = torch.cat([fed(reference["input_0"]), fed(reference["input_0"]) * 0.5])
    batch = enhancers["fast"].network_output(crops)
    assert (batch[1:] - enhancers["fast"].network_output(crops[1:])).abs().max() <= 1e-6
    assert (batch[1:] - enhancers["faithful"].network_output(crops[1:])).abs().max() <= FLOAT_TOLERANCE


def test_bad_checkpoints_are_one_line(tmp_path, capsys):
    other = shared_path("reference", "zerodce_pp", "official_Epoch99.pth")
    for label, path in bad_checkpoints("highlightnet", other, tmp_path).items():
        line = refuses_in_one_line("highlightnet", path, tmp_path, capsys)
        expected = {"NaN": "NaN", "pickled payload": "pickled objects"}.get(label, "do not fit HighlightNetModule")
        assert expected in line, (label, line)


def test_every_mode_on_a_rendered_sequence():
    runs_in_every_mode("highlightnet")


def test_onnx_export_matches(enhancers, reference, tmp_path):
    import onnxruntime as ort

    from toolkit.cli import main

    path = tmp_path / "highlightnet.onnx"
    assert main(["export", "--enhancer", "highlightnet", "--dynamic-size", "--out", str(path)]) == 0
    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    for case in (0, 5):
        image = np.ascontiguousarray(fed(reference[f"input_{case}"]).flip(1).numpy())  # the exported input is RGB/255
        enhanced, _ = session.run(None, {"image": image})
        expected = np.clip(reference[f"output_float_{case}"], 0, 1)[..., ::-1].transpose(2, 0, 1)
        assert np.abs(enhanced[0] - expected).max() <= FLOAT_TOLERANCE
