"""``toolkit enhance`` reproduces the authors' DarkLighter and Zero-DCE at any image size by default,
and ``--map-size`` chooses the bounded tracking path where it applies.

The reference is the authors' module run on the whole image: the network's output clamped to [0, 1]
and saved as ``torchvision.utils.save_image`` does (×255, +0.5, truncated).
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest
import torch

from enhancers.darklighter.model import MENet
from enhancers.learned import to_network_input
from toolkit.core.weights import load_weights
from enhancers.zerodce.enhancer import DCENet
from tests.conftest import shared_path
from toolkit.cli import main

MODELS = {"darklighter": (MENet, ("darklighter", "official_Epoch193.pth"), 0),
          "zerodce": (DCENet, ("zerodce", "official_Epoch99.pth"), 1)}  # index of the final image in forward()


def authors_output(name: str, bgr: np.ndarray) -> np.ndarray:
    model_class, weights, index = MODELS[name]
    model = model_class().eval()
    load_weights(model, shared_path("reference", *weights))
    with torch.inference_mode():
        out = model(to_network_input(bgr))[index][0]
    rgb = (out.clamp(0, 1) * 255 + 0.5).clamp(0, 255).to(torch.uint8).permute(1, 2, 0).numpy()
    return np.ascontiguousarray(rgb[..., ::-1])


@pytest.fixture(scope="module")
def night_images(tmp_path_factory) -> dict:
    """Odd sizes above and below the 320 px tracking bound, cut from real UAVDark135 night frames, and
    a whole frame halved to 960×540 (a quarter of 1080p's time; no path of the command depends on
    the size beyond the bound); written losslessly so the command reads the same pixels."""
    folder = tmp_path_factory.mktemp("night")
    frames = shared_path("data", "uavdark135_person11")
    big = cv2.imread(str(frames / "00001.jpg"))
    other = cv2.imread(str(frames / "00235.jpg"))
    images = {"181x333": big[400:581, 700:1033], "300x211": other[500:800, 900:1111],
              "97x131": big[600:697, 1000:1131],
              "540x960": cv2.resize(big, (960, 540), interpolation=cv2.INTER_AREA)}
    for stem, image in images.items():
        cv2.imwrite(str(folder / f"{stem}.png"), image)
    return {"folder": folder, "images": images}


@pytest.mark.parametrize("name", sorted(MODELS))
def test_enhance_matches_the_authors_at_every_size(name, night_images, tmp_path):
    _, weights, _ = MODELS[name]
    out = tmp_path / "out"
    assert main(["enhance", "--enhancer", name, "--enhancer-weights", str(shared_path("reference", *weights)),
                 "--out", str(out), str(night_images["folder"])]) == 0
    for stem, image in night_images["images"].items():
        written = cv2.imread(str(out / f"{stem}.png"))
        difference = np.abs(written.astype(int) - authors_output(name, image).astype(int))
        assert difference.max() <= 1, (stem, int(difference.max()), float((difference > 0).mean()))


@pytest.mark.parametrize("name", sorted(MODELS))
def test_map_size_bounds_the_maps_when_asked(name, night_images, tmp_path):
    """--map-size 160 is the tracking path: on a 181×333 crop it differs from the authors' output
    (that is the cost it trades for speed), and --map-size 0 is the default's full resolution."""
    _, weights, _ = MODELS[name]
    image = night_images["images"]["181x333"]
    source = tmp_path / "in"
    source.mkdir()
    cv2.imwrite(str(source / "crop.png"), image)
    expected = authors_output(name, image).astype(int)
    for size, far in (("160", True), ("0", False)):
        out = tmp_path / f"out{size}"
        assert main(["enhance", "--enhancer", name, "--enhancer-weights", str(shared_path("reference", *weights)),
                     "--map-size", size, "--out", str(out), str(source)]) == 0
        difference = np.abs(cv2.imread(str(out / "crop.png")).astype(int) - expected).max()
        assert (difference > 1) == far, (size, difference)


def test_map_size_where_it_does_not_apply(tmp_path, capsys):
    image = shared_path("data", "lime_lowlight", "1.png")
    assert main(["enhance", "--enhancer", "identity", "--map-size", "160", "--out", str(tmp_path / "o"),
                 str(image)]) == 2
    assert "identity estimates no maps: --map-size does not apply" in capsys.readouterr().err
    assert main(["enhance", "--enhancer", "identity", "--out", str(tmp_path / "o"), str(image)]) == 0  # default
    with pytest.raises(SystemExit):
        main(["enhance", "--enhancer", "darklighter", "--map-size", "-3", "--out", str(tmp_path), str(image)])


def test_run_and_track_pass_map_size_to_the_enhancer():
    from toolkit.cli import build_parser
    from toolkit.commands.flags import specs_from_args

    def specs(*map_size: str):
        args = build_parser().parse_args(["run", "--tracker", "csrt", "--enhancer", "darklighter,identity",
                                          "--mode", "frame", *map_size])
        return {s.enhancer.name: s.enhancer.params for s in specs_from_args(args)}

    assert specs() == {"darklighter": {}, "identity": {}}  # the enhancer's tracking default (320 px)
    assert specs("--map-size", "0") == {"darklighter": {"map_size": None}, "identity": {}}  # those with maps
    assert specs("--map-size", "200")["darklighter"] == {"map_size": 200}
