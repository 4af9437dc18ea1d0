"""Every number of pysot's own evaluation of the reference fixture, reproduced within 1e-12."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tests.conftest import shared_path
from toolkit.evaluation.report import evaluate
from toolkit.core.registry import create_dataset


@pytest.fixture(scope="module")
def fixture_and_report():
    root = shared_path("reference", "eval_pysot")
    expected = json.loads((root / "expected_pysot.json").read_text())
    report = evaluate(create_dataset("uavdark135", root=root), root / "results")
    return expected, report


def close(a, b) -> bool:
    return np.allclose(np.asarray(a, float), np.asarray(b, float), rtol=0, atol=1e-12)


def test_per_sequence_values(fixture_and_report):
    expected, report = fixture_and_report
    checked = 0
    for run, sequences in expected["per_sequence"].items():
        for seq, e in sequences.items():
            got = report["runs"][run]["per_sequence"][seq]
            for ours, theirs in (("success_curve", "success_curve"), ("precision_curve", "precision_curve"),
                                 ("norm_precision_curve", "norm_precision_curve"), ("success_auc", "success_auc"),
                                 ("precision_20px", "precision"), ("norm_precision_0.20", "norm_precision")):
                assert close(got[ours], e[theirs]), (run, seq, ours)
                checked += 1
            assert close(np.mean(got["precision_curve"]), e["video_level_precision_as_printed"])
    assert checked == 5 * 17 * 6


def test_overall_and_attribute_groups(fixture_and_report):
    expected, report = fixture_and_report
    assert report["attributes_derived"] is False
    for run, groups in expected["overall"].items():
        for group, e in groups.items():
            got = report["runs"][run]["overall"] if group == "ALL" else report["runs"][run]["attributes"][group]
            if group != "ALL":
                assert got["sequences"] == e["n_sequences"]
            assert close(got["success_auc"], e["success_auc"]), (run, group)
            assert close(got["precision_20px"], e["precision"]), (run, group)
            assert close(got["norm_precision_0.20"], e["norm_precision"]), (run, group)
            for key in ("success_curve", "precision_curve", "norm_precision_curve"):
                assert close(got[key], e[key]), (run, group, key)
    assert set(report["runs"]["run_a"]["attributes"]) == set(expected["overall"]["run_a"]) - {"ALL"}


def test_bit_identical_overall(fixture_and_report):
    """Not only within 1e-12: the same bits, because the same summation order is used."""
    expected, report = fixture_and_report
    for run, groups in expected["overall"].items():
        assert report["runs"][run]["overall"]["success_auc"] == groups["ALL"]["success_auc"]
        assert report["runs"][run]["overall"]["precision_20px"] == groups["ALL"]["precision"]
