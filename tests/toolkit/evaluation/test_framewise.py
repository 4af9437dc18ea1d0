"""Frame-wise attributes: scores over selected frames (pysot's arithmetic on those frames), both
weightings, the gains' intervals, and `toolkit eval --by light` / `--frame-tags` / `compare --by light`."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tests.toolkit.evaluation.helpers import make_root, write_run
from datasets.light import dataset_levels
from toolkit.cli import main
from toolkit.core.errors import ToolkitError
from toolkit.core.registry import create_dataset
from toolkit.evaluation.compare import mean_interval
from toolkit.evaluation.conventions import get_convention
from toolkit.evaluation.framewise import light_selections, parse_bins
from toolkit.evaluation.report import evaluate

FRAMES = 24


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    """Three sequences; csrt_lime is exact on the first half of each and lost on the second,
    csrt_identity is a little off everywhere; s1 has NaN ground truth in frames 3 and 20."""
    tmp = tmp_path_factory.mktemp("framewise")
    rng = np.random.default_rng(0)
    gts = {f"s{i}": np.c_[rng.uniform(50, 300, (FRAMES, 2)), rng.uniform(20, 60, (FRAMES, 2))] for i in range(3)}
    gts["s1"][[3, 20]] = np.nan
    root = make_root(tmp, gts)
    runs = tmp / "runs"
    half = np.arange(FRAMES) < FRAMES // 2
    lime = {k: np.where(half[:, None], np.nan_to_num(v, nan=1.0), v + 500) for k, v in gts.items()}
    write_run(runs, "csrt_identity", {k: np.nan_to_num(v, nan=1.0) + rng.normal(0, 4, v.shape) for k, v in gts.items()})
    write_run(runs, "csrt_lime", lime)
    selections = {"first": {k: half.copy() for k in gts}, "second": {k: ~half for k in gts},
                  "all": {k: np.ones(FRAMES, bool) for k in gts}, "none": {k: np.zeros(FRAMES, bool) for k in gts}}
    return root, runs, gts, selections


def test_every_frame_selected_gives_the_overall_numbers(small):
    root, runs, _, selections = small
    for convention in ("pysot", "got10k"):
        report = evaluate(create_dataset("uavdark135", root=root), runs, convention=convention,
                          frame_selections=selections)
        for run in report["runs"].values():
            everything = run["frame_attributes"]["all"]
            for key in ("success_auc", "precision_20px", "norm_precision_0.20", "success_curve"):
                assert everything[key] == run["overall"][key], (convention, key)
            assert everything["sequences"] == 3
            for seq, scores in everything["per_sequence"].items():
                assert scores["success_auc"] == run["per_sequence"][seq]["success_auc"]
        # got10k drops the NaN ground-truth rows: the selection follows the frames it kept
        assert report["runs"]["csrt_lime"]["frame_attributes"]["all"]["frames"] == (
            3 * FRAMES - (2 if convention == "got10k" else 0))


def test_scores_are_those_of_the_selected_frames(small):
    root, runs, gts, selections = small
    report = evaluate(create_dataset("uavdark135", root=root), runs, frame_selections=selections)
    lime = report["runs"]["csrt_lime"]["frame_attributes"]
    # exact boxes: IoU 1 beats 20 of pysot's 21 thresholds (not 1.0 itself); s1's NaN frame 3 never does
    assert lime["first"]["per_sequence"]["s0"]["success_auc"] == pytest.approx(20 / 21)
    assert lime["first"]["per_sequence"]["s1"]["success_auc"] == pytest.approx(20 / 21 * 11 / 12)
    assert lime["first"]["success_auc"] == pytest.approx(20 / 21 * (2 + 11 / 12) / 3)
    assert lime["first"]["pooled"]["success_auc"] == pytest.approx(20 / 21 * 35 / 36)
    assert lime["second"]["success_auc"] == 0 and lime["second"]["frames"] == 36
    # the weightings differ when the sequences hold different numbers of selected frames
    uneven = {"uneven": {"s0": np.arange(FRAMES) < 2, "s1": np.arange(FRAMES) >= 12, "s2": np.arange(FRAMES) >= 12}}
    entry = evaluate(create_dataset("uavdark135", root=root), runs, frame_selections=uneven)["runs"]["csrt_lime"]
    e = entry["frame_attributes"]["uneven"]
    assert e["success_auc"] == pytest.approx(20 / 21 / 3) and e["pooled"]["success_auc"] == pytest.approx(20 / 21 * 2 / 26)
    empty = report["runs"]["csrt_lime"]["frame_attributes"]["none"]
    assert (empty["frames"], empty["success_auc"], empty["pooled"]["success_auc"]) == (0, None, None)
    # the kernels on the selected rows themselves
    conv = get_convention("pysot")
    gt = gts["s2"][12:]
    s, _, _ = conv.curves(np.ascontiguousarray(gt), np.ascontiguousarray(gt + 3.0), 12.0)
    assert s.shape == (21,)


def test_gains_per_selection_have_paired_intervals(small):
    root, runs, _, selections = small
    report = evaluate(create_dataset("uavdark135", root=root), runs, frame_selections=selections)
    rows = {(g["subset"], g["weighting"]): g for g in report["frame_gains"]}
    assert {g["run"] for g in report["frame_gains"]} == {"csrt_lime"}
    first = rows[("first", "sequences")]
    cur, base = (report["runs"][r]["frame_attributes"]["first"] for r in ("csrt_lime", "csrt_identity"))
    diffs = np.array([cur["per_sequence"][s]["success_auc"] - base["per_sequence"][s]["success_auc"]
                      for s in ("s0", "s1", "s2")])
    assert first["success_gain"] == pytest.approx(diffs.mean()) and first["success_gain_ci95"] == mean_interval(diffs)
    pooled = rows[("first", "frames")]
    assert pooled["success_gain"] == pytest.approx(cur["pooled"]["success_auc"] - base["pooled"]["success_auc"])
    low, high = pooled["success_gain_ci95"]
    assert low <= pooled["success_gain"] <= high and low > 0
    assert rows[("second", "frames")]["success_gain"] < 0
    assert rows[("none", "frames")]["success_gain"] is None
    # nothing asked for: the report is what it was, key for key
    plain = evaluate(create_dataset("uavdark135", root=root), runs)
    assert "frame_gains" not in plain and "frame_attributes" not in plain["runs"]["csrt_lime"]
    with_frames = {k: v for k, v in report.items() if k not in ("frame_gains", "frame_attribute_frames")}
    for run in with_frames["runs"].values():
        run.pop("frame_attributes")
    assert json.dumps(with_frames, sort_keys=True) == json.dumps(plain, sort_keys=True)


def test_bins(small):
    assert parse_bins("0, 8,16,256") == [0, 8, 16, 256]
    for bad in ("8", "0,8,8", "16,8", "0,x", "-1,4", "0,inf"):
        with pytest.raises(ToolkitError, match="--light-bins"):
            parse_bins(bad)
    bins = light_selections({"a": np.array([0.0, 3.9, 4.0, np.nan, 300.0])}, [0, 4, 256])
    assert list(bins) == ["light 0-4", "light 4-256"]
    assert bins["light 0-4"]["a"].tolist() == [True, True, False, False, False]
    assert bins["light 4-256"]["a"].tolist() == [False, False, True, False, False]


def test_eval_by_light_frame_tags_and_compare(tmp_path, capsys):
    dataset = create_dataset("rendered", sequences=2, frames=20, night=True, seed=3)
    rng = np.random.default_rng(1)
    runs = tmp_path / "runs"
    write_run(runs, "csrt_identity", {s.name: s.ground_truth + rng.normal(0, 6, (20, 4)) for s in dataset})
    write_run(runs, "csrt_lime", {s.name: s.ground_truth + rng.normal(0, 2, (20, 4)) for s in dataset})
    tags = tmp_path / "tags"
    (tags / "render01").mkdir(parents=True)
    (tags / "render01" / "occlusion.tag").write_text("1\n" * 5 + "0\n" * 15)
    levels = np.concatenate(list(dataset_levels(dataset.sequences).values()))
    edge = f"{np.median(levels):.6f}"  # both bins hold frames
    common = ["eval", "--dataset", "rendered", "--root", str(dataset.root), "--results", str(runs)]
    assert main(common + ["--by", "light", "--light-bins", f"0,{edge},256", "--frame-tags", str(tags),
                          "--out", str(tmp_path / "out")]) == 0
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    low, high = (f"light 0-{float(edge):g}", f"light {float(edge):g}-256")
    assert report["by_light"]["bins"] == [0, float(edge), 256] and report["by_light"]["measure"] == "box"
    assert report["by_light"]["subsets"] == [low, high]
    frames = report["frame_attribute_frames"]
    assert frames[low] == int(np.sum(levels < float(edge))) and frames[low] + frames[high] == 40
    assert min(frames[low], frames[high]) >= 15 and frames["occlusion"] == 5
    assert (tmp_path / "out" / "by_light_gains.md").is_file()
    printed = capsys.readouterr().out.splitlines()  # the compact terminal table: run and bin, weighting
    assert any(line.startswith(f"csrt_lime {low}") and line.split()[3] == "frames" for line in printed)
    (tags / "render02").mkdir()
    (tags / "render02" / "occlusion.tag").write_text("1\n2\n")
    assert main(common + ["--frame-tags", str(tags), "--out", str(tmp_path / "bad")]) == 2
    assert "occlusion.tag:2: expected 0 or 1" in capsys.readouterr().err
    assert main(["compare", str(tmp_path / "out" / "report.json"), "--runs", "csrt_lime", "--by", "light",
                 "--out", str(tmp_path / "cmp")]) == 0
    result = json.loads((tmp_path / "cmp" / "compare.json").read_text())
    rows = {(r["subset"], r["weighting"]): r for r in result["by_light"]}
    for weighting in ("sequences", "frames"):
        g = next(g for g in report["frame_gains"] if g["subset"] == low and g["weighting"] == weighting)
        assert rows[(low, weighting)]["gain"] == pytest.approx(g["success_gain"])
        assert rows[(low, weighting)]["gain_ci95"] == pytest.approx(g["success_gain_ci95"])
    plain = tmp_path / "plain"
    assert main(common + ["--out", str(plain)]) == 0
    assert main(["compare", str(plain / "report.json"), "--runs", "csrt_lime", "--by", "light"]) == 2
    assert "needs reports of `toolkit eval --by light`" in capsys.readouterr().err
