"""dimp50 / prdimp50 against the authors' tracker (pytracking 7eb9e74) on stand-in weights, and their plumbing.

The goldens (``../shared/reference/dimp``) hold the authors' own run on real frames with
intermediate tensors; the stand-in weights are regenerated bit for bit by ``make_weights.py``.
The ResNet-50 runs are expensive on a CPU, so each golden run is made once per module and shared.
"""

from __future__ import annotations

import copy
import json
import math

import numpy as np
import pytest
import torch

from tests.conftest import shared_path
from tests.trackers.dimp_helpers import read_frames, write_checkpoint
from toolkit.core.errors import ToolkitError
from trackers.dimp.prroi import prroi_pool2d

FLAGS = {"normal": 0, "hard_negative": 1, "uncertain": 2, "not_found": 3}
NORAND_AUG = {"fliplr": True, "rotate": [10, -10, 45, -45], "blur": [(3, 1), (1, 3), (2, 2)],
              "relativeshift": [(0.6, 0.6), (-0.6, 0.6), (0.6, -0.6), (-0.6, -0.6)]}
# 'norand' of the README: no random shifts, no dropout, no jittered proposals (no RNG at all)
NORAND = {"random_shift_factor": 0, "num_init_random_boxes": 0, "augmentation": NORAND_AUG}


def _ref():
    return shared_path("reference", "dimp")


@pytest.fixture(scope="module")
def checkpoints(tmp_path_factory):
    folder = tmp_path_factory.mktemp("dimp-weights")
    return {v: write_checkpoint(_ref(), v, folder) for v in ("dimp50", "prdimp50")}


@pytest.fixture(scope="module")
def goldens():
    return {v: np.load(_ref() / f"golden_{v}.npz") for v in ("dimp50", "prdimp50")}


def _numpy(value):
    if isinstance(value, torch.Tensor):
        return value.detach().cpu().numpy()
    if isinstance(value, dict):
        return {k: _numpy(v) for k, v in value.items()}
    return value


def _build(variant, checkpoint, **kwargs):
    from toolkit.core.registry import create_tracker

    old = torch.get_num_threads()
    torch.set_num_threads(1)  # the goldens' setting; also keeps this module off the other core
    try:
        return create_tracker(variant, weights=str(checkpoint), **kwargs)
    finally:
        torch.set_num_threads(old)


def _track(tracker, images, start, stop, frames):
    old = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        for im in images[start:stop]:
            box = tracker.track(im)
            rec = _numpy(tracker.last)
            rec["box"] = np.array(box)
            frames.append(rec)
    finally:
        torch.set_num_threads(old)


def _snapshot(tracker):
    """A copy of the tracker's state that shares its network (and owns a copy of its generator)."""
    clone = copy.deepcopy(tracker, memo={id(tracker.net): tracker.net, id(tracker.generator): None,
                                         id(tracker.init_info): {}, id(tracker.last): {}})
    clone.generator = torch.Generator()
    clone.generator.set_state(tracker.generator.get_state())
    return clone


class Runs:
    """Golden runs made on demand and kept for the module: (variant, seq, config) → record."""

    def __init__(self, checkpoints, goldens):
        self.checkpoints, self.goldens, self.cache = checkpoints, goldens, {}
        self.snapshots = {}

    def meta(self, variant):
        return json.loads(str(self.goldens[variant]["meta_json"]))

    def images(self, variant, seq):
        frames = self.meta(variant)["sequences"][seq]["frames"]
        return read_frames(shared_path("data"), frames)

    def get(self, variant, seq, config, frames):
        key = (variant, seq, config)
        if key in self.cache and len(self.cache[key]["frames"]) + 1 >= frames:
            return self.cache[key]
        meta = self.meta(variant)["sequences"][seq]
        images = self.images(variant, seq)[:frames]
        if config == "skip5":
            # identical to 'default' up to frame_num 5 (train_skipping only acts at frame_num 6): branch off it
            base = self.get(variant, seq, "default", 5)
            clone = self.snapshots[(variant, seq)]
            clone.params = clone.params.with_overrides({"train_skipping": 5})
            record = {"init": base["init"], "frames": list(base["frames"][:4])}
            _track(clone, images, 5, frames, record["frames"])
        else:
            # the goldens are checked on the plain backbone (the authors' computation); 'fused' is the
            # default fast path (BN folded, channels-last), checked at the box level
            kwargs = {"seed": 1 if config == "seed1" else 0, "fast_backbone": config == "fused"}
            if config == "norand":
                kwargs["overrides"] = NORAND
            tracker = _build(variant, self.checkpoints[variant], **kwargs)
            tracker.record = True
            old = torch.get_num_threads()
            torch.set_num_threads(1)
            try:
                tracker.init(images[0], meta["init_box_xywh"])
            finally:
                torch.set_num_threads(old)
            record = {"init": _numpy(tracker.init_info), "frames": [],
                      "filter": tracker.target_filter.numpy().copy(),
                      "modulation": [m.numpy().copy() for m in tracker.iou_modulation],
                      "dropout_keep": _numpy(getattr(tracker, "dropout_keep", None)),
                      "transform_shifts": [t.shift for t in tracker.transforms]}
            _track(tracker, images, 1, min(frames, 5), record["frames"])
            if config == "default" and tracker.frame_num == 5:  # the state 'skip5' branches off
                self.snapshots[(variant, seq)] = _snapshot(tracker)
            _track(tracker, images, min(frames, 5), frames, record["frames"])
        self.cache[key] = record
        return record


