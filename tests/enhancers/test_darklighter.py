"""DarkLighter: the authors' checkpoint loads strictly, reproduces their goldens, and is fast once flushed."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from enhancers.darklighter import DarkLighter
from enhancers.darklighter.model import MENet
from enhancers.learned import load_weights, to_network_input
from tests.conftest import shared_path
from toolkit.cli import main
from toolkit.errors import ToolkitError


@pytest.fixture(scope="module")
def official():
    return shared_path("reference", "darklighter", "official_Epoch193.pth")


@pytest.fixture(scope="module")
def golden():
    return np.load(shared_path("reference", "darklighter", "golden.npz"))


def test_state_dict_keys_are_the_authors(official):
    assert set(MENet().state_dict()) == set(torch.load(official, map_location="cpu", weights_only=True))
    assert sum(p.numel() for p in MENet().parameters()) == 74_768


@pytest.mark.parametrize("case", range(4))
def test_golden_outputs_and_maps(official, golden, case):
    model = MENet().eval()
    load_weights(model, official)
    x = to_network_input(golden[f"case{case}_input_bgr"])
    with torch.inference_mode():
        out, gains, noise = model(x)
    rows, cols = golden[f"case{case}_aux_rows"], golden[f"case{case}_aux_cols"]
    assert np.abs(out.numpy() - golden[f"case{case}_output"]).max() <= 1e-4
    assert np.abs(gains.numpy()[:, :, rows][:, :, :, cols] - golden[f"case{case}_r"]).max() <= 1e-4
    assert np.abs(noise.numpy()[:, :, rows][:, :, :, cols] - golden[f"case{case}_n"]).max() <= 1e-4


def test_enhancer_clamps_and_converts_bgr(official, golden):
    enhancer = DarkLighter(weights=str(official))
    bgr = golden["case3_input_bgr"]  # 200×320: within the default map_size, so maps at full resolution
    out = enhancer(bgr)
    expected = golden["case3_output"][0].clip(0, 1) * 255
    assert out.shape == bgr.shape and out.dtype == np.uint8
    assert np.abs(out[:, :, ::-1].transpose(2, 0, 1).astype(float) - expected).max() <= 0.5 + 1e-3
    night = golden["case0_input_bgr"]  # a real UAVDark135 night crop, mean ≈ 11/255
    assert enhancer(night).mean() > 3 * night.mean()  # it really lights the night image
    assert enhancer.learned and enhancer.num_parameters == 74_768


def test_flushing_denormals_is_bit_identical(official, golden):
    flushed, raw = MENet().eval(), MENet().eval()
    assert load_weights(flushed, official) == 25_973
    assert load_weights(raw, official, flush_denormals=False) == 0
    x = to_network_input(golden["case0_input_bgr"])[:, :, :64, :64]
    with torch.inference_mode():
        assert torch.equal(flushed(x)[0], raw(x)[0])


def test_large_frames_use_bounded_maps(official):
    enhancer = DarkLighter(weights=str(official), map_size=128)
    frame = np.random.default_rng(0).integers(0, 30, (270, 480, 3), dtype=np.uint8)
    out = enhancer(frame)
    full = DarkLighter(weights=str(official), map_size=None)(frame)
    assert out.shape == frame.shape
    assert np.abs(out.astype(int) - full.astype(int)).mean() < 12  # close to full-resolution maps


def test_weights_that_do_not_fit(tmp_path):
    bad = tmp_path / "bad.pth"
    torch.save({"e_conv1.weight": torch.zeros(16, 3, 3, 3)}, bad)
    with pytest.raises(ToolkitError, match=r"bad.pth: weights do not fit MENet: missing .*shape e_conv1.weight"):
        DarkLighter(weights=str(bad))
    junk = tmp_path / "junk.pth"
    junk.write_bytes(b"not a checkpoint")
    with pytest.raises(ToolkitError, match="junk.pth: not a torch weights file"):
        DarkLighter(weights=str(junk))


def test_enhance_command_writes_lossless_pngs(tmp_path, official):
    import cv2

    lime = shared_path("data", "lime_lowlight")
    inputs = [lime / "1.png", lime / "2.png"]
    for name in ("identity", "darklighter"):
        out = tmp_path / name
        assert main(["enhance", "--enhancer", name, "--weights" if name == "darklighter" else "--out",
                     *( [str(official), "--out"] if name == "darklighter" else []), str(out),
                     *map(str, inputs)]) == 0
        for path in inputs:
            written = cv2.imread(str(out / f"{path.stem}.png"))
            source = cv2.imread(str(path))
            assert written.shape == source.shape
            if name == "identity":
                assert np.array_equal(written, source)  # PNG is lossless
            else:
                assert written.mean() > source.mean()
