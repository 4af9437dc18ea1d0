"""EnlightenGAN: the authors' checkpoint layout loads strictly, and the generator reproduces every
array of ../shared/reference/enlightengan/golden.npz (outputs of the authors' code on stand-in
weights) — both weight sets, both align_corners variants, padding, the >2200 px branch, the
intermediate tensors; the fast path, batching, the bounded frame path and ONNX export agree with it.

Stand-in weights are made by the reference's own ``make_weights.py`` into the session's temporary
folder (34 MB each, never committed). Floats: max |Δ| <= 1e-5. The goldens' float32 summation order
(the authors' code on another CPU) is not reproducible here, so results differ by float32 noise:
torch's reference convolution (im2col + BLAS, ``mkldnn`` off) stays within 7.4e-6 of every small
case, so the faithful module is held to 1e-5. The oneDNN fast path (another summation order, BN
folded) lands 0.3–1.1e-5 from the goldens on the identity-BN weights — the goldens themselves are up
to 1.04e-5 from a float64 run of the same graph (lime6, measured) — so it is held to 1.5e-5; a
misplaced BN, wrong padding or align_corners is 1e-1 to 1. Saved uint8 images: equal except values
whose float lies within float32 noise of a truncation boundary (v = (o + 1)/2·255 within 3e-3 of an
integer), which may land 1 level apart; their share is checked to stay below 1e-3 (measured ~1.5e-4).
"""

from __future__ import annotations

from contextlib import contextmanager

import json
import subprocess
import sys

import numpy as np
import pytest
import torch

from enhancers.enlightengan.enhancer import EnlightenGAN, EnlightenGANGenerator, load_generator
from enhancers.enlightengan.model import attention_map, network_input, saved_image
from tests.conftest import REPO, shared_path
from toolkit.core.errors import ToolkitError
from toolkit.core.registry import ENHANCERS, create_enhancer

SMALL = ["crop127x127", "crop255x143", "crop145x160", "wide2403x37", "lime6"]
LARGE = ["lime4", "lime2", "lime10", "uav00001_1280x720", "uav00001"]
VARIANTS = {"": ("identity", True), "_acfalse": ("identity", False), "_bnrandom": ("random", True)}
BOUNDARY = 3e-3  # grey levels: 127.5 × 2e-5 (twice the float tolerance, in saved-image units)
TOLERANCE = 1e-5
FAST_TOLERANCE = 1.5e-5  # the oneDNN fast path, see the module docstring


@pytest.fixture(scope="module")
def reference():
    return shared_path("reference", "enlightengan")


@pytest.fixture(scope="module")
def golden(reference):
    return np.load(reference / "golden.npz")


@pytest.fixture(scope="module")
def weights(reference, tmp_path_factory):
    """{'identity': path, 'random': path}: the stand-in 200_net_G_A.pth files, made by make_weights.py."""
    folder = tmp_path_factory.mktemp("enlightengan-weights")
    out = {}
    for mode in ("identity", "random"):
        out[mode] = folder / f"200_net_G_A_{mode}.pth"
        subprocess.run([sys.executable, str(reference / "make_weights.py"), str(out[mode]), "--bn", mode],
                       check=True, capture_output=True)
    return out


@pytest.fixture(scope="module")
def plain(weights):
    """The faithful module (no fast path), per variant."""
    return {suffix: EnlightenGAN(weights=str(weights[w]), map_size=None, align_corners=ac, fast=False)
            for suffix, (w, ac) in VARIANTS.items()}


@pytest.fixture(scope="module")
def fast(weights):
    return {suffix: EnlightenGAN(weights=str(weights[w]), map_size=None, align_corners=ac)
            for suffix, (w, ac) in VARIANTS.items()}


def _rgb(golden, case):
    return np.ascontiguousarray(golden[f"{case}_input_bgr_u8"][:, :, ::-1])


def _check_saved(ours: np.ndarray, raw: torch.Tensor, theirs: np.ndarray) -> None:
    """Equal uint8, except values within float noise of a truncation boundary (at most 1 level off)."""
    assert ours.shape == theirs.shape
    differ = ours != theirs
    if differ.any():
        levels = (raw[0].permute(1, 2, 0).numpy() + 1) / 2 * 255
        assert np.abs(ours.astype(int) - theirs).max() == 1
        assert np.abs(levels - np.round(levels))[differ].max() <= BOUNDARY  # only truncation ties
        assert differ.mean() < 1e-3