@pytest.fixture(scope="module")
def runs(checkpoints, goldens):
    return Runs(checkpoints, goldens)


def _close(actual, expected, atol=0.0, rtol=0.0, what=""):
    actual, expected = np.asarray(actual, np.float64), np.asarray(expected, np.float64)
    assert actual.shape == expected.shape, what
    limit = atol + rtol * np.abs(expected).max()
    diff = np.abs(actual - expected).max() if expected.size else 0.0
    assert diff <= limit, f"{what}: max |diff| {diff:.3g} > {limit:.3g}"


# -- PrRoIPool ----------------------------------------------------------------------------------------------------
def _pool(feat, roi, ph=1, pw=1, scale=1.0):
    return prroi_pool2d(torch.as_tensor(feat, dtype=torch.float64)[None, None],
                        torch.tensor([[0.0, *roi]], dtype=torch.float64), ph, pw, scale)[0, 0].numpy()


def test_prroi_closed_forms():
    const = np.full((7, 9), 2.5)
    # inside the sample grid the interpolant of a constant is that constant
    assert np.allclose(_pool(const, (1.0, 1.5, 6.25, 4.0), 2, 3), 2.5, atol=1e-12)
    # a plane is averaged exactly: the bin mean is its value at the bin centre
    yy, xx = np.mgrid[0:7, 0:9]
    plane = 0.3 * xx - 0.7 * yy + 1.0
    out = _pool(plane, (1.0, 1.0, 7.0, 5.0), 2, 3)  # bins 2×2 px: centres x = 2, 4, 6; y = 2, 4
    expect = np.array([[0.3 * cx - 0.7 * cy + 1.0 for cx in (2, 4, 6)] for cy in (2, 4)])
    assert np.allclose(out, expect, atol=1e-12)
    # one impulse: ∬ Λ(x)Λ(y) = 1 over its 2×2 support → 1/4 per unit area
    impulse = np.zeros((7, 9))
    impulse[3, 4] = 1.0
    assert math.isclose(_pool(impulse, (3.0, 2.0, 5.0, 4.0))[0, 0], 0.25, abs_tol=1e-14)
    assert math.isclose(_pool(impulse, (4.0, 3.0, 5.0, 4.0))[0, 0], 0.25, abs_tol=1e-14)  # quarter: (1/2)²/1
    # off the map: f falls linearly to 0 between index -1 and 0 → ∫_{-2}^{0} = 1/2 per axis, area 4
    ones = np.ones((7, 9))
    assert math.isclose(_pool(ones, (-2.0, -2.0, 0.0, 0.0))[0, 0], 0.0625, abs_tol=1e-14)
    assert _pool(ones, (-5.0, -5.0, -1.0, -1.0))[0, 0] == 0.0  # entirely beyond the fall-off
    # spatial scale multiplies the roi: [8, 8, 24, 24] at 1/8 is [1, 1, 3, 3]
    assert np.allclose(_pool(plane, (8.0, 8.0, 24.0, 24.0), 1, 1, 1 / 8), 0.3 * 2 - 0.7 * 2 + 1.0, atol=1e-12)
    # empty or negative width: 0
    assert _pool(ones, (3.0, 2.0, 3.0, 5.0))[0, 0] == 0.0
    assert _pool(ones, (4.0, 2.0, 3.0, 5.0))[0, 0] == 0.0


