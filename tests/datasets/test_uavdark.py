"""The data_seq/ + anno/ loader on real UAV sequences with three frame-naming schemes."""

from __future__ import annotations

import numpy as np
import pytest

from toolkit.core.errors import ToolkitError
from toolkit.core.registry import create_dataset


def test_loads_uav123_mini(uav123_mini):
    dataset = create_dataset("uavdark135", root=uav123_mini)
    assert [s.name for s in dataset] == ["Animal3", "S0601", "boat5", "person12_1"]
    frames = {s.name: len(s.frame_paths) for s in dataset}
    assert frames == {"Animal3": 120, "S0601": 40, "boat5": 60, "person12_1": 60}
    assert dataset["S0601"].frame_paths[0].name == "img000001.jpg"
    assert dataset["Animal3"].frame_paths[0].name == "00001.jpg"
    assert dataset["boat5"].frame_paths[-1].name == "000060.jpg"
    assert dataset["boat5"].ground_truth[0].tolist() == [541, 296, 188, 130]
    frame = dataset["S0601"].load_frame(0)
    assert frame.shape == (540, 1024, 3) and frame.dtype == np.uint8


def test_ground_truth_needs_no_images(tmp_path):
    (tmp_path / "anno").mkdir()
    (tmp_path / "anno" / "a.txt").write_text("1\t2\t3\t4\n5 6 7 8\n")
    dataset = create_dataset("uavdark70", root=tmp_path)
    assert dataset["a"].ground_truth.shape == (2, 4)
    with pytest.raises(ToolkitError, match="frame folder not found"):
        dataset["a"].frame_paths


def test_image_count_mismatch_is_an_error(tmp_path, uav123_mini):
    (tmp_path / "anno").mkdir()
    (tmp_path / "data_seq").mkdir()
    (tmp_path / "data_seq" / "boat5").symlink_to(uav123_mini / "data_seq" / "boat5")
    (tmp_path / "anno" / "boat5.txt").write_text("1,2,3,4\n" * 59)
    with pytest.raises(ToolkitError, match="60 images but 59 ground-truth rows"):
        create_dataset("uavdark135", root=tmp_path)["boat5"].frame_paths


def test_root_without_anno(tmp_path):
    with pytest.raises(ToolkitError, match="no anno/ folder"):
        create_dataset("uavdark135", root=tmp_path)
