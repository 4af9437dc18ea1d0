"""The night camera model and ``toolkit darken``: determinism, the model's physics, and realism
against the real UAVDark135 night frames in ``../shared``."""

from __future__ import annotations

import json

import cv2
import numpy as np

from datasets.camera import SRGB_TO_LINEAR, NightCamera, encode_srgb8, frame_statistics, linear_to_srgb
from toolkit.cli import main
from toolkit.core.registry import create_dataset


def test_srgb_lookup_matches_the_formula():
    linear = np.random.default_rng(0).random(100_000).astype(np.float32) ** 3
    exact = np.clip(np.rint(linear_to_srgb(linear) * 255), 0, 255)
    assert np.abs(encode_srgb8(linear).astype(int) - exact).max() <= 1


def test_noise_follows_the_poissonian_gaussian_model():
    grey = np.full((200, 200, 3), 128, np.uint8)
    quiet = NightCamera(shot_noise=0.0, read_noise=0.0, jpeg_quality=None)
    noisy = NightCamera(shot_noise=4e-4, read_noise=1e-3, jpeg_quality=None)
    rng = np.random.default_rng(0)
    assert quiet.render(grey, rng).reshape(-1, 3).std(axis=0).max() == 0.0
    assert noisy.render(grey, rng).reshape(-1, 3).astype(float).std(axis=0).min() > 1.0
    # shot noise: 4× the light gives more noise in linear units, but a better signal-to-noise ratio
    dim, bright = (SRGB_TO_LINEAR[noisy.render(grey, np.random.default_rng(1), exposure_scale=s)][..., 2].astype(float)
                   for s in (1.0, 4.0))
    assert bright.std() > 1.2 * dim.std()
    assert bright.std() / bright.mean() < 0.8 * dim.std() / dim.mean()


def test_auto_exposure_reaches_its_target_and_colour_is_orange(uav123_mini):
    day = cv2.imread(str(uav123_mini / "data_seq" / "boat5" / "000001.jpg"))
    camera = NightCamera(target_mean=9.0)
    rng = np.random.default_rng(0)
    lamps = camera.lamp_map(day.shape[:2], rng)
    night = camera.render(day, rng, lamps, camera.auto_exposure(day, lamps))
    stats = frame_statistics(night)
    assert abs(stats.mean - 9.0) < 1.5
    blue, green, red = stats.mean_bgr
    assert red > green > blue and stats.red_over_blue > 1.8


def test_darken_is_deterministic_resumable_and_realistic(tmp_path, uav123_mini, real_night):
    out = tmp_path / "night"
    args = ["darken", "--dataset", "uavdark135", "--root", str(uav123_mini), "--out", str(out), "--no-progress",
            "--sequences", "person12_1,S0601"]
    assert main(args) == 0
    night = create_dataset("uavdark135", root=out)
    source = create_dataset("uavdark135", root=uav123_mini)
    assert [s.name for s in night] == ["S0601", "person12_1"]
    for seq in night:
        np.testing.assert_array_equal(seq.ground_truth, source[seq.name].ground_truth)
        assert [p.name for p in seq.frame_paths] == [p.name for p in source[seq.name].frame_paths]
    attributes = json.loads((out / "attributes.json").read_text())
    assert attributes["S0601"] == {"FM": False, "IV": False, "LR": False}
    assert json.loads((out / "darken.json").read_text())["camera"]["jpeg_quality"] == 90

    # realism: brightness and noise inside the range of the real UAVDark135 person11 frames
    real = real_night
    stats = [frame_statistics(cv2.imread(str(p))) for seq in night for p in seq.frame_paths[::4]]
    mean = np.mean([s.mean for s in stats])
    noise = np.mean([s.noise for s in stats])
    assert real["mean_min"] - 1 <= mean <= real["mean_max"] + 1, (mean, real)
    assert 0.6 * real["noise"] <= noise <= 2.0 * real["noise"], (noise, real)
    assert np.mean([s.red_over_blue for s in stats]) > 1.8

    # same seed, same bytes; a removed sequence is re-made identically (resume)
    frame = night["S0601"].frame_paths[7]
    before = frame.read_bytes()
    for path in (out / "data_seq" / "S0601").iterdir():
        path.unlink()
    (out / "data_seq" / "S0601").rmdir()
    assert main(args) == 0
    assert frame.read_bytes() == before
    # another seed gives another night
    assert main(args[:-2] + ["--sequences", "S0601", "--seed", "1", "--out", str(tmp_path / "other")]) == 0
    assert (tmp_path / "other" / "data_seq" / "S0601" / frame.name).read_bytes() != before


def test_darken_with_iv_flags_every_sequence(tmp_path, uav123_mini):
    out = tmp_path / "iv"
    assert main(["darken", "--dataset", "uavdark135", "--root", str(uav123_mini), "--out", str(out), "--iv",
                 "--sequences", "S0601", "--no-progress"]) == 0
    info = json.loads((out / "darken.json").read_text())["sequences"]["S0601"]
    low, high = info["illumination_range"]
    assert high / low >= 2.5
    assert json.loads((out / "attributes.json").read_text())["S0601"]["IV"] is True


def test_darken_refuses_to_overwrite_its_input(uav123_mini, capsys):
    assert main(["darken", "--dataset", "uavdark135", "--root", str(uav123_mini), "--out", str(uav123_mini)]) == 2
    assert "--out must differ" in capsys.readouterr().err