def _dense_reference(feat, roi, ph, pw, scale, samples):
    """Midpoint rule with samples² points per bin of the zero-padded bilinear interpolant (float64 loops)."""
    h, w = feat.shape
    x1, y1, x2, y2 = (v * scale for v in roi)
    bw, bh = max(x2 - x1, 0) / pw, max(y2 - y1, 0) / ph
    padded = np.zeros((h + 2, w + 2))
    padded[1:-1, 1:-1] = feat

    def f(y, x):
        if y <= -1 or x <= -1 or y >= h or x >= w:
            return 0.0
        y0, x0 = math.floor(y), math.floor(x)
        dy, dx = y - y0, x - x0
        p = padded[y0 + 1:y0 + 3, x0 + 1:x0 + 3]
        return (p[0, 0] * (1 - dy) * (1 - dx) + p[0, 1] * (1 - dy) * dx + p[1, 0] * dy * (1 - dx) + p[1, 1] * dy * dx)

    out = np.zeros((ph, pw))
    if bw * bh == 0:
        return out
    for i in range(ph):
        for j in range(pw):
            ys = y1 + i * bh + (np.arange(samples) + 0.5) * bh / samples
            xs = x1 + j * bw + (np.arange(samples) + 0.5) * bw / samples
            out[i, j] = np.mean([f(y, x) for y in ys for x in xs])
    return out


def test_prroi_against_verification_cases():
    """The cases of prroi_verification.json (pooled sizes × scales × roi kinds on N(0,1) 2×3×7×9 features):
    float32 API vs float64 path within its recorded worst differences, and the dense midpoint rule
    converging to it as recorded there."""
    verification = json.loads((_ref() / "prroi_verification.json").read_text())
    worst = verification["worst"]
    rng = np.random.default_rng(0)
    feats = rng.standard_normal((2, 3, 7, 9))
    kinds = {"inside": (1.3, 0.7, 6.9, 5.2), "outside": (-2.4, -1.5, 3.1, 9.3), "tiny": (3.1, 2.2, 3.3, 2.45),
             "integer": (1.0, 2.0, 7.0, 5.0), "empty": (4.0, 3.0, 2.0, 5.0)}  # in feature cells
    seen = set()
    for case in verification["cases"]:
        ph, pw = case["pooled"]
        scale = case["spatial_scale"]
        roi = tuple(v / scale for v in kinds[case["mode"]])  # input pixels; scaled back inside the op
        rois = torch.tensor([[1.0, *roi], [0.0, *roi]], dtype=torch.float64)
        f64 = prroi_pool2d(torch.from_numpy(feats), rois, ph, pw, scale)
        f32 = prroi_pool2d(torch.from_numpy(feats).float(), rois.float(), ph, pw, scale)
        assert f32.dtype == torch.float32 and f64.dtype == torch.float64
        assert (f32.double() - f64).abs().max() <= 4 * worst["fwd_f32_vs_paddle"] + 1e-7 * f64.abs().max()
        if case["mode"] == "empty":
            assert (f64 == 0).all()
        dense = _dense_reference(feats[1, 0], roi, ph, pw, scale, 32)
        assert np.abs(dense - f64[0, 0].numpy()).max() <= verification["dense_sampling"]["S=16"][
            "max_abs_diff_vs_paddle_ref"]
        seen.add((ph, pw, scale, case["mode"]))
    assert len(seen) == len(verification["cases"]) == 35  # 7 (pooled size, scale) pairs × 5 roi kinds


