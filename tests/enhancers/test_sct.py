"""SCT: the authors' checkpoint layout loads weights-only and strictly, the network reproduces
../shared/reference/sct/golden.npz (the authors' module on stand-in weights, tracking placement), in
eval mode and in the train mode of the authors' own trackers; bad files are one line each; the
commands run it in every mode.

The stand-in weights are made by the reference's own ``make_weights.py`` into the session's temporary
folder (32 MB, never committed). Goldens at one thread (as they were made): the faithful module is
bit-exact; the oneDNN fast path sums in another order, ≤ 6e-6 after the 8 curve steps; the tolerance
is 1e-5 and one grey level.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
import torch

from enhancers.sct.enhancer import SCT, SCTNet
from tests.conftest import shared_path
from toolkit.core.errors import ToolkitError
from toolkit.core.registry import ENHANCERS, create_enhancer

TOLERANCE = 1e-5
ONNX_TOLERANCE = 4e-5
CASES = (0, 5)  # the 127² template and the odd 185×333 crop: the cheap ones


@pytest.fixture(scope="module")
def reference():
    return shared_path("reference", "sct")


@pytest.fixture(scope="module")
def golden(reference):
    return np.load(reference / "golden.npz")


@pytest.fixture(scope="module")
def weights(reference, tmp_path_factory):
    path = tmp_path_factory.mktemp("sct-weights") / "model_latest.pth"
    subprocess.run([sys.executable, str(reference / "make_weights.py"), str(path)], check=True, capture_output=True)
    return path


@pytest.fixture(scope="module")
def one_thread():
    """The goldens were made on one thread; numba's kernels share OpenMP's count with torch."""
    import numba

    saved = torch.get_num_threads(), numba.get_num_threads()
    torch.set_num_threads(1)
    numba.set_num_threads(1)
    yield
    torch.set_num_threads(saved[0])
    numba.set_num_threads(saved[1])


@pytest.fixture(scope="module")
def plain(weights, one_thread):
    return SCT(weights=str(weights), fast=False)


@pytest.fixture(scope="module")
def fast(weights, one_thread):
    return SCT(weights=str(weights))


def _x(golden, i):
    return torch.from_numpy(golden[f"input_{i}"]).permute(2, 0, 1)[None].float().div(255.)


def _float(t):
    return t[0].permute(1, 2, 0).numpy()


def test_module_matches_the_authors_checkpoint_layout(reference):
    layout = json.loads((reference / "state_dict_layout.json").read_text())
    state = SCTNet().state_dict()
    assert list(state) == [k["key"] for k in layout["keys"]]  # same keys, same order
    assert [list(v.shape) for v in state.values()] == [k["shape"] for k in layout["keys"]]
    assert sum(p.numel() for p in SCTNet().parameters()) == layout["num_parameters"] == 7_913_774


@pytest.mark.parametrize("i", CASES)
def test_faithful_and_fast_paths_reproduce_the_golden(golden, plain, fast, i):
    for enhancer in (plain, fast):
        assert np.abs(_float(enhancer.network_output(_x(golden, i))) - golden[f"output_float_{i}"]).max() <= TOLERANCE
        out = enhancer(golden[f"input_{i}"])  # the frame path: uint8 BGR, clamped, rounded
        assert out.shape == golden[f"output_{i}"].shape
        assert np.abs(out.astype(int) - golden[f"output_{i}"]).max() <= 1
        assert (out != golden[f"output_{i}"]).mean() < 1e-3
    # the frame path before rounding: the fused resize + 8 steps compute torch's maps_out + curve
    frame = fast.enhance_frame(golden[f"input_{i}"], np.empty(golden[f"input_{i}"].shape, np.float32))
    assert np.abs(frame - np.clip(golden[f"output_float_{i}"], 0, 1)).max() <= TOLERANCE
    assert np.abs(frame - np.clip(_float(fast.network_output(_x(golden, i))), 0, 1)).max() <= 1e-6
    # the patch path: RGB in [0, 1], fed to the network as BGR, clamped
    rgb = torch.from_numpy(np.ascontiguousarray(golden[f"input_{i}"][:, :, ::-1])).permute(2, 0, 1)[None] / 255.
    out = _float(fast.enhance_tensor(rgb))[:, :, ::-1]
    assert np.abs(out - np.clip(golden[f"output_float_{i}"], 0, 1)).max() <= TOLERANCE


def test_intermediate_tensors(golden, plain):
    debug: dict = {}
    with torch.inference_mode():
        plain.model.conv10_maps(_x(golden, 0), debug)
    for name in ("enc0_out", "enc1_out", "conv10_out"):
        assert np.abs(debug[name][0].numpy() - golden[f"{name}_0"]).max() <= 1e-6, name


def test_train_mode_reproduces_the_authors_trackers(golden, weights, one_thread):
    x = _x(golden, 0)
    for seed in (1000, 1002):  # (kept, kept) and (dropped, kept) DropPath branches
        expected = golden[f"output_float_sctrepo_trainmode_seed{seed}_0"]
        seeded = SCT(weights=str(weights), train_mode=True, seed=seed)
        assert seeded.fast is None and seeded.model.training
        assert np.abs(_float(seeded.network_output(x)) - expected).max() <= TOLERANCE
        unseeded = SCT(weights=str(weights), train_mode=True)  # torch's global generator, as the authors' code
        torch.manual_seed(seed)  # right before the call, as the golden
        assert np.abs(_float(unseeded.network_output(x)) - expected).max() <= TOLERANCE
    eval_mode = golden["output_float_0"]
    assert np.abs(expected - eval_mode).max() > 0.5  # train mode is not eval mode: batch statistics
    with pytest.raises(ToolkitError, match="needs train_mode"):
        SCT(weights=str(weights), seed=1)


def test_channel_order_rgb_feeds_the_network_rgb(golden, fast, weights):
    rgb_fed = SCT(weights=str(weights), channel_order="rgb")
    bgr = golden["input_0"]
    rgb = torch.from_numpy(np.ascontiguousarray(bgr[:, :, ::-1])).permute(2, 0, 1)[None].float().div(255.)
    expected = rgb_fed.network_output(rgb).clamp(0, 1)  # the network on RGB, as the authors' pytracking
    assert (rgb_fed.enhance_tensor(rgb) - expected).abs().max() <= TOLERANCE
    frame = rgb_fed(bgr)[:, :, ::-1]
    assert np.abs(frame.astype(int) - np.rint(_float(expected) * 255)).max() <= 1
    assert np.abs(frame.astype(int) - fast(bgr)[:, :, ::-1]).mean() > 1  # the order matters
    with pytest.raises(ToolkitError, match="channel_order"):
        SCT(weights=str(weights), channel_order="hsv")


def _error(path) -> str:
    with pytest.raises(ToolkitError) as info:
        SCT(weights=str(path))
    message = str(info.value)
    assert "\n" not in message and message.startswith(str(path))
    return message


def test_bad_checkpoints_are_one_line_errors(weights, tmp_path):
    state = torch.load(weights, weights_only=True)
    wrong = {k: v for k, v in state.items() if k != "pool4.bias"}
    wrong["pool5.bias"] = torch.zeros(256)
    torch.save(wrong, tmp_path / "wrong.pth")
    message = _error(tmp_path / "wrong.pth")
    assert "not an SCT model_latest.pth" in message and "pool4.bias" in message and "pool5.bias" in message
    torch.save({**state, "conv10.0.bias": torch.full((6,), float("nan"))}, tmp_path / "nan.pth")
    assert "NaN" in _error(tmp_path / "nan.pth")
    torch.save({"state_dict": state, "optimizer": {"lr": ToolkitError("payload")}}, tmp_path / "pickled.pth")
    assert "pickled objects" in _error(tmp_path / "pickled.pth")
    index = "encoderlayer_1.blocks.0.attn.relative_position_index"
    torch.save({**state, index: state[index].flip(0)}, tmp_path / "index.pth")
    assert "Swin index" in _error(tmp_path / "index.pth")
    assert "not an SCT model_latest.pth" in _error(shared_path("reference", "ldenhancer", "official_model.pth"))
    assert "not found" in _error(tmp_path / "absent.pth")
    # the epoch snapshots' wrapper ({'epoch', 'state_dict', 'optimizer'} of tensors) loads
    torch.save({"state_dict": state}, tmp_path / "wrapped.pth")
    SCT(weights=str(tmp_path / "wrapped.pth"))


def test_without_weights_the_error_says_where_the_authors_publish_them():
    if ENHANCERS.default_file("sct") is not None:
        pytest.skip("a model_latest.pth is installed where the tag sct.authors looks")
    with pytest.raises(ToolkitError) as info:  # by name, as every command builds it: the tag's file, named
        create_enhancer("sct")
    message = str(info.value)
    assert "\n" not in message and "github.com/vision4robotics/SCT" in message and "pass a weights file" in message
    ok, why = ENHANCERS.get("sct").availability()
    assert ok is False and "github.com/vision4robotics/SCT" in why
    with pytest.raises(ToolkitError, match="no weights given; build it by name .*--enhancer-weights PATH"):
        SCT()


# --- commands ----------------------------------------------------------------------------------------

def test_toolkit_enhance_and_export(golden, weights, fast, tmp_path):
    import cv2
    import onnxruntime as ort

    from toolkit.cli import main

    cv2.imwrite(str(tmp_path / "crop.png"), golden["input_5"])
    assert main(["enhance", str(tmp_path / "crop.png"), "--enhancer", "sct", "--enhancer-weights", str(weights),
                 "--out", str(tmp_path / "out")]) == 0
    assert np.abs(cv2.imread(str(tmp_path / "out" / "crop.png")).astype(int) - golden["output_5"]).max() <= 1
    path = tmp_path / "sct.onnx"
    assert main(["export", "--enhancer", "sct", "--enhancer-weights", str(weights), "--dynamic-size", "--out", str(path)]) == 0
    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    for i in CASES:  # one graph for every size: the network resizes to 112² itself
        rgb = (golden[f"input_{i}"][:, :, ::-1].astype(np.float32) / 255).transpose(2, 0, 1)[None].copy()
        enhanced, maps = session.run(None, {"image": rgb})
        assert maps.shape == (1, 6, *golden[f"input_{i}"].shape[:2])
        expected = np.clip(golden[f"output_float_{i}"], 0, 1)[:, :, ::-1]
        # onnxruntime's own convolutions sum in another order; the curve amplifies it (measured 1.7e-5)
        assert np.abs(enhanced[0].transpose(1, 2, 0) - expected).max() <= ONNX_TOLERANCE


@pytest.mark.parametrize("tracker,mode", [("csrt", "frame"), ("csrt", "roi"), ("nanotrack", "patch")])
def test_toolkit_track_in_every_mode(weights, tmp_path, tracker, mode, capsys):
    from toolkit.cli import main
    from toolkit.core.io import read_boxes
    from toolkit.core.registry import TRACKERS, create_dataset

    if not TRACKERS.get(tracker).availability()[0]:
        pytest.skip(f"{tracker} not runnable here")
    sequence = create_dataset("rendered")["render01"]
    x, y, w, h = sequence.ground_truth[0]
    frames = tmp_path / "frames"
    frames.mkdir()
    for i, path in enumerate(sequence.frame_paths[:3]):
        (frames / f"{i:04d}{path.suffix}").write_bytes(path.read_bytes())
    out = tmp_path / f"{tracker}_{mode}"
    assert main(["track", "--video", str(frames), "--tracker", tracker, "--enhancer", "sct", "--enhancer-weights",
                 str(weights), "--mode", mode, "--init", f"{x},{y},{w},{h}", "--no-video", "--out", str(out)]) == 0
    capsys.readouterr()
    assert len(read_boxes(out / "boxes.txt")) == 3
    latency = np.loadtxt(out / "latency.csv", delimiter=",", skiprows=1)
    assert (latency[1:, 2] > 0).all()  # the enhancer ran on every tracked frame
