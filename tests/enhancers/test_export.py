"""ONNX export of DarkLighter and Zero-DCE: the exported graph is pruned and flushed, and onnxruntime's
outputs agree with the torch path within 1e-5 on the authors' golden cases."""

from __future__ import annotations

import cv2
import numpy as np
import onnx
import onnxruntime as ort
import pytest
import torch

from enhancers.darklighter.enhancer import DarkLighter
from enhancers.export import export_onnx
from enhancers.learned import to_network_input
from enhancers.zerodce.enhancer import ZeroDCE
from tests.conftest import shared_path
from toolkit.cli import main
from toolkit.core.errors import ToolkitError

MODELS = {"darklighter": (DarkLighter, "official_Epoch193.pth"), "zerodce": (ZeroDCE, "official_Epoch99.pth")}


def _reference(name):
    cls, checkpoint = MODELS[name]
    return cls, str(shared_path("reference", name, checkpoint)), np.load(shared_path("reference", name, "golden.npz"))


@pytest.mark.parametrize("name", MODELS)
def test_onnxruntime_backend_matches_torch_on_goldens(name):
    cls, weights, golden = _reference(name)
    torch_path = cls(weights=weights, map_size=None)
    onnx_path = cls(weights=weights, map_size=None, backend="onnxruntime")
    for case in range(4):
        x = to_network_input(golden[f"case{case}_input_bgr"])
        ours, theirs = torch_path.enhance_tensor(x), onnx_path.enhance_tensor(x)
        assert (ours - theirs).abs().max() <= 1e-5
        assert (theirs - torch.from_numpy(golden[f"case{case}_output"]).clamp(0, 1)).abs().max() <= 1e-4
    # bounded maps (a 960×540 frame): onnxruntime estimates the maps on the downscaled frame
    frame = cv2.resize(golden["case3_input_bgr"], (960, 540), interpolation=cv2.INTER_LINEAR)
    bounded_torch, bounded_onnx = cls(weights=weights), cls(weights=weights, backend="onnxruntime")
    assert np.abs(bounded_torch(frame).astype(int) - bounded_onnx(frame)).max() <= 1


@pytest.mark.parametrize("name", MODELS)
def test_static_export_is_pruned_and_matches(name, tmp_path):
    cls, weights, golden = _reference(name)
    enhancer = cls(weights=weights, map_size=None)
    bgr = golden["case2_input_bgr"]  # 287²: the SiamAPN search patch
    path = export_onnx(enhancer, tmp_path / f"{name}.onnx", size=bgr.shape[:2])
    model = onnx.load(str(path))
    onnx.checker.check_model(model)
    shape = [d.dim_value for d in model.graph.input[0].type.tensor_type.shape.dim]
    assert shape == [1, 3, 287, 287]
    # conv1's output channels are the live ones only (26 of 32 for DarkLighter), flushed weights only
    weights_in_graph = [onnx.numpy_helper.to_array(t) for t in model.graph.initializer]
    first = next(w for w in weights_in_graph if w.ndim == 4 and w.shape[1] == 3)
    assert first.shape[0] == enhancer.fast.live["e_conv1"] < 32
    assert not any(((w != 0) & (np.abs(w) < 1e-30)).any() for w in weights_in_graph)
    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    x = to_network_input(bgr)
    outputs = session.run(None, {"image": x.numpy()})
    assert [o.name for o in session.get_outputs()] == ["enhanced", *enhancer.model.map_names]
    assert np.abs(outputs[0] - enhancer.enhance_tensor(x).numpy()).max() <= 1e-5
    with pytest.raises(Exception):  # static: another size is refused
        session.run(None, {"image": np.zeros((1, 3, 127, 127), np.float32)})


def test_export_cli_dynamic(tmp_path, capsys):
    _, weights, golden = _reference("zerodce")
    out = tmp_path / "sub" / "zerodce.onnx"
    assert main(["export", "--enhancer", "zerodce", "--enhancer-weights", weights, "--out", str(out), "--dynamic-size"]) == 0
    assert "dynamic" in capsys.readouterr().out
    session = ort.InferenceSession(str(out), providers=["CPUExecutionProvider"])
    for case in (0, 3):
        x = to_network_input(golden[f"case{case}_input_bgr"])
        enhanced = session.run(["enhanced"], {"image": x.numpy()})[0]
        assert np.abs(enhanced - np.clip(golden[f"case{case}_output"], 0, 1)).max() <= 1e-4
    assert [p.name for p in out.parent.iterdir()] == ["zerodce.onnx"]  # atomic: no temporary left


def test_bad_inputs_are_one_line_errors(tmp_path, capsys):
    _, weights, _ = _reference("darklighter")
    bad = tmp_path / "bad.onnx"
    bad.write_bytes(b"not a model")
    with pytest.raises(ToolkitError, match="bad.onnx"):
        DarkLighter(weights=weights, backend="onnxruntime", onnx_model=str(bad))
    with pytest.raises(ToolkitError, match="unknown backend"):
        DarkLighter(weights=weights, backend="tensorrt")
    assert main(["enhance", "--enhancer", "lime", "--backend", "onnxruntime", weights, "--out", str(tmp_path)]) == 2
    assert "applies to darklighter and zerodce" in capsys.readouterr().err
