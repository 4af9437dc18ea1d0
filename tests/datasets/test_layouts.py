"""Every real-benchmark loader on a small fixture built in that benchmark's exact layout.

Fixtures link the real frames of ``../shared/data/uav123_mini`` into each layout, so the image
files are real and the tests stay fast.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from toolkit.core.errors import ToolkitError
from toolkit.core.registry import DATASETS, create_dataset


def _link_frames(source: Path, target: Path, count: int | None = None, names=None) -> None:
    target.mkdir(parents=True, exist_ok=True)
    frames = sorted(source.iterdir())
    for k in range(count if count is not None else len(frames)):
        name = names(k) if names else frames[k].name
        os.symlink(frames[k % len(frames)], target / name)


def test_every_registered_name_exists():
    names = set(DATASETS.names())
    assert {"uavdark135", "uavdark70", "darktrack2021", "nat2021", "uav123", "uav123_10fps", "dtb70",
            "uavdt", "otb", "folder", "synthdark"} <= names


@pytest.mark.parametrize("name", ["uavdark135", "uavdark70", "darktrack2021", "nat2021"])
def test_data_seq_layouts(name, uav123_mini):
    dataset = create_dataset(name, root=uav123_mini)
    assert dataset.name == name and len(dataset) == 4
    assert len(dataset["boat5"].frame_paths) == 60


def test_uav123_10fps_split_folders_and_nan_rows(tmp_path, uav123_mini):
    root = tmp_path
    _link_frames(uav123_mini / "data_seq" / "boat5", root / "data_seq" / "UAV123_10fps" / "person12", 541,
                 names=lambda k: f"{k + 1:06d}.jpg")
    anno = root / "anno" / "UAV123_10fps"
    anno.mkdir(parents=True)
    rows = ["490,235,34,85"] * 201
    rows[5] = "NaN,NaN,NaN,NaN"
    (anno / "person12_1.txt").write_text("\n".join(rows) + "\n")
    (anno / "person12_2.txt").write_text("1,2,3,4\n" * 341)
    dataset = create_dataset("uav123_10fps", root=root)
    first, second = dataset["person12_1"], dataset["person12_2"]
    assert [p.name for p in first.frame_paths[:1] + first.frame_paths[-1:]] == ["000001.jpg", "000201.jpg"]
    assert [p.name for p in second.frame_paths[:1] + second.frame_paths[-1:]] == ["000201.jpg", "000541.jpg"]
    assert np.isnan(first.ground_truth[5]).all() and np.isfinite(first.ground_truth[6]).all()
    # one row too many for the folder: a clear error naming the range, not a silent shift
    (anno / "person12_2.txt").write_text("1,2,3,4\n" * 342)
    with pytest.raises(ToolkitError, match="frames 201-542 of the folder, which has 541 images"):
        create_dataset("uav123_10fps", root=root)["person12_2"].frame_paths


def test_uav123_30fps_ranges_and_att_files(tmp_path, uav123_mini):
    _link_frames(uav123_mini / "data_seq" / "boat5", tmp_path / "data_seq" / "UAV123" / "person12", 610,
                 names=lambda k: f"{k + 1:06d}.jpg")
    anno = tmp_path / "anno" / "UAV123"
    (anno / "att").mkdir(parents=True)
    (anno / "person12_2.txt").write_text("1,2,3,4\n" * 10)
    (anno / "att" / "person12_2.txt").write_text("1,0,1,0,0,0,0,0,1,0,1,0\n")
    seq = create_dataset("uav123", root=tmp_path)["person12_2"]
    assert seq.frame_paths[0].name == "000601.jpg"  # person12_2 starts at frame 601 at 30 fps
    assert {k for k, v in seq.attributes.items() if v} == {"SV", "LR", "IV", "CM"}
    (anno / "att" / "person12_2.txt").write_text("1,0,1\n")
    with pytest.raises(ToolkitError, match=r"att/person12_2.txt:1: expected 12 flags"):
        create_dataset("uav123", root=tmp_path)


def _otb_fixture(root: Path, uav123_mini: Path) -> None:
    _link_frames(uav123_mini / "data_seq" / "Animal3", root / "Animal3" / "img", 20)
    (root / "Animal3" / "groundtruth_rect.txt").write_text("506\t174\t50\t50\n" * 20)
    _link_frames(uav123_mini / "data_seq" / "boat5", root / "Jogging" / "img", 12, names=lambda k: f"{k + 1:04d}.jpg")
    (root / "Jogging" / "groundtruth_rect.1.txt").write_text("1 2 3 4\n" * 12)
    (root / "Jogging" / "groundtruth_rect.2.txt").write_text("5,6,7,8\n" * 12)
    _link_frames(uav123_mini / "data_seq" / "boat5", root / "David" / "img", 310, names=lambda k: f"{k + 1:04d}.jpg")
    (root / "David" / "groundtruth_rect.txt").write_text("1,2,3,4\n" * 11)


def test_otb_separators_two_targets_and_documented_range(tmp_path, uav123_mini):
    _otb_fixture(tmp_path, uav123_mini)
    dataset = create_dataset("otb", root=tmp_path)
    assert [s.name for s in dataset] == ["Animal3", "David", "Jogging-1", "Jogging-2"]
    assert dataset["Animal3"].ground_truth[0].tolist() == [506, 174, 50, 50]  # tab separated
    assert dataset["Jogging-2"].ground_truth[0].tolist() == [5, 6, 7, 8]
    assert dataset["Jogging-1"].frame_paths == dataset["Jogging-2"].frame_paths
    assert dataset["David"].frame_paths[0].name == "0300.jpg" and len(dataset["David"].frame_paths) == 11


def test_dtb70_and_mismatch_error(tmp_path, uav123_mini):
    _link_frames(uav123_mini / "data_seq" / "Animal3", tmp_path / "Animal3" / "img")
    (tmp_path / "Animal3" / "groundtruth_rect.txt").write_text((uav123_mini / "anno" / "Animal3.txt").read_text())
    seq = create_dataset("dtb70", root=tmp_path)["Animal3"]
    assert len(seq.frame_paths) == 120 and seq.frame_paths[0].name == "00001.jpg"
    (tmp_path / "Animal3" / "groundtruth_rect.txt").write_text("1,2,3,4\n" * 119)
    with pytest.raises(ToolkitError, match="120 images but 119 ground-truth rows"):
        create_dataset("dtb70", root=tmp_path)["Animal3"].frame_paths


def test_uavdt_gt_suffix(tmp_path, uav123_mini):
    _link_frames(uav123_mini / "data_seq" / "S0601", tmp_path / "data_seq" / "S0601")
    (tmp_path / "anno").mkdir()
    (tmp_path / "anno" / "S0601_gt.txt").write_text((uav123_mini / "anno" / "S0601.txt").read_text())
    dataset = create_dataset("uavdt", root=tmp_path)
    assert [s.name for s in dataset] == ["S0601"]
    assert dataset["S0601"].frame_paths[0].name == "img000001.jpg" and len(dataset["S0601"]) == 40


def test_folder_of_images_with_one_box_file(tmp_path, uav123_mini):
    root = tmp_path / "my_flight"
    _link_frames(uav123_mini / "data_seq" / "boat5", root)
    (root / "boxes.txt").write_text((uav123_mini / "anno" / "boat5.txt").read_text())
    dataset = create_dataset("folder", root=root)
    assert [s.name for s in dataset] == ["my_flight"] and len(dataset["my_flight"].frame_paths) == 60
    (root / "other.txt").write_text("1,2,3,4\n")
    with pytest.raises(ToolkitError, match="needs one box file"):
        create_dataset("folder", root=root)


def test_attribute_sources(tmp_path, uav123_mini):
    (tmp_path / "anno").mkdir()
    for seq in ("a", "b"):
        (tmp_path / "anno" / f"{seq}.txt").write_text("1,2,30,30\n")
    pysot = {"a": {"video_dir": "a", "attr": ["Illumination Variation", "Low Resolution"]},
             "b": {"video_dir": "b", "attr": ["FM"]}}
    (tmp_path / "UAVDark70.json").write_text(json.dumps(pysot))
    dataset = create_dataset("uavdark70", root=tmp_path)
    assert dataset["a"].attributes == {"IV": True, "LR": True} and dataset["b"].attributes == {"FM": True}
    # the toolkit's own attributes.json takes precedence
    (tmp_path / "attributes.json").write_text('{"a": {"IV": false, "FM": true}}')
    assert create_dataset("uavdark70", root=tmp_path)["a"].attributes == {"IV": False, "FM": True}
    (tmp_path / "attributes.json").write_text('{"a": {"IV": false,,}}')
    with pytest.raises(ToolkitError, match=r"attributes.json:1: invalid JSON"):
        create_dataset("uavdark70", root=tmp_path)