def _check_case(golden, enhancer, case: str, suffix: str, tolerance: float = TOLERANCE) -> int:
    """Every golden array of ``case`` + ``suffix`` against ``enhancer``; returns how many were checked."""
    rgb = _rgb(golden, case)
    x, attention = network_input(torch.from_numpy(rgb).permute(2, 0, 1)[None])
    checked = 0
    if suffix == "" and f"{case}_attention" in golden:
        assert np.array_equal(attention[0, 0].numpy(), golden[f"{case}_attention"])  # bit-exact
        checked += 1
    saved, raw, latent = enhancer.predict(rgb)
    key = f"{case}_output_raw{suffix}"
    if key in golden:
        assert raw.shape == golden[key].shape
        assert np.abs(raw.numpy() - golden[key]).max() <= tolerance, key
        checked += 1
    if f"{case}_output_raw_rows{suffix}" in golden:
        rows, cols = golden[f"{case}_output_raw_rows_index"], golden[f"{case}_output_raw_cols_index"]
        assert np.abs(raw[0][:, rows].numpy() - golden[f"{case}_output_raw_rows{suffix}"]).max() <= tolerance
        assert np.abs(raw[0][:, :, cols].numpy() - golden[f"{case}_output_raw_cols{suffix}"]).max() <= tolerance
        checked += 2
    if suffix == "" and f"{case}_latent" in golden:
        assert latent.shape == golden[f"{case}_latent"].shape
        assert np.abs(latent.numpy() - golden[f"{case}_latent"]).max() <= tolerance
        checked += 1
    if f"{case}_saved_rgb_u8{suffix}" in golden:
        _check_saved(saved, raw, golden[f"{case}_saved_rgb_u8{suffix}"])
        checked += 1
    return checked


def _has_variant(golden, case, suffix):
    return any(f"{case}_{k}{suffix}" in golden for k in ("output_raw", "output_raw_rows", "saved_rgb_u8"))


# --- checkpoint layout ------------------------------------------------------------------------------

def test_module_matches_the_authors_checkpoint_layout(reference):
    layout = json.loads((reference / "state_dict_layout.json").read_text())
    model = EnlightenGANGenerator()
    ours = [k for k in model.state_dict() if not k.endswith("num_batches_tracked")]
    assert ["module." + k for k in ours] == list(layout["keys"])  # same keys, same order
    for key, info in layout["keys"].items():
        assert list(model.state_dict()[key.removeprefix("module.")].shape) == info["shape"]
    assert sum(p.numel() for p in model.parameters()) == layout["num_parameters"] == 8_636_675


def test_checkpoint_variants_load_strictly_to_the_same_tensors(weights, tmp_path):
    authors = torch.load(weights["random"], weights_only=True)
    assert all(k.startswith("module.") for k in authors) and len(authors) == 114
    reference = EnlightenGANGenerator()
    assert load_generator(reference, weights["random"]) == 0
    variants = {
        "no_prefix": {k.removeprefix("module."): v for k, v in authors.items()},
        "float64": {k: v.double() for k, v in authors.items()},
        "num_batches_tracked": {**authors, **{f"module.bn{n}.num_batches_tracked": torch.tensor(0)
                                              for n in ("1_1", "5_1", "9_1")}},
        "state_dict_wrapper": {"state_dict": dict(authors)},
        "torch_2_module": EnlightenGANGenerator().state_dict(),  # every num_batches_tracked present
    }
    variants["torch_2_module"].update({k.removeprefix("module."): v for k, v in authors.items()})
    for name, state in variants.items():
        torch.save(state, tmp_path / f"{name}.pth")
        model = EnlightenGANGenerator()
        load_generator(model, tmp_path / f"{name}.pth")
        for (k, a), b in zip(model.state_dict().items(), reference.state_dict().values()):
            if not k.endswith("num_batches_tracked"):
                assert torch.equal(a, b), (name, k)
    torch.save({k: v.half() for k, v in authors.items()}, tmp_path / "half.pth")  # lossy, but loads
    load_generator(EnlightenGANGenerator(), tmp_path / "half.pth")


def test_a_wrong_file_is_a_one_line_error_naming_the_keys(weights, tmp_path):
    authors = torch.load(weights["identity"], weights_only=True)
    broken = {k: v for k, v in authors.items() if k != "module.bn5_1.running_var"}
    broken["module.conv11.weight"] = torch.zeros(1)
    torch.save(broken, tmp_path / "broken.pth")
    with pytest.raises(ToolkitError) as info:
        EnlightenGAN(weights=str(tmp_path / "broken.pth"))
    message = str(info.value)
    assert "\n" not in message and "bn5_1.running_var" in message and "conv11.weight" in message
    assert "missing bn5_1.running_var;" in message and "unexpected conv11.weight" in message
    dce = shared_path("reference", "zerodce", "official_Epoch99.pth")  # another enhancer's weights
    with pytest.raises(ToolkitError, match=r"missing .* \(114 in all\)"):
        EnlightenGAN(weights=str(dce))
    with pytest.raises(ToolkitError, match="not found"):
        EnlightenGAN(weights=str(tmp_path / "absent.pth"))


