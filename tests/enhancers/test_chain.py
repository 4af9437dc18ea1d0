"""Enhancer chains (``a+b``): one enhancer everywhere a name is accepted, stages applied in order, the
parameters routed to the stages that take them, and each stage's time in ``<seq>_time.txt``."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from toolkit.cli import main
from toolkit.core.errors import ToolkitError
from toolkit.core.io import read_boxes
from toolkit.core.registry import ENHANCERS, create_enhancer


@pytest.fixture(scope="module")
def night_crop():
    rng = np.random.default_rng(7)
    return (rng.random((64, 80, 3)) * 40).astype(np.uint8)


def test_a_chain_applies_its_stages_in_order(night_crop):
    chain = create_enhancer("lime+nlmeans", h=5.0)
    lime, denoise = create_enhancer("lime"), create_enhancer("nlmeans", h=5.0)
    assert np.array_equal(chain(night_crop), denoise(lime(night_crop)))
    assert not np.array_equal(chain(night_crop), lime(denoise(night_crop)))  # the order matters
    assert chain.name == "lime+nlmeans" and [s.name for s in chain.stages] == ["lime", "nlmeans"]
    seconds = chain.take_stage_seconds()
    assert len(seconds) == 2 and all(s > 0 for s in seconds) and chain.take_stage_seconds() == [0.0, 0.0]


def test_nlmeans_is_opencvs_non_local_means(night_crop):
    expected = cv2.fastNlMeansDenoisingColored(night_crop, None, 3.0, 3.0, 7, 21)
    assert np.array_equal(create_enhancer("nlmeans")(night_crop), expected)


def test_a_chain_is_a_name_like_any_other():
    assert "lime+nlmeans" in ENHANCERS and "lime+nosuch" not in ENHANCERS
    entry = ENHANCERS.get("zerodce.authors+nlmeans")
    assert entry.availability()[0] == ENHANCERS.get("zerodce").availability()[0]


@pytest.mark.parametrize("name, params, message", [
    ("lime+nosuch", {}, "unknown enhancer 'nosuch'"),
    ("lime++nlmeans", {}, "empty stage"),
    ("zerodce+darklighter", {"weights": "x.pth"}, "weights would go to zerodce, darklighter"),
    ("lime+nlmeans", {"nosuch": 1}, "enhancer lime[+]nlmeans has no parameter 'nosuch' [(]it takes: "),
    ("lime+nlmeans", {"template_window": 4}, "odd integer"),
    ("lime+nlmeans", {"alpha": -1.0}, "enhancer lime: parameter alpha=-1.0"),  # a stage's own bounds
])
def test_bad_chains_are_one_line_errors(name, params, message):
    with pytest.raises(ToolkitError, match=message):
        create_enhancer(name, **params)
    if "odd integer" not in message:  # checked before anything is built or written (NLMeans checks its windows itself)
        with pytest.raises(ToolkitError, match=message):
            ENHANCERS.check_arguments(name, **params)


def test_a_chain_run_books_each_stage_and_scores_like_one_enhancer(tmp_path, capsys):
    results = tmp_path / "runs"
    assert main(["run", "--dataset", "rendered", "--sequences", "render01", "--tracker", "kcf", "--mode", "frame",
                 "--enhancer", "identity+nlmeans", "--enhancer-param", "h=4", "--enhancer-param", "search_window=7",
                 "--results", str(results),
                 "--no-progress"]) == 0
    folder = results / "rendered" / "kcf_identity+nlmeans"
    meta = json.loads((folder / "run.json").read_text())
    assert meta["enhancer"] == "identity+nlmeans" and meta["enhancer_params"] == {"h": 4, "search_window": 7}
    times = read_boxes(folder / "render01_time.txt", columns=4)  # enhancer, tracker, then each stage
    assert np.allclose(times[:, 2] + times[:, 3], times[:, 0], rtol=0.2, atol=2e-4)
    assert (times[1:, 3] > times[1:, 2]).all()  # non-local means costs more than the identity
    assert main(["eval", "--dataset", "rendered", "--sequences", "render01", "--results", str(results / "rendered"),
                 "--out", str(tmp_path / "eval")]) == 0
    report = json.loads((tmp_path / "eval" / "report.json").read_text())
    run = report["runs"]["kcf_identity+nlmeans"]
    assert run["enhancer"] == "identity+nlmeans"
    assert set(run["overall"]["stage_ms"]) == {"identity", "nlmeans"}
