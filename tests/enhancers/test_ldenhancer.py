"""LDEnhancer: the authors' checkpoint (their model.pth = Epoch66) loads weights-only and strictly, and
reproduces ../shared/reference/ldenhancer/golden.npz in the tracking placement of their SOT_test (BGR
crop / 255, reflect-padded to 8, clamped); the fast path agrees within the golden tolerance; sizes the
authors' code cannot run are padded to 16 instead; bad checkpoints are one-line errors; every mode,
`toolkit enhance` and `toolkit export` work on it.

The goldens are checked on the cheaper cases (127², 287², 185×333: every padding branch); the
faithful module is bit-exact on all six (README section 6), the fast path within 3e-7.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from enhancers.ldenhancer.enhancer import LDEnhancer
from enhancers.ldenhancer.model import LDEnhancerNet, authors_padded_side, pad, padded_side
from tests.conftest import shared_path
from toolkit.cli import main
from toolkit.core.errors import ToolkitError
from toolkit.core.weights import load_weights

FLOAT_LIMIT = 1e-5
CASES = (0, 2, 5)  # 127² template, 287² search crop, 185×333 (the odd size)


@pytest.fixture(scope="module")
def reference():
    return shared_path("reference", "ldenhancer")


@pytest.fixture(scope="module")
def official(reference):
    return str(reference / "official_model.pth")


@pytest.fixture(scope="module")
def golden(reference):
    return np.load(reference / "golden.npz")


@pytest.fixture(scope="module")
def faithful(official):
    return LDEnhancer(weights=official, map_size=None, fast=False)


@pytest.fixture(scope="module")
def fast(official):
    return LDEnhancer(weights=official, map_size=None)


def _placement_input(bgr: np.ndarray) -> torch.Tensor:
    """The authors' crop as the network gets it: float32 BGR / 255, 1×3×H×W."""
    return torch.from_numpy(np.ascontiguousarray(bgr.transpose(2, 0, 1)))[None].float() / 255.0


def _raw(enhancer, bgr):
    """Output before the clamp, H×W×3 (fed order)."""
    x = _placement_input(bgr)
    with torch.inference_mode():
        return enhancer.model.apply_curves(x, enhancer.curves(x))[0].permute(1, 2, 0).numpy()


def test_module_is_the_authors_checkpoint_layout(reference, official):
    layout = json.loads((reference / "state_dict_layout.json").read_text())
    model = LDEnhancerNet()
    assert [(k, list(v.shape)) for k, v in model.state_dict().items()] == \
        [(e["key"], e["shape"]) for e in layout["keys"]]
    assert sum(p.numel() for p in model.parameters()) == layout["num_parameters"] == 33_522
    assert load_weights(model, official) == 0  # strict; no denormal weights to flush


@pytest.mark.parametrize("case", CASES)
def test_goldens_in_the_tracking_placement(golden, faithful, fast, case):
    bgr, expected = golden[f"input_{case}"], golden[f"output_float_{case}"]
    assert np.array_equal(_raw(faithful, bgr), expected)  # the faithful module: bit-exact here
    assert np.abs(_raw(fast, bgr) - expected).max() <= FLOAT_LIMIT
    out = fast(bgr)  # uint8 BGR in, uint8 BGR out
    assert out.shape == bgr.shape and np.abs(out.astype(int) - golden[f"output_{case}"]).max() <= 1


def test_intermediate_tensors(golden, faithful):
    x = pad(_placement_input(golden["input_0"]))
    assert x.shape[-2:] == (128, 128)
    record: dict = {}
    with torch.inference_mode():
        _, light_up_x, a = faithful.model(x, record)
    for name, value in (("down_x", record["down_x"]), ("cross_attention_out", record["cross_attention_out"]),
                        ("light_up_x", light_up_x), ("A", a)):
        assert np.abs(value[0].numpy() - golden[f"{name}_0"]).max() <= FLOAT_LIMIT, name


