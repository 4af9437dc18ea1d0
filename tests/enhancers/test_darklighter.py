"""DarkLighter: the authors' checkpoint loads strictly, reproduces their goldens, and is fast once flushed;
the pruned, fused inference path matches the faithful module."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from enhancers.darklighter.enhancer import DarkLighter
from enhancers.darklighter.model import MENet
from enhancers.learned import DEAD_WEIGHT, FastConvGraph, to_network_input
from toolkit.core.weights import load_weights
from tests.conftest import shared_path
from toolkit.cli import main
from toolkit.core.errors import ToolkitError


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
        assert main(["enhance", "--enhancer", name, "--enhancer-weights" if name == "darklighter" else "--out",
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


@pytest.fixture(scope="module")
def enhancer(official):
    return DarkLighter(weights=str(official))


def test_dead_filters_are_pruned(enhancer):
    model = enhancer.model
    dead = [int((getattr(model, f"e_conv{i}").weight.abs().amax((1, 2, 3)) < DEAD_WEIGHT).sum()) for i in range(1, 6)]
    assert dead == [5, 4, 3, 5, 11]
    for i in range(1, 6):  # every dead filter has relu(bias) = 0: nothing to fold into later biases
        conv = getattr(model, f"e_conv{i}")
        assert (conv.bias[conv.weight.abs().amax((1, 2, 3)) < DEAD_WEIGHT] <= 0).all()
    fast = enhancer.fast
    assert fast.constant_kept == 0
    # conv1 also loses channel 7, which only conv2 and conv3 read, both with weights < 1e-20
    assert [fast.live[f"e_conv{i}"] for i in (1, 2, 3, 4, 5, 7, 8)] == [26, 26, 29, 27, 21, 8, 8]
    assert (fast.macs_per_pixel, fast.full_macs_per_pixel) == (51_219, 74_592)
    assert [names for names, *_ in fast.steps][-1] == ["e_conv7", "e_conv8"]  # the heads run as one conv


def test_pruned_channels_are_exactly_zero_in_the_faithful_module(enhancer, golden):
    model, seen = enhancer.model, {}
    x = to_network_input(golden["case0_input_bgr"])
    with torch.inference_mode():
        x1 = torch.relu(model.e_conv1(x))
        x2 = torch.relu(model.e_conv2(x1))
    for name, y in (("e_conv1", x1), ("e_conv2", x2)):
        dead = getattr(model, name).weight.abs().amax((1, 2, 3)) < DEAD_WEIGHT
        seen[name] = float(y[:, dead].abs().max())
    assert seen == {"e_conv1": 0.0, "e_conv2": 0.0}


@pytest.mark.parametrize("onednn", [True, False])
def test_fast_path_matches_the_plain_module(enhancer, golden, onednn):
    fast = enhancer.fast
    saved, fast.oneDNN = fast.oneDNN, fast.oneDNN and onednn
    try:
        gen = torch.Generator().manual_seed(0)
        inputs = [torch.rand(1, 3, 37, 53, generator=gen), torch.rand(2, 3, 24, 16, generator=gen) * 0.2]
        # the four golden cases (127² to 320×200) on oneDNN; the slower fallback on the smallest
        inputs += [to_network_input(golden[f"case{c}_input_bgr"]) for c in (range(4) if onednn else [0])]
        with torch.inference_mode():
            for x in inputs:
                for plain, quick in zip(enhancer.model.maps(x), enhancer.maps(x)):
                    assert quick.shape == plain.shape and quick.is_contiguous()
                    assert (quick - plain).abs().max() <= 1e-5
    finally:
        fast.oneDNN = saved


@pytest.mark.parametrize("case", [0, 3])
def test_fast_path_reproduces_the_goldens(enhancer, golden, case):
    x = to_network_input(golden[f"case{case}_input_bgr"])
    with torch.inference_mode():
        out = enhancer.model.apply_maps(x, *enhancer.maps(x))
    assert np.abs(out.numpy() - golden[f"case{case}_output"]).max() <= 1e-4


def test_a_dead_filter_with_positive_bias_is_kept():
    # Its constant relu(bias) map is not constant after the next conv's zero padding at the border.
    torch.manual_seed(0)
    model = MENet().eval()
    with torch.no_grad():
        model.e_conv1.weight[3] = 0
        model.e_conv1.bias[3] = 0.5
        model.e_conv1.weight[4] = 0
        model.e_conv1.bias[4] = -0.5
    fast = FastConvGraph(model.conv_graph(), model.map_outputs)
    assert fast.constant_kept == 1 and fast.live["e_conv1"] == 31
    x = torch.rand(1, 3, 20, 20)
    with torch.inference_mode():
        for plain, quick in zip(model.maps(x), model.maps_from_outputs(*fast(x))):
            assert (quick - plain).abs().max() <= 1e-5


def test_fast_frame_path_matches_the_plain_one(official):
    # bounded maps: channels-last upsampling and the numba in-place iteration vs the plain module's
    fast, plain = DarkLighter(weights=str(official), map_size=64), DarkLighter(weights=str(official), map_size=64,
                                                                                 fast=False)
    x = torch.rand(1, 3, 90, 150, generator=torch.Generator().manual_seed(2)) * 0.3
    assert (fast.enhance_tensor(x) - plain.enhance_tensor(x)).abs().max() <= 1e-5
    gains, noise = (torch.rand(1, 8, 9, 7) + 0.5).contiguous(memory_format=torch.channels_last), torch.rand(1, 8, 9, 7)
    noise = noise.contiguous(memory_format=torch.channels_last)
    y = torch.rand(1, 3, 9, 7)
    assert torch.equal(MENet.apply_maps_(y.clone(), gains, noise), MENet.apply_maps(y, gains, noise))
    assert torch.equal(MENet.apply_maps_(y.clone(), gains.contiguous(), noise.contiguous()),
                       MENet.apply_maps(y, gains, noise))