def test_prroi_roi_gradient_is_the_analytic_derivative():
    rng = np.random.default_rng(1)
    feat = torch.from_numpy(rng.standard_normal((1, 2, 7, 9)))
    rois = torch.tensor([[0.0, 1.3, 0.7, 6.9, 5.2], [0.0, -1.4, -0.5, 3.1, 7.3], [0.0, 3.1, 2.2, 3.3, 2.45]],
                        dtype=torch.float64, requires_grad=True)
    upstream = torch.from_numpy(rng.standard_normal((3, 2, 3, 2)))
    (prroi_pool2d(feat, rois, 3, 2, 1.0) * upstream).sum().backward()
    numeric = torch.zeros_like(rois)
    eps = 1e-6
    for r in range(3):
        for c in range(1, 5):
            plus, minus = rois.detach().clone(), rois.detach().clone()
            plus[r, c] += eps
            minus[r, c] -= eps
            numeric[r, c] = ((prroi_pool2d(feat, plus, 3, 2, 1.0) - prroi_pool2d(feat, minus, 3, 2, 1.0))
                             * upstream).sum() / (2 * eps)
    assert torch.allclose(rois.grad, numeric, atol=1e-7)
    assert (rois.grad[:, 0] == 0).all()  # the batch index gets none
    # empty roi: zero output, zero (finite) gradient
    empty = torch.tensor([[0.0, 4.0, 3.0, 2.0, 5.0]], dtype=torch.float64, requires_grad=True)
    prroi_pool2d(feat, empty, 2, 2, 1.0).sum().backward()
    assert torch.isfinite(empty.grad).all() and (empty.grad == 0).all()


# -- checkpoints ---------------------------------------------------------------------------------------------------
def test_checkpoint_errors(tmp_path, monkeypatch):
    from toolkit.core.registry import create_tracker

    monkeypatch.delenv("TOOLKIT_WEIGHTS", raising=False)
    with pytest.raises(ToolkitError, match="MODEL_ZOO"):
        create_tracker("dimp50")
    with pytest.raises(ToolkitError, match="not found"):
        create_tracker("prdimp50", weights=str(tmp_path / "nope.pth"))
    bad = tmp_path / "bad.pth"
    torch.save({"net": {"feature_extractor.conv1.weight": torch.zeros(64, 3, 7, 7), "extra.weight": torch.ones(1)}},
               bad)
    with pytest.raises(ToolkitError) as info:
        create_tracker("dimp50", weights=str(bad))
    message = str(info.value)
    assert "\n" not in message and "weights do not fit the dimp50 network: missing " in message
    assert "unexpected extra.weight" in message
    if not torch.cuda.is_available():
        with pytest.raises(ToolkitError, match="device='cuda' names a GPU, but torch sees none here"):
            create_tracker("dimp50", weights=str(bad), device="cuda")
    with pytest.raises(ToolkitError, match="device='gpu0' is not a device this toolkit runs on"):
        create_tracker("dimp50", weights=str(bad), device="gpu0")
    junk = tmp_path / "junk.pth"
    junk.write_bytes(b"not a checkpoint")
    with pytest.raises(ToolkitError, match="cannot read|not a loadable"):
        create_tracker("dimp50", weights=str(junk))


def test_checkpoint_formats(checkpoints, tmp_path):
    """Bare state dicts, float16/float64 tensors and pytracking's pickled bookkeeping objects all load."""
    import sys
    import types

    from trackers.dimp.network import DiMPNet
    from trackers.dimp.weights import load_checkpoint

    state = torch.load(checkpoints["prdimp50"], weights_only=True)["net"]
    mixed = {k: (v.double() if i % 2 else v.half()) if v.is_floating_point() else v
             for i, (k, v) in enumerate(state.items())}
    bare = tmp_path / "bare.pth"
    torch.save(mixed, bare)
    net = DiMPNet("prdimp50")
    load_checkpoint(net, "prdimp50", str(bare))
    got = net.state_dict()
    for key in ("classifier.filter_initializer.filter_conv.weight", "feature_extractor.bn1.running_var"):
        assert got[key].dtype == torch.float32 and torch.equal(got[key], mixed[key].float())
    # a pytracking-style file whose pickle carries an ltr class: rebuilt as an inert placeholder, never run
    module = types.ModuleType("ltr.admin.model_constructor")
    exec("class NetConstructor:\n    def __init__(self, f): self.fun_name = f\n", module.__dict__)
    fake = {"ltr": types.ModuleType("ltr"), "ltr.admin": types.ModuleType("ltr.admin"),
            "ltr.admin.model_constructor": module}
    sys.modules.update(fake)
    try:
        wrapped = tmp_path / "pytracking_style.pth"
        torch.save({"net": state, "constructor": module.NetConstructor("klcedimpnet50"), "epoch": 50}, wrapped)
    finally:
        for name in fake:
            sys.modules.pop(name, None)
    net2 = DiMPNet("prdimp50")
    load_checkpoint(net2, "prdimp50", str(wrapped))
    assert all(torch.equal(v, state[k]) for k, v in net2.state_dict().items())


