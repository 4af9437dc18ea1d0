"""Regression: ``toolkit demo --quick`` reproduces the committed ``results/synthdark/quick/report.json``.

The comparison is ``toolkit eval --check --no-curves`` with an absolute tolerance of 0.05 on every
score (overall, per attribute, per sequence) and gap fraction, 5 points on percentages. On one machine the demo is bit-for-bit repeatable; across CPUs the learned
enhancers' convolutions may round differently (other SIMD paths), which can flip a few uint8 pixels of
an enhanced frame and nudge a tracker on a short sequence; 0.05 absorbs that, while an enhancer that
really changed moves its runs by far more (the second test).
"""

from __future__ import annotations

import shutil
from pathlib import Path

import cv2
import pytest

from toolkit.cli import main
from toolkit.demo import QUICK_SEQUENCES, demo
from toolkit.core.registry import create_dataset
from toolkit.run import RunSpec, run

REPO = Path(__file__).resolve().parents[2]
EXPECTED = REPO / "results" / "synthdark" / "quick" / "report.json"
TOLERANCE = 0.05


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    root = tmp_path_factory.mktemp("demo")
    report = demo(results=root / "runs", out=root / "out", quick=True, workers=2, progress=False)
    return root, report


def check(runs: Path, day_report: Path, out: Path) -> int:
    return main(["eval", "--dataset", "synthdark", "--sequences", ",".join(QUICK_SEQUENCES),
                 "--results", str(runs), "--day-report", str(day_report), "--out", str(out),
                 "--check", str(EXPECTED), "--tol", str(TOLERANCE), "--no-curves"])


def test_quick_demo_matches_the_stored_report(quick):
    root, report = quick
    assert EXPECTED.is_file()
    for name, entry in report["runs"].items():
        assert "gap_recovered" in entry, name
    assert "gap_recovered_success" in (root / "out" / "gains.md").read_text().splitlines()[0]
    assert (root / "out" / "plots" / "success_ALL.png").is_file()
    assert check(root / "runs" / "synthdark", root / "out" / "day" / "report.json", root / "check") == 0


def test_check_fails_for_an_altered_enhancer(quick, tmp_path, monkeypatch, capsys):
    from enhancers.darklighter import DarkLighter

    root, _ = quick
    runs = tmp_path / "runs"
    shutil.copytree(root / "runs", runs)
    shutil.rmtree(runs / "synthdark" / "csrt_darklighter")
    # a "DarkLighter" that only brightens: what a broken model or a wrong checkpoint looks like
    monkeypatch.setattr(DarkLighter, "enhance", lambda self, bgr: cv2.convertScaleAbs(bgr, alpha=4.0))
    night = create_dataset("synthdark").select(list(QUICK_SEQUENCES))
    run(night, [RunSpec("csrt", "darklighter", mode="frame")], runs, workers=1, progress=False)
    capsys.readouterr()
    assert check(runs / "synthdark", root / "out" / "day" / "report.json", tmp_path / "check") == 1
    out = capsys.readouterr().out
    assert "check FAILED" in out and "/runs/csrt_darklighter/" in out
    assert "/runs/csrt_identity/" not in out
