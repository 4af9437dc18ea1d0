"""OPE runner: result format, resume after a killed run, parallel == serial, one-line errors."""

from __future__ import annotations

import sys

import cv2
import numpy as np
import pytest

from tests.conftest import assert_killed_run_resumes
from toolkit.cli import main
from toolkit.core.io import read_boxes
from toolkit.core.registry import create_dataset
from toolkit.run import RunSpec, feather_blend, roi_window, run


@pytest.fixture(scope="module")
def rendered():
    return create_dataset("rendered", sequences=3, frames=40)


def test_result_files_format_and_frame_count(rendered, tmp_path):
    folders = run(rendered, [RunSpec("kcf", "identity")], tmp_path, progress=False)
    folder = folders["kcf_identity"]
    assert folder == tmp_path / "rendered" / "kcf_identity"
    for seq in rendered:
        lines = (folder / f"{seq.name}.txt").read_text().splitlines()
        assert len(lines) == len(seq) == 40
        assert all(len(line.split(",")) == 4 for line in lines)
        boxes = read_boxes(folder / f"{seq.name}.txt")
        assert np.array_equal(boxes[0], seq.ground_truth[0])  # frame 0 is the init box
        times = read_boxes(folder / f"{seq.name}_time.txt", columns=2)
        assert times.shape == (40, 2) and (times >= 0).all() and times[1:, 1].sum() > 0
    assert (folder / "run.json").exists()


def test_workers_2_equals_workers_1(rendered, tmp_path):
    specs = [RunSpec("csrt", "identity"), RunSpec("mosse", "identity", mode="frame")]
    serial = run(rendered, specs, tmp_path / "serial", workers=1, progress=False)
    parallel = run(rendered, specs, tmp_path / "parallel", workers=2, progress=False)
    for name in serial:
        for seq in rendered:
            assert (serial[name] / f"{seq.name}.txt").read_bytes() == (parallel[name] / f"{seq.name}.txt").read_bytes()


def _worker_numba_state():
    import numba
    import numpy as np

    from enhancers.lime.enhancer import LIME

    LIME()(np.full((200, 300, 3), 40, np.uint8))  # cached threaded kernels start numba's pool

    @numba.njit
    def fresh(x):  # a compilation reloads numba's configuration, which must not fail now
        return x + 1

    return numba.get_num_threads(), fresh(1)


def test_worker_processes_run_numba_on_one_thread():
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    from toolkit.run.local import _init_worker

    with ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn"), initializer=_init_worker) as pool:
        assert pool.submit(_worker_numba_state).result() == (1, 2)


def test_killed_run_leaves_no_partial_file_and_resumes(tmp_path):
    cmd = [sys.executable, "-m", "toolkit", "run", "--tracker", "mil", "--dataset", "rendered", "--results", str(tmp_path),
           "--no-progress"]
    assert_killed_run_resumes(cmd, tmp_path / "rendered" / "mil_identity", timeout=120)


def test_roi_window_is_square_and_clipped():
    assert roi_window((100, 100, 20, 20), (480, 640)) == (70, 70, 150, 150)
    x0, y0, x1, y1 = roi_window((0, 0, 40, 40), (100, 100))
    assert (x0, y0) == (0, 0) and (x1, y1) == (100, 100)


def test_feathered_window_fades_at_inner_edges_only():
    original = np.zeros((20, 20, 3), np.uint8)
    lit = np.full((20, 20, 3), 200, np.uint8)
    # window x 0..20 (left edge on the frame border), y 30..50 of a 100×100 frame; ramp 0.25 × 20 = 5 px
    out = feather_blend(original, lit, (0, 30, 20, 50), (100, 100), 0.25)[..., 0].astype(int)
    ramp = np.rint(200 * (np.arange(5) + 0.5) / 5).astype(int)
    assert out[10, 0] == out[10, 10] == 200  # frame border and middle: untouched
    np.testing.assert_array_equal(out[10, -5:], ramp[::-1])  # right edge, inside the frame: fades
    np.testing.assert_array_equal(out[:5, 10], ramp)  # top edge
    np.testing.assert_array_equal(out[-5:, 10], ramp[::-1])  # bottom edge
    assert (feather_blend(original, lit, (0, 30, 20, 50), (100, 100), 0.0) == 200).all()