def test_fused_backbone_matches_plain(checkpoints, runs):
    from trackers.dimp.fast import fuse_backbone, fuse_iou_features
    from trackers.dimp.network import DiMPNet
    from trackers.dimp.weights import load_checkpoint

    net = DiMPNet("dimp50")
    load_checkpoint(net, "dimp50", str(checkpoints["dimp50"]))
    net.eval()
    patches = torch.from_numpy(runs.get("dimp50", "boat5", "default", 20)["init"]["patches"][:2])
    im = (patches / 255 - net._mean) / net._std
    with torch.no_grad():
        plain = net.feature_extractor(im)
        fused = fuse_backbone(net.feature_extractor)(im)
    for k in ("layer2", "layer3"):
        assert fused[k].is_contiguous()
        rel = float((fused[k] - plain[k]).abs().max() / plain[k].abs().max())
        assert rel < 1e-5, (k, rel)
    with torch.no_grad():
        plain_iou = net.bb_regressor.get_iou_feat(plain["layer2"], plain["layer3"])
        fused_iou = fuse_iou_features(net.bb_regressor)(plain["layer2"], plain["layer3"])
    for a, b in zip(fused_iou, plain_iou):
        assert a.is_contiguous() and float((a - b).abs().max() / b.abs().max()) < 1e-5


# -- golden equivalence --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("variant", ["dimp50", "prdimp50"])
def test_golden_init(variant, runs, goldens):
    g, p = goldens[variant], "boat5/default/"
    rec = runs.get(variant, "boat5", "default", 20)
    init = rec["init"]
    assert np.array_equal(init["patches"][0], g[p + "init_patch_identity"])
    _close(init["patches"].mean(axis=(2, 3)), g[p + "init_patches_mean_per_sample_channel"], atol=1e-4,
           what="patch means")
    _close(init["patches"].std(axis=(2, 3), ddof=1), g[p + "init_patches_std_per_sample_channel"], rtol=1e-5,
           what="patch stds")
    for layer in ("layer2", "layer3"):  # relative to the map's scale (layer3 reaches ~35-75)
        feat = init["backbone"][layer]
        _close(feat[0, :8], g[p + f"init_{layer}_sample0_ch0-7"], rtol=1e-4, what=layer)
        _close(feat.mean(axis=(1, 2, 3)), g[p + f"init_{layer}_mean_per_sample"], rtol=1e-4, what=layer)
        _close(feat[0].mean(axis=(1, 2)), g[p + f"init_{layer}_channel_mean_sample0"], rtol=1e-4, what=layer)
    clf = init["clf_feat"]
    _close(clf[0], g[p + "init_clf_feat_sample0"], atol=1e-4, what="classification features")
    _close((clf ** 2).sum(axis=(1, 2, 3)), g[p + "init_clf_feat_sqsum_per_sample"], rtol=1e-5, what="sqsum")
    _close(clf.mean(axis=(1, 2, 3)), g[p + "init_clf_feat_mean_per_sample"], atol=1e-7, what="clf means")
    assert np.array_equal(init["target_boxes"], g[p + "init_target_boxes"])
    assert np.array_equal(rec["dropout_keep"], g[p + "rng_init_dropout_keep"])
    # the random shifts are the 8 rand(2) draws of the seed, in the README's order
    shifts = np.array(rec["transform_shifts"][5:13], np.float64)
    sample_size = g[p + "init_patch_identity"].shape[-1]
    draws = g[p + "rng_init_rand_shift"].astype(np.float32)
    expected = np.trunc((torch.from_numpy(draws) - 0.5).numpy() * np.float32(sample_size) * np.float32(1 / 3))
    assert np.array_equal(shifts, expected)
    _close(init["filter_init"], g[p + "init_filter_initializer_output"], atol=1e-6, what="initializer")
    _close(init["filter_iterates"], g[p + "init_filter_iterates"].reshape(init["filter_iterates"].shape),
           atol=1e-5, what="filter iterates")
    _close(rec["filter"], g[p + "init_target_filter"], atol=1e-5, what="target filter")
    _close(rec["modulation"][0], g[p + "init_iou_modulation_3"], atol=1e-4, what="modulation 3")
    _close(rec["modulation"][1], g[p + "init_iou_modulation_4"], atol=1e-4, what="modulation 4")
    frame2 = rec["frames"][0]
    _close(frame2["scores_raw"], g[p + "frame2_scores_raw"], atol=1e-4, what="frame-2 scores")
    _close(frame2["backbone"]["layer2"][0, :8], g[p + "frame2_layer2_ch0-7"], rtol=1e-4, what="frame-2 layer2")
    _close(frame2["backbone"]["layer3"][0, :8], g[p + "frame2_layer3_ch0-7"], rtol=1e-4, what="frame-2 layer3")


