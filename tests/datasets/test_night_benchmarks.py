"""NT-VOT211 (with its frame-wise attributes, scored by `toolkit eval --frame-attributes`), NAT2021-L
and UAVDark70's LAI flag, each on a fixture built here in the layout the benchmark's own loader reads
(LiuYuML/NT-VOT211's ``nt_vot_211dataset.py`` and ``meta.zip``; vision4robotics/UDAT's ``nat_l.py`` and
``raw_results/UAVDark70_att_LAI``): tiny frames, a handful per sequence."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from tests.toolkit.evaluation.helpers import write_run
from toolkit.cli import main
from toolkit.core.errors import ToolkitError
from toolkit.core.registry import create_dataset

FRAMES = 8
#: the eight attribute folders of meta.zip's NV-VOT211_/; the hand-annotated two name files <seq>_<attribute>.txt
NTVOT_ATTRIBUTES = ("camera_motion", "deformation", "fast_motion", "full_occlusion", "low_discriminative",
                    "motion_blur", "out_of_view", "tiny_target")
SEQUENCES = ("Gujars_outside the window", "xju_avenue_1_1.mp4")  # a space and a dot, as in the real list


def _frames(folder, count, name):
    folder.mkdir(parents=True)
    for k in range(count):
        cv2.imwrite(str(folder / name(k)), np.full((12, 16, 3), 20 * k, np.uint8))


def _ntvot211(root, flags):
    """GT/<seq>.txt (space separated), sequences/<seq>/img_%05d.jpg, NV-VOT211_/<attribute>/<seq>[_<attribute>].txt."""
    rng = np.random.default_rng(0)
    gts = {}
    for seq in SEQUENCES:
        _frames(root / "sequences" / seq, FRAMES, lambda k: f"img_{k + 1:05d}.jpg")
        gts[seq] = np.c_[rng.uniform(40, 200, (FRAMES, 2)), rng.uniform(20, 50, (FRAMES, 2))].round(1)
        (root / "GT").mkdir(exist_ok=True)
        np.savetxt(root / "GT" / f"{seq}.txt", gts[seq], delimiter=" ", fmt="%g")
        for attribute in flags:
            folder = root / "NV-VOT211_" / attribute
            folder.mkdir(parents=True, exist_ok=True)
            name = f"{seq}_{attribute}.txt" if attribute in ("full_occlusion", "out_of_view") else f"{seq}.txt"
            (folder / name).write_bytes(",".join(str(int(v)) for v in flags[attribute][seq]).encode() + b"\r\n")
    return gts


@pytest.fixture(scope="module")
def ntvot(tmp_path_factory):
    root = tmp_path_factory.mktemp("ntvot211") / "NT-VOT211"
    rng = np.random.default_rng(1)
    flags = {a: {s: rng.random(FRAMES) < 0.4 for s in SEQUENCES} for a in NTVOT_ATTRIBUTES}
    flags["out_of_view"] = {s: np.arange(FRAMES) >= FRAMES // 2 for s in SEQUENCES}
    flags["full_occlusion"] = {s: ~flags["out_of_view"][s] for s in SEQUENCES}
    return root, _ntvot211(root, flags), flags


def test_ntvot211_layout_and_frame_attributes(ntvot, tmp_path):
    root, gts, flags = ntvot
    dataset = create_dataset("ntvot211", root=root)
    assert [s.name for s in dataset] == list(SEQUENCES)
    seq = dataset["xju_avenue_1_1.mp4"]
    assert np.array_equal(seq.ground_truth, gts["xju_avenue_1_1.mp4"])
    assert [p.name for p in seq.frame_paths[:1] + seq.frame_paths[-1:]] == ["img_00001.jpg", "img_00008.jpg"]
    assert sorted(seq.frame_attributes) == list(NTVOT_ATTRIBUTES)
    for attribute in NTVOT_ATTRIBUTES:
        assert seq.frame_attributes[attribute].tolist() == flags[attribute][seq.name].tolist()
    # a flag row one frame short, a stray value, and frames without their GT file are one-line errors
    bad = tmp_path / "bad"
    flags = {a: {s: np.zeros(FRAMES, bool) for s in SEQUENCES} for a in NTVOT_ATTRIBUTES}
    _ntvot211(bad, flags)
    row = bad / "NV-VOT211_" / "motion_blur" / "xju_avenue_1_1.mp4.txt"
    row.write_text(",".join("0" * (FRAMES - 1)))
    with pytest.raises(ToolkitError, match=f"7 frame flags for a sequence of {FRAMES} frames"):
        create_dataset("ntvot211", root=bad)
    row.write_text("0,1,2" + ",0" * (FRAMES - 3))
    with pytest.raises(ToolkitError, match=r"xju_avenue_1_1.mp4.txt:1: expected 0 or 1, got '2' \(value 3\)"):
        create_dataset("ntvot211", root=bad)
    (bad / "GT" / "xju_avenue_1_1.mp4.txt").unlink()
    with pytest.raises(ToolkitError, match="has frames in sequences/ but no GT/xju_avenue_1_1.mp4.txt"):
        create_dataset("ntvot211", root=bad)


def test_eval_scores_the_frames_each_attribute_selects(ntvot, tmp_path, capsys):
    """csrt_lime is exact on the out_of_view frames and lost on the others (the full_occlusion ones here):
    its score restricted to out_of_view is perfect where its overall score is not; without the flag the
    report is what it was."""
    # two of the eight attributes keep the bootstrap intervals few (the layout test reads all eight)
    flags = {a: m for a, m in ntvot[2].items() if a in ("full_occlusion", "out_of_view")}
    root = tmp_path / "NT-VOT211"
    gts = _ntvot211(root, flags)
    runs = tmp_path / "runs"
    rng = np.random.default_rng(2)
    lime = {s: np.where(flags["out_of_view"][s][:, None], gt, gt + 300) for s, gt in gts.items()}
    write_run(runs, "csrt_identity", {s: gt + rng.normal(0, 3, gt.shape) for s, gt in gts.items()})
    write_run(runs, "csrt_lime", lime)
    common = ["eval", "--dataset", "ntvot211", "--root", str(root), "--results", str(runs)]
    assert main(common + ["--frame-attributes", "--out", str(tmp_path / "framewise")]) == 0
    report = json.loads((tmp_path / "framewise" / "report.json").read_text())
    assert report["frame_attribute_frames"] == {"full_occlusion": 2 * FRAMES // 2, "out_of_view": 2 * FRAMES // 2}
    lime_scores = report["runs"]["csrt_lime"]
    assert lime_scores["frame_attributes"]["out_of_view"]["precision_20px"] == 1.0
    assert lime_scores["frame_attributes"]["out_of_view"]["pooled"]["precision_20px"] == 1.0
    assert lime_scores["frame_attributes"]["full_occlusion"]["precision_20px"] == 0.0
    assert lime_scores["overall"]["precision_20px"] == pytest.approx(0.5)
    assert (tmp_path / "framewise" / "by_frames_gains.md").is_file()
    printed = capsys.readouterr().out.splitlines()  # the terminal table: run and attribute, weighting
    assert any(line.startswith("csrt_lime out_of_view") and line.split()[2] == "sequences" for line in printed)
    assert main(common + ["--out", str(tmp_path / "plain")]) == 0
    plain = json.loads((tmp_path / "plain" / "report.json").read_text())
    for run in report["runs"].values():
        run.pop("frame_attributes")
    assert json.dumps({k: v for k, v in report.items() if k not in ("frame_gains", "frame_attribute_frames")},
                      sort_keys=True) == json.dumps(plain, sort_keys=True)
    # a dataset without frame-wise attributes: one line, exit 2
    nat = tmp_path / "nat"
    (nat / "anno").mkdir(parents=True)
    for seq, gt in gts.items():
        np.savetxt(nat / "anno" / f"{seq}.txt", gt, delimiter=",", fmt="%g")
    assert main(["eval", "--dataset", "nat2021", "--root", str(nat), "--results", str(runs),
                 "--frame-attributes", "--out", str(tmp_path / "none")]) == 2
    assert "--frame-attributes: dataset nat2021 has no frame-wise attributes" in capsys.readouterr().err


def test_nat2021_l_is_the_nat2021l_folder(tmp_path):
    """UDAT's nat_l.py reads <root>/NAT2021L/data_seq/<seq>/ and <root>/NAT2021L/anno/<seq>.txt."""
    root = tmp_path / "NAT2021L"
    for seq in ("N01001", "N02001"):
        _frames(root / "data_seq" / seq, 5, lambda k: f"{k + 1:06d}.jpg")
        (root / "anno").mkdir(exist_ok=True)
        (root / "anno" / f"{seq}.txt").write_text("584.5,140.5,50,140\n" * 5)
    dataset = create_dataset("nat2021_l", root=root)
    assert dataset.name == "nat2021_l" and [s.name for s in dataset] == ["N01001", "N02001"]
    assert dataset["N02001"].ground_truth[0].tolist() == [584.5, 140.5, 50, 140]
    assert len(dataset["N02001"].frame_paths) == 5
    with pytest.raises(ToolkitError, match="no anno/ folder: not a nat2021_l root"):
        create_dataset("nat2021_l", root=tmp_path)  # the folder above NAT2021L, UDAT's dataset_root


