"""What a run builds and records: planning builds each plug-in once (weights that do not load are
refused before anything is written), a process builds each enhancer once for all its sequences (one
that carries state from call to call, once per sequence) and each tracker once per sequence (the
first is planning's), and the recorded configuration of a fixed
run keeps the digest it had before the plug-ins became values (existing folders resume)."""

from __future__ import annotations

import numpy as np
import pytest

from enhancers.base import Enhancer
from toolkit.core.errors import ToolkitError
from toolkit.core.registry import ENHANCERS, TRACKERS, create_dataset, register_enhancer, register_tracker
from toolkit.run import PluginSpec, RunSpec, config_digest, plan_run, run, run_config
from trackers.base import Tracker

BUILT = {"enhancer": 0, "tracker": 0, "stateful": 0}


@pytest.fixture(scope="module")
def counted():
    """An enhancer and a tracker that count how often they are built."""

    @register_enhancer("test_built_halver")
    class Halver(Enhancer):
        def __init__(self, factor: float = 0.5):
            super().__init__()
            self.factor = factor
            BUILT["enhancer"] += 1

        def enhance(self, bgr):
            return (bgr * self.factor).astype(np.uint8)

    @register_enhancer("test_built_stateful")
    class Stateful(Enhancer):
        reusable = False  # e.g. SCT's train mode: a generator whose state moves with every call

        def __init__(self):
            super().__init__()
            BUILT["stateful"] += 1

        def enhance(self, bgr):
            return bgr

    @register_tracker("test_built_still")
    class Still(Tracker):
        def __init__(self):
            super().__init__()
            BUILT["tracker"] += 1

        def init(self, frame, box):
            self.box = tuple(float(v) for v in box)

        def track(self, frame):
            return self.box

    yield create_dataset("rendered", sequences=3, frames=4)
    ENHANCERS.unregister("test_built_halver")
    ENHANCERS.unregister("test_built_stateful")
    TRACKERS.unregister("test_built_still")


def test_planning_builds_both_once_and_a_run_in_this_process_uses_them(counted, tmp_path):
    spec = RunSpec("test_built_still", PluginSpec("enhancer", "test_built_halver", {"factor": 0.25}), mode="frame")
    BUILT.update(enhancer=0, tracker=0)
    run(counted, [spec], tmp_path / "ran", progress=False)  # --workers 1: planning's enhancer and first tracker
    assert BUILT == {"enhancer": 1, "tracker": len(counted), "stateful": 0}  # trackers carry state: one each


def test_an_enhancer_that_carries_state_is_built_for_each_sequence(counted, tmp_path):
    BUILT.update(stateful=0)
    run(counted, [RunSpec("test_built_still", "test_built_stateful", mode="frame")], tmp_path, progress=False)
    assert BUILT["stateful"] == 1 + len(counted)  # the plan's, then one per sequence


def test_weights_that_do_not_load_are_refused_before_anything_is_written(tmp_path):
    bad = tmp_path / "not_a_checkpoint.pth"
    bad.write_bytes(b"not a checkpoint")
    spec = RunSpec("kcf", PluginSpec("enhancer", "darklighter", {"weights": str(bad)}), mode="frame")
    dataset = create_dataset("rendered", sequences=1, frames=3)
    with pytest.raises(ToolkitError, match="not_a_checkpoint.pth"):
        plan_run(dataset, [spec], tmp_path / "runs", progress=False)
    assert not list((tmp_path / "runs").rglob("run.json"))


class _Dataset:
    name, root = "synthdark", None


def test_the_recorded_configuration_of_a_fixed_run_keeps_its_digest(tmp_path):
    """The digests the toolkit wrote before RunSpec held PluginSpec values (commit 193a6c1)."""
    (tmp_path / "nt").mkdir()
    (tmp_path / "nt" / "a.onnx").write_bytes(b"backbone")
    (tmp_path / "nt" / "b.onnx").write_bytes(b"head")
    (tmp_path / "w.pth").write_bytes(b"enhancer weights")
    roi = RunSpec(PluginSpec("tracker", "nanotrack.opencv", {"threads": 2}),
                  PluginSpec("enhancer", "lime", {"gamma": 0.7, "strategy": 2}), mode="roi", roi_scale=3.0,
                  roi_feather=0.1)
    config = run_config(_Dataset(), roi, "roi", {"tracker": str(tmp_path / "nt")}, device="cuda")
    assert config["tracker_params"] == {"threads": 2}
    assert config["enhancer_params"] == {"device": "cuda", "gamma": 0.7, "strategy": 2}
    assert config_digest(config) == "2a193443d688e3fc13d873039c9cc1073af4a0b20d6a606238c3c83c195aa35a"
    weights = str(tmp_path / "w.pth")
    frame = RunSpec("kcf", PluginSpec("enhancer", "darklighter", {"weights": weights, "map_size": None}), mode="frame")
    config = run_config(_Dataset(), frame, "frame", {"enhancer": weights}, device="cuda")
    assert config_digest(config) == "10e27ca4b87f73c43d74709a8b48eb2b80756ef7704ea0678e0bc261b4597f91"