def test_without_weights_the_error_says_where_the_authors_publish_them():
    if ENHANCERS.default_file("enlightengan") is not None:
        pytest.skip("a 200_net_G_A.pth is installed where its tag enlightengan.authors looks")
    with pytest.raises(ToolkitError, match="no weights given; build it by name .*--enhancer-weights PATH"):
        EnlightenGAN()  # the class itself looks up no default: its tag is declared once, in its package
    ok, why = ENHANCERS.get("enlightengan").availability()
    assert ok is False and "github.com/VITA-Group/EnlightenGAN" in why and "Google Drive" in why
    with pytest.raises(ToolkitError) as info:  # by name, as the command line builds it: the tag's file, named
        create_enhancer("enlightengan")
    message = str(info.value)
    assert "\n" not in message and "Google Drive" in message and "github.com/VITA-Group/EnlightenGAN" in message
    assert message.startswith(f"{REPO / 'enhancers/enlightengan/weights/200_net_G_A.pth'}: enhancer "
                              "enlightengan.authors: weights file not found")


@contextmanager
def _reference_convolution():
    """torch's reference convolution (im2col + BLAS, oneDNN off) for the block: what
    ``torch.backends.mkldnn.flags(enabled=False)`` does, without its restoring the TF32 flag, which
    warns on every CPU-only build."""
    saved = torch.backends.mkldnn.enabled
    torch.backends.mkldnn.enabled = False
    try:
        yield
    finally:
        torch.backends.mkldnn.enabled = saved


# --- golden equivalence ---------------------------------------------------------------------------

@pytest.mark.parametrize("suffix", VARIANTS)
def test_faithful_module_reproduces_the_small_goldens(golden, plain, suffix):
    with _reference_convolution():
        checked = sum(_check_case(golden, plain[suffix], case, suffix) for case in SMALL
                      if _has_variant(golden, case, suffix))
    assert checked == {"": 19, "_acfalse": 9, "_bnrandom": 7}[suffix]


def test_intermediate_tensors(golden, plain):
    x, attention = network_input(torch.from_numpy(_rgb(golden, "crop127x127")).permute(2, 0, 1)[None])
    debug: dict = {}
    with torch.inference_mode(), _reference_convolution():
        plain[""].model(x, attention, debug)
    assert np.array_equal(debug["conv1_1_input"].numpy(), golden["crop127x127_debug_conv1_1_input"])
    for name in ("bn5_1_output", "conv10_output"):
        assert np.abs(debug[name].numpy() - golden[f"crop127x127_debug_{name}"]).max() <= 1e-5


# the fast path on the large frames: every one for the default weights (1920×1080 included); the
# other variants differ from it only in size-independent ways (align_corners' ×2 upsampling, the BN
# statistics), so they take the two smallest of them, whose odd sizes still pad
FAST_LARGE = {"": LARGE, "_acfalse": ["lime4", "lime2"], "_bnrandom": ["lime4"]}


@pytest.mark.parametrize("suffix", VARIANTS)
def test_fast_path_reproduces_every_golden(golden, fast, suffix):
    """The small cases and the large frames of FAST_LARGE through the CPU fast path."""
    if fast[suffix].fast is None:
        pytest.skip("no oneDNN here")
    cases = SMALL + FAST_LARGE[suffix]
    assert {c for c in LARGE if _has_variant(golden, c, suffix)} >= set(FAST_LARGE[suffix])
    checked = sum(_check_case(golden, fast[suffix], case, suffix, FAST_TOLERANCE)
                  for case in cases if _has_variant(golden, case, suffix))
    assert checked == {"": 33, "_acfalse": 14, "_bnrandom": 8}[suffix]


