"""toolkit compare: paired differences, shares and their intervals, pooled over reports."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import bootstrap

from tests.toolkit.evaluation.helpers import BASE, OURS, REF, fake_report, make_root, write_run
from toolkit.cli import main
from toolkit.core.errors import ToolkitError
from toolkit.evaluation.compare import POOLED, compare, mean_interval
from toolkit.evaluation.report import evaluate
from toolkit.core.registry import create_dataset


def test_hand_computed_differences_and_share():
    report = fake_report({"csrt_identity": BASE, "csrt_authors": REF, "csrt_ours": OURS})
    result = compare([("a", report, "a.json")], ["csrt_ours"], reference="csrt_authors")
    (row,) = result["rows"]  # one report: no pooled row
    b, r, c = map(np.array, (BASE, REF, OURS))
    assert row["baseline"] == "csrt_identity"  # the tracker's identity run by default
    assert row["mean"] == pytest.approx(c.mean()) and row["baseline_mean"] == pytest.approx(b.mean())
    assert row["gain"] == pytest.approx(0.058333333333)
    assert row["reference_gain"] == pytest.approx(0.098333333333)
    assert row["minus_reference"] == pytest.approx(-0.04)
    assert row["share_of_reference_gain"] == pytest.approx(0.058333333333 / 0.098333333333)
    assert (row["sequences"], row["sequences_better"], row["sequences_worse"]) == (6, 6, 0)
    assert row["reference_gain_significant"]
    low, high = row["share_ci95"]
    assert low < row["share_of_reference_gain"] < high < 1.0  # ours clearly below the authors' on every sequence
    low, high = row["minus_reference_ci95"]
    assert low < -0.04 < high < 0


def test_interval_is_scipys_paired_bca():
    rng = np.random.default_rng(3)
    diffs = rng.normal(0.05, 0.1, 20)
    expected = bootstrap((diffs,), np.mean, n_resamples=9999, method="BCa", rng=np.random.default_rng(0))
    assert mean_interval(diffs) == [pytest.approx(expected.confidence_interval.low, abs=1e-15),
                                    pytest.approx(expected.confidence_interval.high, abs=1e-15)]
    assert mean_interval(np.full(5, 0.25)) == [0.25, 0.25]  # every sequence moves alike: zero width
    assert mean_interval(np.array([0.1])) is None


def test_share_has_no_interval_when_the_reference_gain_is_not_above_zero():
    noisy_ref = [0.25, 0.58, 0.35, 0.66, 0.18, 0.50]  # gains −0.05 … +0.08
    result = compare([("a", fake_report({"csrt_identity": BASE, "csrt_authors": noisy_ref, "csrt_ours": OURS}),
                       "a.json")], ["csrt_ours"], reference="csrt_authors")
    row = result["rows"][0]
    assert row["reference_gain_ci95"][0] <= 0 and not row["reference_gain_significant"]
    assert row["share_ci95"] is None and row["share_of_reference_gain"] is not None
    losing_ref = [b - 0.01 for b in BASE]
    result = compare([("a", fake_report({"csrt_identity": BASE, "csrt_authors": losing_ref, "csrt_ours": OURS}),
                       "a.json")], ["csrt_ours"], reference="csrt_authors")
    assert result["rows"][0]["share_of_reference_gain"] is None  # no share of a loss


def test_pooled_row_weighs_every_sequence_the_same():
    one = fake_report({"csrt_identity": BASE, "csrt_authors": REF, "csrt_ours": OURS})
    two = fake_report({"csrt_identity": BASE[:3], "csrt_authors": REF[:3], "csrt_ours": [0.2, 0.3, 0.4]},
                      root="/data/v1_seed3")
    result = compare([("seed2", one, "1.json"), ("seed3", two, "2.json")], ["csrt_ours"], reference="csrt_authors",
                     metric="precision_20px")
    pooled = [r for r in result["rows"] if r["reports"] == POOLED]
    assert len(result["rows"]) == 3 and len(pooled) == 1
    c = np.array(OURS + [0.2, 0.3, 0.4]) / 2
    b = np.array(BASE + BASE[:3]) / 2
    assert pooled[0]["sequences"] == 9
    assert pooled[0]["mean"] == pytest.approx(c.mean()) and pooled[0]["gain"] == pytest.approx((c - b).mean())


def test_mean_matches_the_reports_overall_score(tmp_path):
    rng = np.random.default_rng(1)
    gts = {f"s{i}": np.c_[rng.uniform(50, 400, (25, 2)), rng.uniform(10, 60, (25, 2))] for i in range(4)}
    root = make_root(tmp_path, gts)
    runs = tmp_path / "runs"
    write_run(runs, "csrt_identity", {k: v + rng.normal(0, 8, v.shape) for k, v in gts.items()})
    write_run(runs, "csrt_zerodce", {k: v + rng.normal(0, 3, v.shape) for k, v in gts.items()})
    report = evaluate(create_dataset("uavdark135", root=root), runs)
    for metric in ("success_auc", "precision_20px", "norm_precision_0.20"):
        row = compare([("x", report, "r.json")], ["csrt_zerodce"], metric=metric)["rows"][0]
        assert row["mean"] == pytest.approx(report["runs"]["csrt_zerodce"]["overall"][metric], abs=1e-12)
        assert row["baseline_mean"] == pytest.approx(report["runs"]["csrt_identity"]["overall"][metric], abs=1e-12)


def test_bad_input_is_named():
    report = fake_report({"csrt_identity": BASE, "csrt_ours": OURS})
    with pytest.raises(ToolkitError, match="no run csrt_theirs"):
        compare([("a", report, "a.json")], ["csrt_theirs"])
    with pytest.raises(ToolkitError, match="share a label"):
        compare([("a", report, "a.json"), ("a", report, "b.json")], ["csrt_ours"])
    with pytest.raises(ToolkitError, match="a.json: this report is given twice"):  # under two labels as well
        compare([("a", report, "a.json"), ("b", report, "./a.json")], ["csrt_ours"])
    with pytest.raises(ToolkitError, match="names a run twice"):
        compare([("a", report, "a.json"), ("b", report, "b.json")], ["csrt_ours", "csrt_ours"])
    short = fake_report({"csrt_identity": BASE[:4], "csrt_ours": OURS})
    with pytest.raises(ToolkitError, match="different sequences"):
        compare([("a", short, "a.json")], ["csrt_ours"])
    got10k = {**report, "convention": "got10k"}
    with pytest.raises(ToolkitError, match="different conventions"):
        compare([("a", {**report, "convention": "pysot"}, "a.json"), ("b", got10k, "b.json")], ["csrt_ours"])
    mixed = fake_report({"csrt_identity": BASE, "csrt_authors": REF})
    mixed["runs"].update(fake_report({"nanotrack_ours": OURS, "nanotrack_identity": BASE}, tracker="nanotrack")["runs"])
    with pytest.raises(ToolkitError, match="reference csrt_authors are different trackers"):
        compare([("a", mixed, "a.json")], ["nanotrack_ours"], reference="csrt_authors")
    with pytest.raises(ToolkitError, match="baseline csrt_identity are different trackers"):
        compare([("a", mixed, "a.json")], ["nanotrack_ours"], baseline="csrt_identity")
    no_identity = fake_report({"csrt_lime": BASE, "csrt_ours": OURS})
    with pytest.raises(ToolkitError, match="no identity run of tracker csrt"):
        compare([("a", no_identity, "a.json")], ["csrt_ours"])


def test_cli_pools_labelled_reports_and_writes_atomically(tmp_path, capsys):
    paths = []
    for seed, values in ((2, OURS), (3, [v + 0.01 for v in OURS])):
        path = tmp_path / f"report{seed}.json"
        path.write_text(json.dumps(fake_report({"csrt_identity": BASE, "csrt_authors": REF, "csrt_ours": values},
                                               root=f"/data/v1_seed{seed}")))
        paths.append(path)
    out = tmp_path / "cmp"
    assert main(["compare", str(paths[0]), f"s3={paths[1]}", "--runs", "csrt_ours", "--reference", "csrt_authors",
                 "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "synthdark:v1_seed2" in text and "| s3 |" in text and f"| {POOLED} |" in text
    saved = json.loads((out / "compare.json").read_text())
    assert [r["reports"] for r in saved["rows"]] == ["synthdark:v1_seed2", "s3", POOLED]
    assert (out / "compare.md").read_text().count("\n| ") == 4  # header + 3 rows
    assert "share_ci95_low" in (out / "compare.csv").read_text().splitlines()[0]
    assert (out / "compare.png").read_bytes()[:4] == b"\x89PNG" and (out / "compare.pdf").stat().st_size > 0
    assert not list(out.glob("*.tmp*"))

    odd = tmp_path / "lr=1e-4.json"  # an "=" in a file name is not a label
    odd.write_text(paths[0].read_text())
    assert main(["compare", str(odd), "--runs", "csrt_ours"]) == 0
    assert "synthdark:v1_seed2" in capsys.readouterr().out

    broken = tmp_path / "broken.json"
    broken.write_text('{"runs": {\n  oops}')
    assert main(["compare", str(broken), "--runs", "csrt_ours"]) == 2
    err = capsys.readouterr().err
    assert f"{broken}:2: invalid JSON" in err


STORED = Path(__file__).resolve().parents[3] / "results" / "darklighter_acceptance"


@pytest.mark.parametrize("tracker", ["csrt", "nanotrack"])
def test_stored_acceptance_comparison_is_reproduced(tracker):
    """results/darklighter_acceptance holds the README's pooled comparison with the scores it came
    from; recomputing it from those scores must give every number again (statistics unchanged)."""
    stored = json.loads((STORED / tracker / "compare.json").read_text())
    rows = [r for r in stored["rows"] if r["reports"] != POOLED]
    labels = list(dict.fromkeys(r["reports"] for r in rows))
    runs = list(dict.fromkeys(r["run"] for r in rows))
    reports = []
    for label in labels:
        report = {"runs": {}}
        for row in (r for r in rows if r["reports"] == label):
            for role, name in (("baseline", row["baseline"]), ("reference", row["reference"]), ("run", row["run"])):
                report["runs"][name] = {"tracker": tracker, "enhancer": None,
                                        "per_sequence": {s: {stored["metric"]: v[role]}
                                                         for s, v in row["per_sequence"].items()}}
        reports.append((label, report, Path(label)))
    again = compare(reports, runs, baseline=rows[0]["baseline"], reference=stored["reference"],
                    metric=stored["metric"])
    assert len(again["rows"]) == len(stored["rows"]) and len(rows) == len(labels) * len(runs)

    def close(a, b):
        if isinstance(a, dict):
            return a.keys() == b.keys() and all(close(a[k], b[k]) for k in a)
        if isinstance(a, list):
            return len(a) == len(b) and all(close(x, y) for x, y in zip(a, b))
        if isinstance(a, float) and isinstance(b, float):
            return a == pytest.approx(b, abs=1e-12)
        return a == b

    for new, old in zip(again["rows"], stored["rows"]):
        assert close(new, old), (new["reports"], new["run"])