def test_uavdark70_lai_flag_joins_the_other_attributes(tmp_path):
    """UDAT's raw_results/UAVDark70_att_LAI/<seq>.txt: one character 0 or 1, no newline."""
    (tmp_path / "anno").mkdir()
    for seq in ("bike1", "car1", "girl1"):
        (tmp_path / "anno" / f"{seq}.txt").write_text("1,2,30,30\n")
    (tmp_path / "UAVDark70.json").write_text(json.dumps({"bike1": {"attr": ["Illumination Variation"]}}))
    lai = tmp_path / "UAVDark70_att_LAI"
    lai.mkdir()
    (lai / "bike1.txt").write_text("1")
    (lai / "car1.txt").write_text("0")
    dataset = create_dataset("uavdark70", root=tmp_path)
    assert dataset["bike1"].attributes == {"IV": True, "LAI": True}
    assert dataset["car1"].attributes == {"LAI": False} and dataset["girl1"].attributes == {}
    (tmp_path / "attributes.json").write_text('{"bike1": {"LAI": false}}')  # a source naming LAI keeps its value
    assert create_dataset("uavdark70", root=tmp_path)["bike1"].attributes == {"LAI": False}
    (lai / "car1.txt").write_text("yes")
    with pytest.raises(ToolkitError, match=r"car1.txt:1: expected one flag 0 or 1 \(LAI\)"):
        create_dataset("uavdark70", root=tmp_path)