def test_the_network_gets_bgr_and_enhance_tensor_takes_rgb(golden, fast):
    bgr = golden["input_0"]
    rgb = _placement_input(np.ascontiguousarray(bgr[:, :, ::-1]))
    out = fast.enhance_tensor(torch.cat([rgb, rgb]))  # a batch, as the Siamese trackers' crops
    expected = np.clip(golden["output_float_0"], 0, 1)[:, :, ::-1]
    assert out.shape == (2, 3, 127, 127)
    assert np.abs(out[1].permute(1, 2, 0).numpy() - expected).max() <= FLOAT_LIMIT
    swapped = np.clip(_raw(fast, np.ascontiguousarray(bgr[:, :, ::-1])), 0, 1)[:, :, ::-1]  # RGB fed: another image
    assert np.abs(swapped - expected).mean() * 255 > 1


def test_padding_is_the_authors_and_16_where_theirs_fails(golden, fast):
    cases = json.loads(str(golden["cases"]))
    for case in cases:
        assert [padded_side(case["h"]), padded_side(case["w"])] == case["padded_hw"]
    errors = json.loads(str(golden["meta_json"]))["errors"]
    for text in errors.values():  # every size the authors' code rejects has a side their padding leaves at 8 mod 16
        h, w = (int(v) for v in text.split(":")[0].split("x"))
        assert authors_padded_side(h) % 16 or authors_padded_side(w) % 16
    assert [padded_side(n) for n in (181, 326, 1080, 540, 8, 5)] == [192, 336, 1088, 544, 16, 16]
    frame = golden["input_5"][:181]  # 181×333: the authors' module raises a size mismatch here
    out = fast(frame)
    assert out.shape == frame.shape and out.mean() > 1.3 * frame.mean()
    for tiny in ((5, 40), (1, 20), (16, 1)):  # shorter than their padding: reflected repeatedly
        assert fast(np.full((*tiny, 3), 20, np.uint8)).shape == (*tiny, 3)
    with pytest.raises(ToolkitError, match="too large") as info:
        pad(torch.zeros(1, 3, 8001, 16))
    assert "\n" not in str(info.value)


def test_bounded_maps_on_frames(golden, official):
    frame = golden["input_4"]  # 365×490, LIME 8: over map_size 320, so maps from a 209×320 copy
    bounded = LDEnhancer(weights=official)
    assert bounded.map_scale(365, 490) == pytest.approx(320 / 490) and bounded.map_scale(287, 287) == 1.0
    fused = bounded(frame)  # the curve steps with the maps upsampled per pixel
    unfused = np.rint(bounded._enhanced(_placement_input(frame))[0].permute(1, 2, 0).numpy() * 255)
    assert fused.shape == frame.shape and np.abs(fused - unfused).max() <= 1
    # close to the full-resolution output, not equal to it (the option does something)
    assert 0 < np.abs(fused - golden["output_4"].astype(float)).mean() < 3
    with pytest.raises(ToolkitError, match="map_size"):
        LDEnhancer(weights=official, map_size=-1)


def _payload_file(tmp_path, official):
    import os

    class Payload:
        def __reduce__(self):
            return (os.makedirs, (str(tmp_path / "PAYLOAD_RAN"),))

    state = dict(torch.load(official, map_location="cpu", weights_only=True))
    state["payload"] = Payload()
    torch.save(state, tmp_path / "evil.pth")
    return tmp_path / "evil.pth"


