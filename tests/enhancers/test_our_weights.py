"""Our committed DarkLighter and Zero-DCE weights: small, described by their model card, loadable
strictly, and they light a real night crop; the default stays the authors' (see the README)."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

from enhancers.darklighter.enhancer import DarkLighter
from enhancers.zerodce.enhancer import ZeroDCE
from tests.conftest import shared_path
from toolkit.core.registry import ENHANCERS

REPO = Path(__file__).resolve().parents[2]
OURS = {"darklighter": (DarkLighter, REPO / "enhancers/darklighter/weights/darklighter_synthdark_s350.pth"),
        "zerodce": (ZeroDCE, REPO / "enhancers/zerodce/weights/zerodce_synthdark_s350.pth")}


@pytest.mark.parametrize("name", OURS)
def test_our_weights_match_their_card_and_light_a_night_crop(name):
    cls, weights = OURS[name]
    assert weights.stat().st_size < 1 << 20
    card = json.loads(weights.with_suffix(".json").read_text())
    assert card["model"] == name and card["weights"] == weights.name and card["steps"] == 350
    assert card["weights_sha256"] == hashlib.sha256(weights.read_bytes()).hexdigest()
    assert "--synthesize-exposures" in card["command"] and card["data"]["images"] == 302
    enhancer = cls(weights=str(weights))  # strict load
    night = np.load(shared_path("reference", name, "golden.npz"))["case0_input_bgr"]  # real UAVDark135 crop
    lit = enhancer(night)
    assert 3 * night.mean() < lit.mean() < 200
    default = ENHANCERS.default_file(name)
    assert default is None or "official" in Path(default).name