def test_fast_path_matches_the_module_and_batches(golden, plain, fast):
    crops = [_rgb(golden, c) for c in ("crop127x127",)] + [_rgb(golden, "uav00001")[470:597, 1100:1227]]
    for suffix in VARIANTS:
        for rgb in crops:
            x, attention = network_input(torch.from_numpy(rgb).permute(2, 0, 1)[None])
            a, b = plain[suffix].generator(x, attention)[0], fast[suffix].generator(x, attention)[0]
            # each is ~1e-5 from float64 on the identity-BN weights (larger activations), ~3e-6 on the
            # random-BN ones; a misplaced BN or wrong concat order would be 0.1–1
            assert (a - b).abs().max() <= (1e-5 if suffix == "_bnrandom" else 2e-5)
    # a batch of patches (the Siamese trackers' path) equals the patches one by one
    batch = torch.from_numpy(np.stack(crops)).permute(0, 3, 1, 2).float() / 255
    together = fast[""].enhance_tensor(batch)
    alone = torch.cat([fast[""].enhance_tensor(batch[i:i + 1]) for i in range(2)])
    assert together.shape == batch.shape and (together - alone).abs().max() <= 1e-5
    saved, _, _ = fast[""].predict(crops[0])
    assert np.abs(together[0].permute(1, 2, 0).numpy() * 255 - saved).max() <= 1.0  # same image, float


def test_batch_norm_folding_is_exact_at_the_borders(golden, fast):
    from enhancers.enlightengan.fast import FOLDED, FastGenerator

    enhancer = fast["_bnrandom"]  # random BN shifts: a border pixel without its correction is ~0.1 off
    if enhancer.fast is None:
        pytest.skip("no oneDNN here")
    assert sorted(enhancer.fast.folded) == sorted(FOLDED.values()) and len(FOLDED) == 12
    unfolded = FastGenerator(enhancer.model, fold=False)
    rgb = _rgb(golden, "uav00001")
    for h, w in ((127, 127), (40, 70), (16, 16)):  # 16²: the bottleneck is 1×1, deep layers unfold
        x, attention = network_input(torch.from_numpy(np.ascontiguousarray(rgb[500:500 + h, 1000:1000 + w]))
                                     .permute(2, 0, 1)[None])
        a, b = enhancer.fast(x, attention)[0], unfolded(x, attention)[0]
        assert (a - b).abs().max() <= 1e-5, (h, w)


# --- the enhancer interface ----------------------------------------------------------------------

def test_enhance_is_the_authors_saved_image_in_bgr(golden, fast):
    bgr = golden["crop145x160_input_bgr_u8"]
    out = fast[""](bgr)
    assert out.shape == bgr.shape and out.dtype == np.uint8
    _check_saved(np.ascontiguousarray(out[:, :, ::-1]), fast[""].predict(_rgb(golden, "crop145x160"))[1],
                 golden["crop145x160_saved_rgb_u8"])
    wide = fast[""](golden["wide2403x37_input_bgr_u8"])  # the authors' 2402×36: last row/column repeated
    assert wide.shape == (37, 2403, 3)
    assert np.array_equal(wide[:36, :2402][:, :, ::-1], saved_image(fast[""].predict(_rgb(golden, "wide2403x37"))[1]))
    assert np.array_equal(wide[36], wide[35]) and np.array_equal(wide[:, 2402], wide[:, 2401])
    with pytest.raises(ToolkitError, match="too small"):
        fast[""](np.zeros((5, 40, 3), np.uint8))


def test_bounded_frames_apply_the_low_resolution_residual(golden, weights):
    frame = golden["uav00001_1280x720_input_bgr_u8"]
    bounded = EnlightenGAN(weights=str(weights["identity"]), map_size=320)
    assert bounded.map_scale(720, 1280) == 0.25 and bounded.map_scale(287, 287) == 1.0
    out = bounded(frame)
    assert out.shape == frame.shape and out.dtype == np.uint8
    # same as upsampling the residual of the generator run on the downscaled frame by hand
    rgb = torch.from_numpy(np.ascontiguousarray(frame[:, :, ::-1])).permute(2, 0, 1)[None]
    x, attention = network_input(rgb)
    small = torch.nn.functional.interpolate(x, scale_factor=0.25, mode="bilinear", antialias=True)
    debug: dict = {}
    bounded.generator(small, attention_map(small), debug)
    r = torch.nn.functional.interpolate(debug["r"], size=(720, 1280), mode="bilinear")
    expected = saved_image(x + attention * r)[:, :, ::-1]
    assert np.abs(out.astype(int) - expected).max() <= 1
    # the full-resolution output is not the bounded one (the option does something) but close
    full = golden["uav00001_1280x720_output_raw_rows"][:, 2]  # middle row, raw
    mid = (x + attention * r)[0][:, 360].numpy()
    assert 0 < np.abs(mid - full).mean() < 0.1
    with pytest.raises(ToolkitError, match="map_size"):
        EnlightenGAN(weights=str(weights["identity"]), map_size=-1)