def test_roi_feather_is_recorded_and_checked(rendered, tmp_path):
    import json

    seq = rendered.select([rendered.sequences[0].name])
    # identity: the window is still cut, blended and pasted back; what is pinned is the record
    specs = [RunSpec("kcf", "identity", mode="roi", name=f"f{f}", roi_feather=f) for f in (0.0, 0.25)]
    folders = run(seq, specs, tmp_path, progress=False)
    assert json.loads((folders["f0.25"] / "run.json").read_text())["roi_feather"] == 0.25
    assert main(["run", "--tracker", "kcf", "--mode", "roi", "--roi-feather", "0.7", "--results", str(tmp_path)]) == 2


def test_patch_mode_on_a_frame_tracker_is_an_error(capsys, rendered):
    assert main(["run", "--tracker", "csrt", "--mode", "patch", "--results", "/tmp/never"]) == 2
    assert "does not crop its own patches" in capsys.readouterr().err


@pytest.mark.parametrize("argv, message", [
    (["run", "--tracker", "csrtt"], "did you mean 'csrt'"),
    (["run", "--tracker", "csrt", "--enhancer", "identiti"], "did you mean 'identity'"),
    (["run", "--tracker", "csrt", "--dataset", "uavdark135", "--root", "/no/such/root"], "/no/such/root"),
    (["run", "--tracker", "csrt", "--tracker-weights", "/no/such.pth"], "weights not found"),
])
def test_bad_input_is_one_line_error(capsys, tmp_path, argv, message):
    assert main(argv + ["--results", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("toolkit: error: ") and message in err and err.count("\n") == 1


def test_weights_for_a_tracker_without_weights(capsys, tmp_path):
    weights = tmp_path / "w.pth"
    weights.write_bytes(b"\0")
    assert main(["run", "--tracker", "csrt", "--tracker-weights", str(weights), "--results", str(tmp_path)]) == 2
    assert "has no learned weights" in capsys.readouterr().err


def test_unreadable_frame_is_named(capsys, tmp_path):
    root = tmp_path / "broken"
    (root / "data_seq" / "seq1").mkdir(parents=True)
    (root / "anno").mkdir()
    image = np.full((60, 80, 3), 128, np.uint8)
    cv2.imwrite(str(root / "data_seq" / "seq1" / "0001.jpg"), image)
    (root / "data_seq" / "seq1" / "0002.jpg").write_bytes(b"not a jpeg")
    (root / "anno" / "seq1.txt").write_text("10,10,20,20\n10,10,20,20\n")
    argv = ["run", "--tracker", "kcf", "--dataset", "uavdark135", "--root", str(root), "--results", str(tmp_path / "r")]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "0002.jpg" in err and "cannot read image" in err
    assert not (tmp_path / "r" / "uavdark135" / "kcf_identity" / "seq1.txt").exists()


def test_frame_mode_runs_of_one_enhancer_share_a_pass(rendered, tmp_path):
    from enhancers.base import Enhancer
    from toolkit.core.registry import ENHANCERS, register_enhancer

    calls = []

    @register_enhancer("test_counting_gamma")
    class CountingGamma(Enhancer):
        def enhance(self, bgr):
            calls.append(1)
            return cv2.LUT(bgr, (np.linspace(0, 1, 256) ** 0.5 * 255).astype(np.uint8))

    try:
        specs = [RunSpec(t, "test_counting_gamma", mode="frame") for t in ("csrt", "kcf")]
        together = run(rendered, specs, tmp_path / "together", progress=False)
        assert len(calls) == rendered.num_frames  # once per frame, not once per tracker
        alone = {s.run_name: run(rendered, [s], tmp_path / "alone", progress=False)[s.run_name] for s in specs}
        for spec in specs:
            for seq in rendered:
                name = f"{seq.name}.txt"
                assert (together[spec.run_name] / name).read_bytes() == (alone[spec.run_name] / name).read_bytes()
                times = np.loadtxt(together[spec.run_name] / f"{seq.name}_time.txt", delimiter=",")
                assert (times[:, 0] > 0).all()  # each run is charged the whole enhancement
    finally:
        ENHANCERS.unregister("test_counting_gamma")