def _check_frames(rec, g, p, frames):
    n = min(frames, len(rec["frames"]) + 1)
    flags = [FLAGS[f["flag"]] for f in rec["frames"][:n - 1]]
    assert flags == list(g[p + "flag"][1:n])
    for i, f in enumerate(rec["frames"][:n - 1], 1):
        where = f"{p} frame {i + 1}"
        _close(f["box"], g[p + "boxes"][i], atol=0.01, what=where + " box")
        _close(f["score_map"], g[p + "score_map_all"][i], atol=1e-4, what=where + " score map")
        _close(f["max_score"], g[p + "max_score"][i], atol=1e-4, what=where + " max score")
        _close(f["sample_pos"], g[p + "sample_pos"][i], atol=1e-3, what=where + " sample pos")
        update = g[p + "classifier_update"][i]
        assert f["classifier_update"] == (bool(update[0]), bool(update[1])), where
        if f["flag"] == "not_found":
            assert "iou_trace_ious" not in f
            continue
        if f.get("rng_box_jitter") is not None:
            assert np.array_equal(f["rng_box_jitter"], g[p + "rng_box_jitter"][i]), where
        _close(f["iou_init_boxes"], g[p + "iou_init_boxes"][i], atol=0.01, what=where + " proposals")
        _close(f["iou_trace_boxes"], g[p + "iou_trace_boxes"][i], atol=0.01, what=where + " refinement boxes")
        _close(f["iou_trace_ious"], g[p + "iou_trace_ious"][i], atol=1e-4, rtol=1e-4, what=where + " IoUs")
        _close(f["iou_output_ious"], g[p + "iou_output_ious"][i], atol=1e-4, rtol=1e-4, what=where + " IoUs out")
        if "update_target_box" in f:
            _close(f["update_target_box"], g[p + "update_target_box"][i], atol=0.01, what=where + " memory box")


@pytest.mark.parametrize("variant", ["dimp50", "prdimp50"])
def test_golden_boat5_default(variant, runs, goldens):
    """All 20 frames: flags, boxes (0.01 px), score maps, proposals and IoU predictions, memory boxes."""
    _check_frames(runs.get(variant, "boat5", "default", 20), goldens[variant], "boat5/default/", 20)


def test_golden_fused_backbone_path(runs, goldens):
    """The default fast backbone keeps the authors' flags and boxes (0.01 px); its IoUs and scores within 1e-3."""
    rec = runs.get("dimp50", "boat5", "fused", 8)
    g, p = goldens["dimp50"], "boat5/default/"
    for i, f in enumerate(rec["frames"], 1):
        assert FLAGS[f["flag"]] == g[p + "flag"][i]
        _close(f["box"], g[p + "boxes"][i], atol=0.01, what=f"fused frame {i + 1} box")
        _close(f["iou_trace_ious"], g[p + "iou_trace_ious"][i], atol=1e-3, what=f"fused frame {i + 1} IoUs")
        # oneDNN's kernels round by CPU: < 1e-4 from the goldens on an AVX2 EPYC, 4-6e-4 (0.1 % of the
        # peak score) on an AVX-512 Xeon; the features themselves agree to 1e-5 (the test above)
        _close(f["score_map"], g[p + "score_map_all"][i], atol=1e-3, what=f"fused frame {i + 1} scores")


