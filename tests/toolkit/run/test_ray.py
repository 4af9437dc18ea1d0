"""Ray executor: result files identical to the local runner, weights and plug-ins shipped to the tasks,
dead workers retried then reported, a killed driver resumes, one-line errors, ``bench scale``.

One local Ray instance of 2 CPUs serves the module (started by the fixture, shut down after it).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import REPO, assert_killed_run_resumes, require_module, shared_path
from tests.toolkit.helpers import plugin_files_forgotten

ray = require_module("ray", "ray")
from toolkit.cli import main
from toolkit.core.io import read_boxes
from toolkit.core.registry import ENHANCERS, TRACKERS, create_dataset
from toolkit.run import JobsFailed, PluginSpec, RunSpec, run
from toolkit.run.ray import RayExecutor, ShippedFiles, init_ray, node_weights_dir
from trackers.opencv import KCFTracker


@pytest.fixture(scope="module")
def ray_address():
    assert init_ray("local", num_cpus=2), "the tests need a Ray instance of their own"
    try:
        yield ray.get_runtime_context().gcs_address
    finally:
        ray.shutdown()


@pytest.fixture(scope="module")
def rendered():
    return create_dataset("rendered", sequences=2, frames=20)


def _same_results(a: dict, b: dict, dataset) -> None:
    assert set(a) == set(b)
    for name in a:
        assert (a[name] / "run.json").read_bytes() == (b[name] / "run.json").read_bytes()
        for seq in dataset:
            assert (a[name] / f"{seq.name}.txt").read_bytes() == (b[name] / f"{seq.name}.txt").read_bytes(), \
                f"{name}/{seq.name}"
            times = read_boxes(b[name] / f"{seq.name}_time.txt", columns=2)
            assert times.shape == (len(seq), 2) and (times >= 0).all()


def test_ray_equals_local_on_uav123_mini(ray_address, tmp_path):
    uav123 = create_dataset("uavdark135", root=shared_path("data", "uav123_mini"))
    dataset = uav123.select(["S0601", "person12_1"])  # person12_1: frames 1-60 of its folder
    # each tracker and each enhancer once (the grid's other two pairs add time, not coverage)
    specs = [RunSpec("csrt", "identity"), RunSpec("kcf", "lime")]
    local = run(dataset, specs, tmp_path / "local", workers=1, progress=False)
    on_ray = run(dataset, specs, tmp_path / "ray", progress=False, executor=RayExecutor())
    _same_results(local, on_ray, dataset)
    summary = on_ray.summary
    assert (summary.done, summary.skipped, summary.failed) == (4, 0, 0)
    assert summary.frames == 2 * (40 + 60) and summary.executor.startswith("ray, 2 CPUs")


def test_ray_equals_local_on_synthdark_with_shipped_default_weights(ray_address, tmp_path):
    dataset = create_dataset("synthdark").select(["person02"])
    specs = [RunSpec("kcf", "identity"), RunSpec("kcf", "darklighter")]
    local = run(dataset, specs, tmp_path / "local", workers=1, progress=False)
    on_ray = run(dataset, specs, tmp_path / "ray", progress=False, executor=RayExecutor())
    _same_results(local, on_ray, dataset)
    enhancer_ms = read_boxes(on_ray["kcf_darklighter"] / "person02_time.txt", columns=2)[1:, 0]
    assert (enhancer_ms > 0).all()  # DarkLighter did run, on the windows around the target
    # the task loaded DarkLighter's default weights from the object store, written on its node
    default = ENHANCERS.default_file("darklighter")
    shipped = ShippedFiles.pack(default)
    copy = node_weights_dir() / shipped.digest / shipped.name
    assert copy.read_bytes() == Path(default).read_bytes()


def test_a_plugin_file_travels_to_the_tasks_by_value(ray_address, rendered, tmp_path):
    """A ``--plugins`` file's module exists in the driver only (the workers cannot import it): its
    plug-in's code is shipped, and the boxes are the local runner's."""
    from toolkit.core import plugin_files

    path = tmp_path / "halving.py"
    path.write_text(textwrap.dedent('''
        from enhancers.base import Enhancer
        from toolkit.core.registry import register_enhancer

        @register_enhancer("halving_file")
        class Halving(Enhancer):
            """Halves each pixel."""
            def enhance(self, bgr):
                return bgr // 2
    '''))
    with plugin_files_forgotten():
        plugin_files.load([path])
        specs = [RunSpec("kcf", "halving_file")]
        local = run(rendered, specs, tmp_path / "local", workers=1, progress=False)
        on_ray = run(rendered, specs, tmp_path / "ray", progress=False, executor=RayExecutor())
    _same_results(local, on_ray, rendered)


def test_shipped_folder_is_materialised_by_content(tmp_path, monkeypatch):
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "node"))  # the node's temporary folder
    folder = tmp_path / "models"
    folder.mkdir()
    (folder / "backbone.onnx").write_bytes(b"\x00backbone")
    (folder / "head.onnx").write_bytes(b"head")
    packed = ShippedFiles.pack(str(folder))
    path = Path(packed.materialise())
    assert path.name == "models" and path.parent.parent.parent.parent == tmp_path / "node"
    assert sorted(p.name for p in path.iterdir()) == ["backbone.onnx", "head.onnx"]
    assert (path / "backbone.onnx").read_bytes() == b"\x00backbone"
    (folder / "head.onnx").write_bytes(b"head, retrained")
    assert ShippedFiles.pack(str(folder)).digest != packed.digest  # new content, new place


def test_resume_skips_finished_sequences_and_force_reruns(ray_address, rendered, tmp_path):
    specs = [RunSpec("kcf", "identity")]
    first = run(rendered, specs, tmp_path, progress=False, executor=RayExecutor())
    result = first["kcf_identity"] / "render01.txt"
    stamp = result.stat().st_mtime_ns
    again = run(rendered, specs, tmp_path, progress=False, executor=RayExecutor())
    assert (again.summary.done, again.summary.skipped) == (0, 2)
    assert result.stat().st_mtime_ns == stamp
    forced = run(rendered, specs, tmp_path, force=True, progress=False, executor=RayExecutor())
    assert (forced.summary.done, forced.summary.skipped) == (2, 0)
    assert result.stat().st_mtime_ns != stamp


# -- faults ------------------------------------------------------------------------------------------
class DiesOnce(KCFTracker):
    """KCF whose worker process is killed on its first track() of the whole test (a marker file records it)."""

    def __init__(self, marker: str):
        super().__init__()
        self.marker = marker

    def track(self, frame):
        try:
            os.close(os.open(self.marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY))  # only one task wins
        except FileExistsError:
            return super().track(frame)
        os.kill(os.getpid(), signal.SIGKILL)


class AlwaysDies(KCFTracker):
    """KCF whose worker process is killed on every first track() call."""

    def track(self, frame):
        os.kill(os.getpid(), signal.SIGKILL)


@pytest.fixture
def dying_trackers():
    TRACKERS.register("test_dies_once", DiesOnce)
    TRACKERS.register("test_always_dies", AlwaysDies)
    try:
        yield
    finally:
        TRACKERS.unregister("test_dies_once")
        TRACKERS.unregister("test_always_dies")


def test_a_killed_worker_is_retried(ray_address, rendered, tmp_path, dying_trackers):
    marker = tmp_path / "died"
    spec = RunSpec(PluginSpec("tracker", "test_dies_once", {"marker": str(marker)}), name="kcf_identity")
    on_ray = run(rendered, [spec], tmp_path / "ray", progress=False, executor=RayExecutor(max_retries=2))
    assert marker.exists(), "a worker should have been killed"
    local = run(rendered, [RunSpec("kcf", "identity")], tmp_path / "local", progress=False)
    for seq in rendered:  # the retried job's boxes are KCF's
        name = f"{seq.name}.txt"
        assert (on_ray["kcf_identity"] / name).read_bytes() == (local["kcf_identity"] / name).read_bytes()
    assert (on_ray.summary.done, on_ray.summary.failed) == (2, 0)


def test_failed_jobs_are_listed_and_the_others_kept(ray_address, rendered, tmp_path, dying_trackers, capsys):
    argv = ["run", "--tracker", "kcf,test_always_dies", "--dataset", "rendered", "--sequences", "render01,render02",
            "--results", str(tmp_path), "--executor", "ray", "--max-retries", "1", "--no-progress"]
    assert main(argv) == 1
    out, err = capsys.readouterr()
    assert "2 job(s) failed" in err
    for seq in ("render01", "render02"):
        assert f"{seq} (test_always_dies_identity): worker process died" in err
        assert "1 retry exhausted" in err
        assert not (tmp_path / "rendered" / "test_always_dies_identity" / f"{seq}.txt").exists()
        kept = tmp_path / "rendered" / "kcf_identity" / f"{seq}.txt"
        assert len(read_boxes(kept)) == 60  # the other jobs finished
    assert "2 done, 0 skipped, 2 failed" in out
    with pytest.raises(JobsFailed, match="test_always_dies_identity"):  # the library raises after writing
        run(create_dataset("rendered").select(["render01"]), [RunSpec("test_always_dies")], tmp_path,
            progress=False, executor=RayExecutor(max_retries=0))


def test_unreadable_frame_is_a_named_failure(ray_address, tmp_path, capsys):
    import cv2

    root = tmp_path / "broken"
    for name in ("good", "seq1"):
        (root / "data_seq" / name).mkdir(parents=True)
        cv2.imwrite(str(root / "data_seq" / name / "0001.jpg"), np.full((60, 80, 3), 128, np.uint8))
    cv2.imwrite(str(root / "data_seq" / "good" / "0002.jpg"), np.full((60, 80, 3), 120, np.uint8))
    (root / "data_seq" / "seq1" / "0002.jpg").write_bytes(b"not a jpeg")
    (root / "anno").mkdir()
    for name in ("good", "seq1"):
        (root / "anno" / f"{name}.txt").write_text("10,10,20,20\n10,10,20,20\n")
    argv = ["run", "--tracker", "kcf", "--dataset", "uavdark135", "--root", str(root), "--results", str(tmp_path / "r"),
            "--executor", "ray", "--no-progress"]
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert "seq1 (kcf_identity)" in err and "0002.jpg" in err and "cannot read image" in err
    assert not (tmp_path / "r" / "uavdark135" / "kcf_identity" / "seq1.txt").exists()
    assert (tmp_path / "r" / "uavdark135" / "kcf_identity" / "good.txt").exists()


def test_killed_driver_leaves_no_partial_file_and_resumes(ray_address, tmp_path):
    # the driver joins the module's instance; 2 CPUs per job make the sequences run one after another
    cmd = [sys.executable, "-m", "toolkit", "run", "--tracker", "mil", "--dataset", "rendered", "--results",
           str(tmp_path), "--executor", "ray", "--ray-address", ray_address, "--cpus-per-job", "2", "--no-progress"]
    assert_killed_run_resumes(cmd, tmp_path / "rendered" / "mil_identity", timeout=180)


# -- input errors ------------------------------------------------------------------------------------
@pytest.mark.parametrize("extra, message", [
    (["--executor", "ray", "--cpus-per-job", "0"], "--cpus-per-job must be positive"),
    (["--executor", "ray", "--gpus-per-job", "-1"], "--gpus-per-job must be 0 or more"),
    (["--executor", "ray", "--max-retries", "-1"], "--max-retries must be 0 or more"),
    (["--ray-address", "auto"], "--ray-address only applies to --executor ray"),
    (["--cpus-per-job", "2", "--gpus-per-job", "1"], "--cpus-per-job, --gpus-per-job only apply to --executor ray"),
])
def test_bad_ray_options_are_one_line_errors(capsys, tmp_path, extra, message):
    assert main(["run", "--tracker", "kcf", "--dataset", "rendered", "--results", str(tmp_path)] + extra) == 2
    err = capsys.readouterr().err
    assert err.startswith("toolkit: error: ") and message in err and err.count("\n") == 1


def test_more_cpus_per_job_than_the_cluster_has(ray_address, capsys, tmp_path):
    argv = ["run", "--tracker", "kcf", "--dataset", "rendered", "--results", str(tmp_path), "--executor", "ray",
            "--cpus-per-job", "3"]
    assert main(argv) == 2
    assert "--cpus-per-job 3 is more than the 2 CPUs of the Ray cluster" in capsys.readouterr().err


def test_ray_not_installed_says_how_to_install(monkeypatch, capsys, tmp_path):
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` now raises ImportError
    assert main(["run", "--tracker", "kcf", "--dataset", "rendered", "--results", str(tmp_path),
                 "--executor", "ray"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and 'pip install ".[ray]"' in err
    assert not (tmp_path / "rendered").exists()  # nothing planned or written


def test_local_run_prints_the_summary(capsys, tmp_path):
    assert main(["run", "--tracker", "kcf", "--dataset", "rendered", "--sequences", "render01",
                 "--results", str(tmp_path), "--no-progress"]) == 0
    line = capsys.readouterr().out.splitlines()[-1]
    assert line.startswith("1 done, 0 skipped, 0 failed") and "60 frames in" in line and "frames/s" in line


def test_bench_scale_reports_speedup_and_projection(tmp_path):
    # its own process: bench scale starts and stops its own Ray instances
    cmd = [sys.executable, "-m", "toolkit", "bench", "scale", "--sequences", "2", "--frames", "10",
           "--trackers", "kcf", "--enhancers", "identity"]
    out = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=300,
                         env={**os.environ, "TOOLKIT_CACHE": str(tmp_path)})
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    table = {line.split()[0]: line.split() for line in lines if line.strip()[:1].isdigit() and "×" in line
             and "node" not in line}
    assert set(table) == {"1", "2"} and table["1"][4] == "1.00×"
    assert any(line.strip().startswith("kcf_identity") for line in lines)
    assert "125,466 frames" in out.stdout and "16 node(s)" in out.stdout
