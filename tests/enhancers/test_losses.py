"""DarkLighter's and Zero-DCE's training losses against values computed here by explicit loops over
small tensors (``../shared/reference/README.md`` B.3 and C.2), and their weighted sums."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from enhancers.darklighter import losses as dl
from enhancers.darklighter.model import MENet
from enhancers.zerodce.enhancer import DCENet
from enhancers.zerodce import losses as zd


def rand(*shape, seed=0, low=0.0, high=1.0):
    return np.random.default_rng(seed).uniform(low, high, shape)


def t(a):
    return torch.tensor(a, dtype=torch.float64)


# --- DarkLighter ---------------------------------------------------------------------------------

def test_border_distance_is_the_authors_map_at_256():
    assert dl.border_distance(16).tolist() == [0, 1, 2, 3, 4, 5, 6, 7, 7, 6, 5, 4, 3, 2, 1, 0]
    assert dl.border_distance(5).tolist() == [0, 1, 2, 1, 0]
    w = dl.centre_weight_map(16, 16)
    assert w[0, 0] == pytest.approx(1.0)  # ln(e + 0)
    assert w[7, 8] == pytest.approx(math.log(math.e + math.sqrt(98)))
    assert w.dtype == torch.float64


def loop_centre(img, patch, target):
    b_, c_, h, w = img.shape
    rows, cols = h // patch, w // patch
    total, count = 0.0, 0
    for b in range(b_):
        for j in range(rows):
            for k in range(cols):
                y = img[b, :, j * patch:(j + 1) * patch, k * patch:(k + 1) * patch].mean()
                dj, dk = min(j, rows - 1 - j), min(k, cols - 1 - k)
                weight = math.log(math.e + math.sqrt(dj * dj + dk * dk))
                total += (weight * (y - target)) ** 2
                count += 1
    return total / count


@pytest.mark.parametrize("shape", [(2, 3, 48, 80), (1, 3, 50, 37)])  # 3×5 grid; 3×2 grid + leftover px
def test_centre_lightness(shape):
    img = rand(*shape)
    got = dl.centre_lightness(t(img))
    assert float(got) == pytest.approx(loop_centre(img, 16, 0.6), rel=1e-12)
    # float32 input: computed in float64 (the authors' map), returned in the input's dtype
    assert dl.centre_lightness(t(img).float()).dtype == torch.float32


def test_centre_lightness_prefers_target_and_weights_centre():
    flat = torch.full((1, 3, 48, 48), 0.6)
    assert float(dl.centre_lightness(flat)) == pytest.approx(0.0, abs=1e-12)
    centre, corner = flat.clone(), flat.clone()
    centre[:, :, 16:32, 16:32] = 0.1  # centre patch, d = (1, 1): W = ln(e + √2)
    corner[:, :, :16, :16] = 0.1      # corner patch, W = 1
    assert float(dl.centre_lightness(centre)) == pytest.approx((math.log(math.e + math.sqrt(2)) * 0.5) ** 2 / 9)
    assert float(dl.centre_lightness(corner)) == pytest.approx(0.25 / 9)


def loop_tv(maps):
    b_, m_, h, w = maps.shape
    vertical = sum((maps[b, m, i + 1, j] - maps[b, m, i, j]) ** 2
                   for b in range(b_) for m in range(m_) for i in range(h - 1) for j in range(w))
    horizontal = sum((maps[b, m, i, j + 1] - maps[b, m, i, j]) ** 2
                     for b in range(b_) for m in range(m_) for i in range(h) for j in range(w - 1))
    return (vertical / ((h - 1) * w) + horizontal / (h * (w - 1))) / b_


def test_illumination_smoothness_sums_over_maps():
    gains = rand(2, 8, 5, 7, low=0, high=2)
    assert float(dl.illumination_smoothness(t(gains))) == pytest.approx(loop_tv(gains), rel=1e-12)
    # hand value: one 2×2 map [[0, 1], [0, 1]]: vertical 0, horizontal 2 / (2·1) = 1
    assert float(dl.illumination_smoothness(t([[[[0, 1], [0, 1]]]]))) == pytest.approx(1.0)
    # summed, not averaged, over maps: 8 copies give 8×
    one = rand(1, 1, 6, 6, seed=3)
    assert float(dl.illumination_smoothness(t(np.repeat(one, 8, 1)))) == pytest.approx(8 * loop_tv(one))


def test_colour_intensity():
    img = rand(3, 3, 4, 6)
    expected = []
    for b in range(3):
        n = [math.sqrt(sum(img[b, c, i, j] ** 2 for i in range(4) for j in range(6))) for c in range(3)]
        expected.append(((n[0] - n[1]) ** 2 + (n[0] - n[2]) ** 2 + (n[2] - n[1]) ** 2) / 24)
    assert float(dl.colour_intensity(t(img))) == pytest.approx(np.mean(expected), rel=1e-12)
    # hand value: channels of constant 1, 0, 0 on 2×2: norms 2, 0, 0 → (4 + 4 + 0) / 4 = 2
    img = np.zeros((1, 3, 2, 2))
    img[0, 0] = 1
    assert float(dl.colour_intensity(t(img))) == pytest.approx(2.0)


def test_noise_energy_is_not_normalised_by_pixels():
    noise = rand(2, 8, 3, 5, low=-1, high=1)
    expected = np.mean([[sum(noise[b, m, i, j] ** 2 for i in range(3) for j in range(5)) for m in range(8)]
                        for b in range(2)])
    assert float(dl.noise_energy(t(noise))) == pytest.approx(expected, rel=1e-12)
    assert float(dl.noise_energy(torch.full((1, 8, 10, 10), 0.5))) == pytest.approx(25.0)  # 100 px × 0.25


def test_semantic_fidelity_is_the_unsquared_norm_over_the_batch():
    a, b = rand(2, 3, 4, 4, seed=1), rand(2, 3, 4, 4, seed=2)
    expected = math.sqrt(sum((x - y) ** 2 for x, y in zip(a.ravel(), b.ravel())))
    assert float(dl.semantic_fidelity(t(a), t(b), lambda x: x)) == pytest.approx(expected, rel=1e-12)
    # with the features f(x) = 2x the norm doubles (not ×4: not squared)
    assert float(dl.semantic_fidelity(t(a), t(b), lambda x: 2 * x)) == pytest.approx(2 * expected, rel=1e-12)


def test_vgg_layout_matches_torchvision_features_0_to_22():
    body = dl.vgg_layers()
    assert len(body) == 23
    convs = [i for i, m in enumerate(body) if isinstance(m, torch.nn.Conv2d)]
    pools = [i for i, m in enumerate(body) if isinstance(m, torch.nn.MaxPool2d)]
    assert convs == [0, 2, 5, 7, 10, 12, 14, 17, 19, 21] and pools == [4, 9, 16]
    assert isinstance(body[22], torch.nn.ReLU)
    assert body[21].out_channels == 512


def test_vgg_weights_load_from_a_torchvision_state_dict(tmp_path):
    # a whole torchvision vgg16 state dict: features 0..28 and classifier keys; only 0..21 are used
    full = dl.vgg_layers(dl.VGG16_RELU4_3 + ("M", 512, 512, 512))
    state = {f"features.{k}": torch.randn_like(v) * 0.05 for k, v in full.state_dict().items()}
    state["classifier.0.weight"] = torch.zeros(4, 4)
    path = tmp_path / "vgg16.pth"
    torch.save(state, path)
    features = dl.semantic_features(path)
    assert features.describe()["features"] == "vgg16-relu4_3"
    assert torch.equal(features.body[21].weight, state["features.21.weight"])
    x = torch.rand(1, 3, 32, 40)
    assert features(x).shape == (1, 512, 4, 5)
    del state["features.21.bias"]
    torch.save(state, path)
    with pytest.raises(Exception, match="missing"):
        dl.VGGFeatures(path)


def test_random_feature_fallback_is_fixed_and_meaningful():
    a, b = dl.RandomVGGFeatures(), dl.RandomVGGFeatures()
    assert all(torch.equal(p, q) for p, q in zip(a.state_dict().values(), b.state_dict().values()))
    assert not any(p.requires_grad for p in a.parameters())
    x = torch.rand(1, 3, 64, 64, generator=torch.Generator().manual_seed(0))
    assert a(x).shape == (1, 128, 8, 8)
    same = dl.semantic_fidelity(x, x, a)
    brighter = dl.semantic_fidelity(x * 1.2, x, a)
    scrambled = dl.semantic_fidelity(x.flip(-1) * 1.2, x, a)
    assert float(same) == 0.0 and 0 < float(brighter) < float(scrambled)


def test_darklighter_loss_weights_code_and_paper():
    torch.manual_seed(0)
    model = MENet()
    x = torch.rand(2, 3, 32, 32)
    outputs = model(x)
    enhanced, gains, noise = outputs
    features = dl.RandomVGGFeatures()
    raw = {"ill": dl.illumination_smoothness(gains), "col": dl.colour_intensity(enhanced),
           "cen": dl.centre_lightness(enhanced), "sem": dl.semantic_fidelity(enhanced, x, features),
           "noi": dl.noise_energy(noise)}
    code = dl.DarkLighterLoss(features)(x, outputs)
    paper = dl.DarkLighterLoss(features, "paper")(x, outputs)
    for terms, w in [(code, {"ill": 1600, "col": 50, "cen": 10, "sem": 0.001, "noi": 50}),
                     (paper, {"col": 1600, "cen": 50, "ill": 10, "sem": 0.001, "noi": 50})]:
        for k in w:
            assert float(terms[k].detach()) == pytest.approx(w[k] * float(raw[k].detach()), rel=1e-6)
        assert float(terms["total"].detach()) == pytest.approx(sum(w[k] * float(raw[k].detach()) for k in w), rel=1e-6)
    code["total"].backward()
    assert all(p.grad is not None and torch.isfinite(p.grad).all() for p in model.parameters())
    with pytest.raises(Exception, match="assignment"):
        dl.DarkLighterLoss(features, "other")


# --- Zero-DCE ------------------------------------------------------------------------------------

def loop_spatial(y, i, region=4):
    def pooled(img):
        b_, _, h, w = img.shape
        out = np.zeros((b_, h // region, w // region))
        for b in range(b_):
            for r in range(h // region):
                for c in range(w // region):
                    out[b, r, c] = img[b, :, r * region:(r + 1) * region, c * region:(c + 1) * region].mean()
        return out

    py, pi = pooled(y), pooled(i)
    b_, rows, cols = py.shape
    total = 0.0
    for b in range(b_):
        for r in range(rows):
            for c in range(cols):
                for dr, dc in [(0, -1), (0, 1), (-1, 0), (1, 0)]:
                    rr, cc = r + dr, c + dc
                    inside = 0 <= rr < rows and 0 <= cc < cols
                    ny = py[b, rr, cc] if inside else 0.0  # zero padding
                    ni = pi[b, rr, cc] if inside else 0.0
                    total += ((py[b, r, c] - ny) - (pi[b, r, c] - ni)) ** 2
    return total / (b_ * rows * cols)


def test_spatial_consistency():
    y, i = rand(2, 3, 12, 16, seed=4), rand(2, 3, 12, 16, seed=5)
    assert float(zd.spatial_consistency(t(y), t(i))) == pytest.approx(loop_spatial(y, i), rel=1e-12)
    assert float(zd.spatial_consistency(t(i), t(y))) == pytest.approx(loop_spatial(y, i), rel=1e-12)
    # hand value: one 4×4 region, Y = 1, I = 0: each of the 4 directions differs by 1 (border is 0)
    assert float(zd.spatial_consistency(torch.ones(1, 3, 4, 4), torch.zeros(1, 3, 4, 4))) == pytest.approx(4.0)
    assert float(zd.spatial_consistency(t(i), t(i))) == 0.0
    # a global offset of 0.1 cancels inside and counts only through the zero-padded border: on the
    # 3×4 pooled grid 2·3 + 2·4 = 14 border directions of 0.1² each, over 12 positions
    assert float(zd.spatial_consistency(t(i) + 0.1, t(i))) == pytest.approx(14 * 0.01 / 12, rel=1e-9)


def test_exposure_control():
    img = rand(2, 3, 32, 48, seed=6)
    expected = np.mean([(img[b, :, r * 16:(r + 1) * 16, c * 16:(c + 1) * 16].mean() - 0.6) ** 2
                        for b in range(2) for r in range(2) for c in range(3)])
    assert float(zd.exposure_control(t(img))) == pytest.approx(expected, rel=1e-12)
    assert float(zd.exposure_control(torch.full((1, 3, 16, 16), 0.1))) == pytest.approx(0.25)


def test_colour_constancy():
    img = rand(3, 3, 5, 4, seed=7)
    expected = []
    for b in range(3):
        r, g, bl = (img[b, c].mean() for c in range(3))
        expected.append(math.sqrt((r - g) ** 4 + (r - bl) ** 4 + (bl - g) ** 4))
    assert float(zd.colour_constancy(t(img))) == pytest.approx(np.mean(expected), rel=1e-12)
    # hand value: means 1, 0, 0 → √(1 + 1 + 0) = √2
    img = np.zeros((1, 3, 2, 2))
    img[0, 0] = 1
    assert float(zd.colour_constancy(t(img))) == pytest.approx(math.sqrt(2))
    grey = torch.full((1, 3, 4, 4), 0.3, requires_grad=True)  # the clamp keeps the gradient finite
    zd.colour_constancy(grey).backward()
    assert torch.isfinite(grey.grad).all()


def test_zerodce_illumination_smoothness_has_the_factor_two():
    curves = rand(2, 24, 4, 5, seed=8, low=-1, high=1)
    assert float(zd.illumination_smoothness(t(curves))) == pytest.approx(2 * loop_tv(curves), rel=1e-12)


def test_zerodce_loss_weights():
    torch.manual_seed(0)
    model = DCENet()
    x = torch.rand(2, 3, 32, 32)
    outputs = model(x)
    _, enhanced, curves = outputs
    raw = {"tv": zd.illumination_smoothness(curves), "spa": zd.spatial_consistency(enhanced, x),
           "col": zd.colour_constancy(enhanced), "exp": zd.exposure_control(enhanced)}
    terms = zd.ZeroDCELoss()(x, outputs)
    weights = {"tv": 200, "spa": 1, "col": 5, "exp": 10}
    for k, w in weights.items():
        assert float(terms[k].detach()) == pytest.approx(w * float(raw[k].detach()), rel=1e-6)
    assert float(terms["total"].detach()) == pytest.approx(sum(w * float(raw[k].detach()) for k, w in weights.items()), rel=1e-6)