def test_golden_dimp50_norand_hard_negative(runs, goldens):
    """No RNG at all (13 unshifted samples, 1 proposal); frame 15 is a hard negative (1 step, lr 0.02)."""
    rec = runs.get("dimp50", "boat5", "norand", 16)
    g, p = goldens["dimp50"], "boat5/norand/"
    _close(rec["init"]["target_boxes"], g[p + "init_target_boxes"], atol=0)
    _close(rec["filter"], g[p + "init_target_filter"], atol=1e-5, what="norand filter")
    assert rec["frames"][13]["flag"] == "hard_negative"
    _check_frames(rec, g, p, 16)


def test_golden_dimp50_periodic_update(runs, goldens):
    """train_skipping 5: the 2-iteration update of all stored samples at frame_num 6."""
    rec = runs.get("dimp50", "boat5", "skip5", 7)
    assert rec["frames"][4]["classifier_update"] == (True, True)
    _check_frames(rec, goldens["dimp50"], "boat5/skip5/", 7)


def test_golden_seed_gives_the_authors_boxes(runs, goldens):
    """seed=1 reproduces the authors' torch.manual_seed(1) run (person11: 1920×1080, 'inside_major' crops)."""
    rec = runs.get("prdimp50", "person11", "seed1", 3)
    g = goldens["prdimp50"]
    _check_frames(rec, g, "person11/seed1/", 3)
    # and the seed matters: seed 0's boxes are not seed 1's
    assert np.abs(g["person11/default/boxes"][1:3] - np.array([f["box"] for f in rec["frames"][:2]])).max() > 0.05
    assert abs(rec["frames"][0]["sample_pos"][0] - 541.75) < 1e-3  # the crop shifted inside the frame


# -- enhancer placement ------------------------------------------------------------------------------------------
class _Recorder:
    """An 'enhancer' that records the batches it sees and darkens them (to prove its output is used)."""

    registered_name = "recorder"

    def __init__(self):
        self.batches = []

    def enhance_tensor(self, x):
        assert x.dtype == torch.float32 and x.dim() == 4 and x.shape[1] == 3
        assert float(x.min()) >= 0 and float(x.max()) <= 1
        self.batches.append(x.clone())
        return x * 0.5


def test_patch_mode_enhances_every_sample(checkpoints, runs):
    base = runs.get("dimp50", "boat5", "default", 3)
    images = runs.images("dimp50", "boat5")[:3]
    tracker = _build("dimp50", checkpoints["dimp50"])
    assert tracker.supports_patch
    tracker.record = True
    recorder = _Recorder()
    tracker.set_enhancer(recorder)
    old = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        tracker.init(images[0], runs.meta("dimp50")["sequences"]["boat5"]["init_box_xywh"])
        tracker.track(images[1])
    finally:
        torch.set_num_threads(old)
    init_batch, search_batch = recorder.batches
    assert init_batch.shape == (13, 3, 288, 288) and search_batch.shape == (1, 3, 288, 288)
    # the enhancer sees the tracker's own samples (identity, shifts, flip, blurs, rotations), before normalisation
    assert torch.allclose(init_batch * 255, torch.from_numpy(base["init"]["patches"]), atol=1e-3)
    assert torch.allclose(search_batch * 255, torch.from_numpy(base["frames"][0]["patches"]), atol=1e-3)
    # and its output is what the network gets (the recorded samples are the un-enhanced ones)
    assert torch.allclose(tracker.init_info["patches"], torch.from_numpy(base["init"]["patches"]))
    assert not np.allclose(tracker.last["scores_raw"], base["frames"][0]["scores_raw"])


def test_registered_and_listed():
    from toolkit.core.registry import TRACKERS

    for name in ("dimp50", "prdimp50"):
        assert name in TRACKERS
        assert "MODEL_ZOO" in TRACKERS.get(name).description or "pytracking" in TRACKERS.get(name).description


