"""Regression: ``toolkit demo --quick`` reproduces the committed ``results/synthdark/quick/report.json``.

The suite runs the quick demo with DarkLighter (and the identity baseline) on all its trackers and
checks those runs, their gains and gaps, against the committed report. The demo's other enhancers
take no pipeline path that DarkLighter does not take, and each adds time (Zero-DCE a third of the
demo's, LIME a fifth and the wait for its numba compile): their numbers are pinned by their goldens
(``tests/enhancers``) and ``test_enhance_full_resolution``, LIME's runs through the runner by the Ray
test's local-equals-Ray run on real frames.

The comparison is ``toolkit eval --check --no-curves`` with the demo's own tolerance
(:data:`toolkit.apps.demo.CHECK_TOLERANCE`, absolute on every score and gap fraction, ×100 on
percentages), the one ``toolkit demo`` checks itself with; an enhancer that really changed moves its
runs by far more (the second test).
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import cv2
import pytest

from toolkit.cli import main
from toolkit.apps.demo import CHECK_TOLERANCE, QUICK_SEQUENCES, check_against_stored, demo
from toolkit.core.registry import create_dataset
from toolkit.run import RunSpec, run

REPO = Path(__file__).resolve().parents[3]
EXPECTED = REPO / "results" / "synthdark" / "quick" / "report.json"
ENHANCERS = ["darklighter"]


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    root = tmp_path_factory.mktemp("demo")
    report = demo(results=root / "runs", out=root / "out", quick=True, workers=2, progress=False,
                  enhancers=ENHANCERS)
    expected = json.loads(EXPECTED.read_text())
    kept = set(report["runs"])
    assert kept and kept < set(expected["runs"])
    expected["runs"] = {name: entry for name, entry in expected["runs"].items() if name in kept}
    expected["gains"] = [row for row in expected["gains"] if row["run"] in kept]
    (root / "expected.json").write_text(json.dumps(expected))
    return root, report


def check(root: Path, runs: Path, day_report: Path, out: Path) -> int:
    return main(["eval", "--dataset", "synthdark", "--sequences", ",".join(QUICK_SEQUENCES),
                 "--results", str(runs), "--day-report", str(day_report), "--out", str(out),
                 "--check", str(root / "expected.json"), "--tol", str(CHECK_TOLERANCE), "--no-curves"])


def test_quick_demo_matches_the_stored_report(quick):
    root, report = quick
    assert sorted({run["enhancer"] for run in report["runs"].values()}) == ["darklighter", "identity"]
    assert sorted({run["tracker"] for run in report["runs"].values()}) == ["csrt", "kcf", "nanotrack"]
    for name, entry in report["runs"].items():
        assert "gap_recovered" in entry, name
    assert "gap_recovered_success" in (root / "out" / "gains.md").read_text().splitlines()[0]
    assert (root / "out" / "plots" / "success_ALL.png").is_file()
    assert check(root, root / "runs" / "synthdark", root / "out" / "day" / "report.json", root / "check") == 0


def test_synthdark_night_is_harder_than_its_day_twins(quick):
    """The benchmark's point: CSRT alone loses over 0.1 success AUC from the day twins to the night."""
    root, report = quick
    day = json.loads((root / "out" / "day" / "report.json").read_text())
    night_auc = report["runs"]["csrt_identity"]["overall"]["success_auc"]
    assert night_auc < day["runs"]["csrt_identity"]["overall"]["success_auc"] - 0.1


def test_check_fails_for_an_altered_enhancer(quick, tmp_path, monkeypatch, capsys):
    from enhancers.darklighter.enhancer import DarkLighter

    root, _ = quick
    runs = tmp_path / "runs"
    shutil.copytree(root / "runs", runs)
    shutil.rmtree(runs / "synthdark" / "csrt_darklighter")
    # a "DarkLighter" that only brightens: what a broken model or a wrong checkpoint looks like
    monkeypatch.setattr(DarkLighter, "enhance", lambda self, bgr: cv2.convertScaleAbs(bgr, alpha=4.0))
    night = create_dataset("synthdark").select(list(QUICK_SEQUENCES))
    run(night, [RunSpec("csrt", "darklighter", mode="frame")], runs, workers=1, progress=False)
    capsys.readouterr()
    assert check(root, runs / "synthdark", root / "out" / "day" / "report.json", tmp_path / "check") == 1
    out = capsys.readouterr().out
    assert "check FAILED" in out and "/runs/csrt_darklighter/" in out
    assert "/runs/csrt_identity/" not in out


def test_the_demo_checks_itself_against_the_stored_report(quick, tmp_path, capsys):
    """What `make demo` prints at its end: the runs it could run, against the committed scores."""
    _, report = quick
    assert check_against_stored(report, EXPECTED) is True
    out = capsys.readouterr().out
    assert "check passed" in out and "not run here: csrt_lime, csrt_zerodce, kcf_lime, kcf_zerodce, nanotrack_lime, nanotrack_zerodce" in out
    assert "every score of 2 run(s) (kcf), the overall scores of 4" in out
    moved = json.loads(EXPECTED.read_text())
    moved["runs"]["kcf_darklighter"]["overall"]["success_auc"] += 2 * CHECK_TOLERANCE
    (tmp_path / "report.json").write_text(json.dumps(moved))
    assert check_against_stored(report, tmp_path / "report.json") is False
    assert "/runs/kcf_darklighter/overall/success_auc" in capsys.readouterr().out
    # a CSRT run's sequence may flip on another CPU: only its overall scores are checked
    flipped = json.loads(EXPECTED.read_text())
    flipped["runs"]["csrt_darklighter"]["per_sequence"]["car09"]["success_auc"] += 0.3
    (tmp_path / "flipped.json").write_text(json.dumps(flipped))
    assert check_against_stored(report, tmp_path / "flipped.json") is True
    flipped["runs"]["csrt_darklighter"]["overall"]["success_auc"] += 2 * CHECK_TOLERANCE
    (tmp_path / "flipped.json").write_text(json.dumps(flipped))
    assert check_against_stored(report, tmp_path / "flipped.json") is False
    assert check_against_stored(report, tmp_path / "absent.json") is None