def test_bad_checkpoints_are_one_line_errors(official, tmp_path):
    state = torch.load(official, map_location="cpu", weights_only=True)
    broken = {k: v for k, v in state.items() if k != "decompose.bias"}
    broken["CrossAttention.row_embed.weight"] = torch.zeros(400, 4)
    torch.save(broken, tmp_path / "layout.pth")
    nan = dict(state)
    nan["light_estimation.e_conv5.weight"] = state["light_estimation.e_conv5.weight"].clone().fill_(float("nan"))
    torch.save(nan, tmp_path / "nan.pth")
    files = {"layout.pth": "missing decompose.bias",
             "nan.pth": "NaN or inf values in 1 tensor(s), first light_estimation.e_conv5.weight",
             "evil.pth": "weights-only loading never runs",
             "official_Epoch99.pth": "weights do not fit LDEnhancerNet: missing"}
    paths = {"layout.pth": tmp_path / "layout.pth", "nan.pth": tmp_path / "nan.pth",
             "evil.pth": _payload_file(tmp_path, official),
             "official_Epoch99.pth": shared_path("reference", "highlightnet", "official_Epoch99.pth")}
    for name, expected in files.items():
        with pytest.raises(ToolkitError) as info:
            LDEnhancer(weights=str(paths[name]))
        message = str(info.value)
        assert "\n" not in message and expected in message and name in message, message
    assert "row_embed.weight (400, 4) vs (500, 4)" in str(pytest.raises(ToolkitError, LDEnhancer,
                                                                        weights=str(paths["layout.pth"])).value)
    assert not (tmp_path / "PAYLOAD_RAN").exists()


def test_enhance_and_export_commands(golden, official, tmp_path, capsys):
    import cv2
    import onnxruntime as ort

    cv2.imwrite(str(tmp_path / "crop.png"), golden["input_0"])
    assert main(["enhance", str(tmp_path / "crop.png"), "--enhancer", "ldenhancer", "--enhancer-weights", official,
                 "--out", str(tmp_path / "out")]) == 0
    out = cv2.imread(str(tmp_path / "out" / "crop.png"))
    assert np.abs(out.astype(int) - golden["output_0"]).max() <= 1
    path = tmp_path / "ld.onnx"
    assert main(["export", "--enhancer", "ldenhancer", "--enhancer-weights", official, "--size", "127x127",
                 "--out", str(path)]) == 0
    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    rgb = _placement_input(np.ascontiguousarray(golden["input_0"][:, :, ::-1])).numpy()
    enhanced, curves = session.run(None, {"image": rgb})
    assert np.abs(enhanced[0].transpose(1, 2, 0)[:, :, ::-1] - np.clip(golden["output_float_0"], 0, 1)).max() <= 1e-5
    assert np.abs(curves[0, :3][::-1] - golden["A_0"][:3, :127, :127]).max() <= 1e-5  # RGB order
    capsys.readouterr()
    assert main(["export", "--enhancer", "ldenhancer", "--enhancer-weights", official, "--dynamic-size",
                 "--out", str(tmp_path / "dynamic.onnx")]) == 2
    error = capsys.readouterr().err
    assert "--dynamic-size is not supported" in error and len(error.strip().splitlines()) == 1


def test_every_mode_on_a_rendered_sequence(official, tmp_path):
    """frame and roi with KCF, patch with NanoTrack (its crops through enhance_tensor); the default tag."""
    from toolkit.core.io import read_boxes
    from toolkit.core.registry import create_dataset
    from toolkit.run import RunSpec
    from toolkit.run.driver import run

    dataset = create_dataset("rendered", sequences=1, frames=3, night=True)
    specs = [RunSpec("kcf", "ldenhancer", mode="frame"), RunSpec("kcf", "ldenhancer", mode="roi"),
             RunSpec("nanotrack", "ldenhancer", mode="patch")]
    for spec in specs:
        (sequence,) = dataset
        folder = run(dataset, [spec], tmp_path / spec.mode, progress=False)[spec.run_name]
        boxes = read_boxes(folder / f"{sequence.name}.txt")
        times = read_boxes(folder / f"{sequence.name}_time.txt", columns=2)
        assert boxes.shape == (3, 4) and np.isfinite(boxes).all(), spec.mode
        assert (times[1:, 0] > 0).all()  # the enhancer ran on every tracked frame