def test_weights_folder_serves_both_trackers(tmp_path, monkeypatch):
    """A folder with the model zoo's file names serves --tracker dimp50,prdimp50 (via --tracker-weights or TOOLKIT_WEIGHTS)."""
    from trackers.dimp.weights import find_checkpoint as find_weights

    monkeypatch.setenv("TOOLKIT_CACHE", str(tmp_path / "cache"))
    monkeypatch.delenv("TOOLKIT_WEIGHTS", raising=False)
    assert find_weights(None, "dimp50") is None
    (tmp_path / "dimp50.pth").write_bytes(b"x")
    (tmp_path / "prdimp50.pth.tar").write_bytes(b"x")
    assert find_weights(str(tmp_path), "dimp50") == str(tmp_path / "dimp50.pth")
    monkeypatch.setenv("TOOLKIT_WEIGHTS", str(tmp_path))
    assert find_weights(None, "prdimp50") == str(tmp_path / "prdimp50.pth.tar")
    assert find_weights(str(tmp_path / "dimp50.pth"), "prdimp50") == str(tmp_path / "dimp50.pth")  # a file is a file
    monkeypatch.delenv("TOOLKIT_WEIGHTS")
    zoo = tmp_path / "cache" / "weights"
    zoo.mkdir(parents=True, exist_ok=True)
    (zoo / "prdimp50.pth").write_bytes(b"x")
    assert find_weights(None, "prdimp50") == str(zoo / "prdimp50.pth")


@pytest.mark.parametrize("mode", ["roi", "frame"])
def test_roi_and_frame_modes_run_through_the_stepper(checkpoints, runs, mode):
    """The runner enhances a window (roi) or the whole frame (frame) for DiMP as for any tracker: the
    tracker sees the enhanced pixels, so it leaves the golden (un-enhanced) track."""
    from toolkit.run import GroupStepper, PluginSpec, RunSpec

    images = runs.images("dimp50", "boat5")[:2]
    box = runs.meta("dimp50")["sequences"]["boat5"]["init_box_xywh"]
    old = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        stepper = GroupStepper([RunSpec(PluginSpec("tracker", "dimp50", {"weights": str(checkpoints["dimp50"])}), "lime",
                                        mode=mode)], box)
        first = stepper.step(images[0], 0)[0]
        second = stepper.step(images[1], 1)[0]
    finally:
        torch.set_num_threads(old)
    assert first.box == tuple(float(v) for v in box)
    assert second.enhancer_seconds > 0 and not np.array_equal(second.view, images[1])
    golden = runs.get("dimp50", "boat5", "default", 2)["frames"][0]["box"]
    assert np.isfinite(second.box).all() and np.abs(np.array(second.box) - golden).max() > 0.01


def _poisoned(state: dict, key_filter, value) -> dict:
    """``state`` with the first element of the first tensor whose key passes ``key_filter`` set to ``value``."""
    key = next(k for k in state if key_filter(k) and state[k].is_floating_point())
    poisoned = dict(state)
    poisoned[key] = state[key].clone().double() if value == 1e300 else state[key].clone()
    poisoned[key].view(-1)[0] = value
    return poisoned


# (variant, which tensor, value, through `toolkit run`): NaN and inf anywhere, and a float64 value that
# overflows float32; one row goes through the command line (one line, no run folder)
NON_FINITE = [("dimp50", lambda k: k.startswith("feature_extractor.conv1"), float("nan"), True),
              ("prdimp50", lambda k: k.endswith("running_var"), float("inf"), False),
              ("dimp50", lambda k: k.startswith("classifier."), 1e300, False)]


@pytest.mark.parametrize("variant, key_filter, value, through_run", NON_FINITE,
                         ids=["dimp50 NaN in the backbone, toolkit run", "prdimp50 inf in a BatchNorm variance",
                              "dimp50 float64 overflowing float32"])
def test_non_finite_checkpoints_are_refused_at_load(variant, key_filter, value, through_run, checkpoints, tmp_path,
                                                    capsys):
    """Before #34 they loaded, and the run died mid-sequence on NaN boxes."""
    from toolkit.cli import main
    from toolkit.core.registry import create_tracker

    state = torch.load(checkpoints[variant], weights_only=True)["net"]
    bad = tmp_path / "bad.pth"
    torch.save({"net": _poisoned(state, key_filter, value)}, bad)
    expected = f"{bad}: weights hold NaN or inf values in 1 tensor(s), first "
    if through_run:
        assert main(["run", "--tracker", variant, "--tracker-weights", str(bad), "--dataset", "rendered", "--sequences",
                     "render01", "--results", str(tmp_path / "runs"), "--no-progress"]) == 2
        err = capsys.readouterr().err
        assert expected in err and err.count("\n") == 1, err
        assert not (tmp_path / "runs").exists()
        return
    with pytest.raises(ToolkitError) as info:
        create_tracker(variant, weights=str(bad))
    assert str(info.value).startswith(expected)
