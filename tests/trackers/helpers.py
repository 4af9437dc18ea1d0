"""What the Siamese trackers' golden tests share: the real night frames and one golden run."""

from __future__ import annotations

import json

import cv2
import numpy as np

from tests.conftest import shared_path

INIT_BOX = (1045, 518, 110, 366)  # the goldens' box on uavdark135_person11 frame 1


def person11_frames(n: int = 11) -> list[np.ndarray]:
    folder = shared_path("data", "uavdark135_person11")
    return [cv2.imread(str(folder / f"{i:05d}.jpg")) for i in range(1, n + 1)]


def golden_run(tracker, golden: np.lib.npyio.NpzFile) -> dict:
    """Track the golden's 11 frames with one torch thread, as the goldens were made; collect the worst differences."""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        return _golden_run(tracker, golden)
    finally:
        torch.set_num_threads(threads)


def _golden_run(tracker, golden) -> dict:
    frames = person11_frames()
    assert json.loads(str(golden["meta_json"]))["frames"][0].endswith("00001.jpg")
    tracker.init(frames[0], INIT_BOX)
    worst = {"template_crop_equal": np.array_equal(tracker.template_crop, golden["template_crop"]),
             "search_crops_equal": True, "raw": 0.0, "box": 0.0, "argmax": [], "boxes": []}
    raw_keys = [k for k in ("cls", "loc", "cls1", "cls2", "cls3", "ranchors") if k in golden.files]
    for i, frame in enumerate(frames[1:]):
        box = tracker.track(frame)
        worst["search_crops_equal"] &= np.array_equal(tracker.last["search_crop"], golden["search_crop"][i])
        for key in raw_keys:
            worst["raw"] = max(worst["raw"], float(np.abs(tracker.last_outputs[key] - golden[key][i]).max()))
        worst["box"] = max(worst["box"], float(np.abs(np.array(box) - golden["box"][i]).max()))
        worst["argmax"].append(tracker.last["best_idx"] == golden["best_idx"][i])
        worst["boxes"].append(box)
    worst["raw_keys"] = raw_keys
    return worst


def assert_golden(worst: dict) -> None:
    assert worst["template_crop_equal"]
    assert worst["search_crops_equal"]
    assert len(worst["raw_keys"]) >= 2 and worst["raw"] <= 1e-4
    assert worst["box"] <= 0.01
    assert len(worst["argmax"]) == 10 and all(worst["argmax"])