def test_registered_with_weights_and_map_size_parameters(weights):
    from toolkit.core.registry import accepts_parameter

    enhancer = create_enhancer("enlightengan", weights=str(weights["identity"]), map_size=0)
    assert isinstance(enhancer, EnlightenGAN) and enhancer.map_size is None and enhancer.learned
    assert enhancer.num_parameters == 8_636_675
    assert accepts_parameter("enhancer", "enlightengan", "weights", unreadable=False) is True
    assert accepts_parameter("enhancer", "enlightengan", "map_size", unreadable=False) is True


# --- commands ----------------------------------------------------------------------------------------

def test_toolkit_enhance_writes_the_full_size_image(golden, weights, tmp_path):
    import cv2

    from toolkit.cli import main

    cv2.imwrite(str(tmp_path / "crop.png"), golden["crop255x143_input_bgr_u8"])
    assert main(["enhance", str(tmp_path / "crop.png"), "--enhancer", "enlightengan", "--enhancer-weights",
                 str(weights["random"]), "--out", str(tmp_path / "out")]) == 0
    out = cv2.imread(str(tmp_path / "out" / "crop.png"))[:, :, ::-1]
    enhancer = EnlightenGAN(weights=str(weights["random"]), map_size=None)
    _check_saved(np.ascontiguousarray(out), enhancer.predict(_rgb(golden, "crop255x143"))[1],
                 golden["crop255x143_saved_rgb_u8_bnrandom"])


def test_onnx_export_matches_torch(golden, weights, tmp_path, capsys):
    import onnxruntime as ort

    from toolkit.cli import main

    path = tmp_path / "enlightengan.onnx"
    assert main(["export", "--enhancer", "enlightengan", "--enhancer-weights", str(weights["random"]), "--size", "143x255",
                 "--out", str(path)]) == 0
    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    assert [o.name for o in session.get_outputs()] == ["enhanced", "latent"]
    bgr = golden["crop255x143_input_bgr_u8"]
    image = (bgr[:, :, ::-1].astype(np.float32) / 255).transpose(2, 0, 1)[None].copy()
    enhanced, latent = session.run(None, {"image": image})
    enhancer = EnlightenGAN(weights=str(weights["random"]), map_size=None, fast=False)
    _, raw, ours_latent = enhancer.predict(_rgb(golden, "crop255x143"))
    assert np.abs(enhanced - ((raw + 1) / 2).clamp(0, 1).numpy()).max() <= 1e-5
    assert np.abs(latent - ours_latent.numpy()).max() <= 1e-5
    assert np.abs(raw.numpy() - golden["crop255x143_output_raw_bnrandom"]).max() <= 1e-5
    capsys.readouterr()
    assert main(["export", "--enhancer", "enlightengan", "--enhancer-weights", str(weights["random"]), "--dynamic-size",
                 "--out", str(tmp_path / "dynamic.onnx")]) != 0
    error = capsys.readouterr().err
    assert "--dynamic-size is not supported" in error and len(error.strip().splitlines()) == 1


@pytest.mark.parametrize("tracker,mode", [("csrt", "frame"), ("csrt", "roi"), ("nanotrack", "patch")])
def test_toolkit_track_in_every_mode(golden, weights, tmp_path, tracker, mode, capsys):
    """frame, roi, and patch (NanoTrack's template and search crops through enhance_tensor)."""
    import cv2

    from toolkit.cli import main
    from toolkit.core.io import read_boxes
    from toolkit.core.registry import TRACKERS

    if not TRACKERS.get(tracker).availability()[0]:
        pytest.skip(f"{tracker} not runnable here")
    frame = golden["uav00001_input_bgr_u8"][420:564, 960:1200]  # 240×144 of the night frame
    for i in range(3):
        cv2.imwrite(str(tmp_path / f"{i:04d}.png"), np.roll(frame, 2 * i, axis=1))
    out = tmp_path / f"{tracker}_{mode}"
    assert main(["track", "--video", str(tmp_path), "--tracker", tracker, "--enhancer", "enlightengan",
                 "--enhancer-weights", str(weights["random"]), "--mode", mode, "--init", "100,50,40,30",
                 "--no-video", "--out", str(out)]) == 0
    capsys.readouterr()
    assert len(read_boxes(out / "boxes.txt")) == 3
    latency = np.loadtxt(out / "latency.csv", delimiter=",", skiprows=1)
    assert (latency[1:, 2] > 0).all()  # the enhancer ran on every tracked frame
