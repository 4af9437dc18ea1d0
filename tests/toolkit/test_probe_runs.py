"""Probe of the run/results side with hostile names, stale or foreign run folders, a planted Ray
weights copy, and killed or signalled runs: one row per case, each pinning what the toolkit must do.

Every row ran against the code before its fix and failed there (the ``before`` column says how);
the rows marked ``kept`` already behaved and are pinned so they stay so. Extend the table, not the
module: add a :class:`Case` with a check function.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable

import cv2
import numpy as np
import pytest

from datasets.base import Dataset
from tests.conftest import REPO, assert_killed_run_resumes
from toolkit.cli import main
from toolkit.core.errors import ToolkitError
from toolkit.core.io import read_boxes
from toolkit.core.registry import ENHANCERS, TRACKERS, create_dataset
from toolkit.run import RunSpec, run


@dataclasses.dataclass(frozen=True)
class Case:
    id: str
    what: str  # the input or fault
    before: str  # what the toolkit did before the fix
    after: str  # what it must do
    check: Callable


class Ctx:
    """What a check gets: a scratch folder, captured output, monkeypatch, the small rendered dataset."""

    def __init__(self, tmp_path: Path, capsys, monkeypatch, small, request=None):
        self.tmp, self.capsys, self.monkeypatch, self.small = tmp_path, capsys, monkeypatch, small
        self.request = request  # for a fixture only some rows need (request.getfixturevalue)

    def one_line_error(self, argv: list[str], *fragments: str) -> str:
        assert main(argv) == 2
        err = self.capsys.readouterr().err
        assert err.startswith("toolkit: error: ") and err.count("\n") == 1, err
        for fragment in fragments:
            assert fragment in err, err
        return err


def _files(folder: Path) -> set[Path]:
    return {p for p in folder.rglob("*") if p.is_file()}


RUN = ["run", "--dataset", "rendered", "--sequences", "render01", "--no-progress"]


# -- writes outside the output folder ---------------------------------------------------------------
def check_name_dotdot(c: Ctx):
    results = c.tmp / "a" / "results"
    c.one_line_error(RUN + ["--tracker", "kcf", "--results", str(results), "--name", "../../escaped"],
                     "run name '../../escaped'", "path separator")
    assert not (c.tmp / "a" / "escaped").exists() and _files(c.tmp) == set()


def check_name_absolute(c: Ctx):
    outside = c.tmp / "outside"
    outside.mkdir()
    foreign = outside / ".keep.tmp"  # a file of the user's that the old run deleted
    foreign.write_text("mine")
    c.one_line_error(RUN + ["--tracker", "kcf", "--results", str(c.tmp / "results"), "--name", str(outside)],
                     f"run name '{outside}'")
    assert _files(c.tmp) == {foreign} and foreign.read_text() == "mine"


def check_foreign_temporaries_kept(c: Ctx):
    folder = c.tmp / "results" / "rendered" / "kcf_identity"
    folder.mkdir(parents=True)
    foreign = folder / ".notes.tmp"
    foreign.write_text("not the toolkit's")
    stale = folder / ".render01.txt.a1b2c3d4.tmp"  # what a run killed inside atomic_write leaves
    stale.write_text("1,2")
    assert main(RUN + ["--tracker", "kcf", "--results", str(c.tmp / "results")]) == 0
    assert foreign.read_text() == "not the toolkit's" and not stale.exists()


def check_sequence_name_dotdot(c: Ctx):
    seq = dataclasses.replace(c.small.sequences[0], name="../../../escaped_seq")
    dataset = Dataset("rendered", c.small.root, [seq])
    with pytest.raises(ToolkitError, match=r"sequence name '\.\./\.\./\.\./escaped_seq'"):
        run(dataset, [RunSpec("kcf")], c.tmp / "r" / "results", progress=False)
    assert not list(c.tmp.rglob("escaped_seq*"))


def check_plugin_name_dotdot(c: Ctx):
    from trackers.opencv import KCFTracker

    from toolkit.core.registry import Entry

    name = "../../../escaped_tracker"
    with pytest.raises(ToolkitError, match="cannot be a file name"):  # refused at registration
        TRACKERS.register(name, KCFTracker)
    TRACKERS._entries[name] = Entry(name, KCFTracker, "user")  # and by the runner, however it got in
    try:
        with pytest.raises(ToolkitError, match=r"tracker name '\.\./\.\./\.\./escaped_tracker'"):
            run(c.small, [RunSpec(name)], c.tmp / "r" / "results", progress=False)
    finally:
        TRACKERS.unregister(name)
    assert not list(c.tmp.rglob("escaped_tracker*"))


def _eval_root(tmp: Path, attributes_file: str, content: dict) -> tuple[Path, Path]:
    """A one-sequence uavdark135 root whose attribute file is ``content``, and a runs folder whose
    one run is the ground truth itself (no tracking needed to plot)."""
    root, runs = tmp / "data", tmp / "runs" / "uavdark135"
    (root / "anno").mkdir(parents=True)
    (root / "data_seq" / "seq1").mkdir(parents=True)
    for k in range(8):
        cv2.imwrite(str(root / "data_seq" / "seq1" / f"{k + 1:06d}.jpg"), np.full((48, 64, 3), 30 + k, np.uint8))
    gt = "".join(f"{10 + k},{12 + k},20,16\n" for k in range(8))
    (root / "anno" / "seq1.txt").write_text(gt)
    (root / attributes_file).write_text(json.dumps(content))
    (runs / "kcf_identity").mkdir(parents=True)
    (runs / "kcf_identity" / "seq1.txt").write_text(gt)
    return root, runs


def _check_plot_stays_inside(c: Ctx, attributes_file: str, content: dict, name: str):
    root, runs = _eval_root(c.tmp, attributes_file, content)
    out = c.tmp / "a" / "b" / "plots"
    before = _files(c.tmp)
    code = main(["plot", str(runs), "--dataset", "uavdark135", "--root", str(root), "--out", str(out)])
    err = c.capsys.readouterr().err
    written = _files(c.tmp) - before
    assert {p for p in written if out not in p.parents} <= {runs / "report.json"}, written
    assert all(out in p.parents for p in c.tmp.rglob(f"*{name}*") if p.is_file())
    if code == 0:  # the name was sanitised into a file name inside --out
        assert {p.parent for p in written if p.suffix in (".png", ".pdf")} == {out}
    else:  # or refused where it was read: one line
        assert code == 2 and err.startswith("toolkit: error: ") and err.count("\n") == 1


def check_plot_attribute_json(c: Ctx):
    _check_plot_stays_inside(c, "attributes.json", {"seq1": {"../../../escaped_attr": True}}, "escaped_attr")


def check_plot_pysot_json(c: Ctx):
    _check_plot_stays_inside(c, "UAVDark135.json", {"seq1": {"attr": ["../../../escaped_pysot"]}},
                             "escaped_pysot")


def check_plot_attribute_with_dot(c: Ctx):
    from toolkit.evaluation.report import evaluate
    from toolkit.plots import plot_report

    root, runs = _eval_root(c.tmp, "unused.json", {})
    dataset = create_dataset("uavdark135", root=root)
    seq = dataclasses.replace(dataset.sequences[0], attributes={"A.B": True, "A.C": True, "x/y": True})
    report = evaluate(Dataset("uavdark135", root, [seq]), runs)
    out = c.tmp / "plots"
    paths = plot_report(report, out)
    names = sorted(p.name for p in paths)
    assert len(set(paths)) == len(paths) == 2 * (2 * 4 + 1)  # no two plots in one file
    assert {"success_A.B.png", "success_A.C.pdf", "precision_x_y.png"} <= set(names)
    assert all(p.parent == out for p in paths) and _files(c.tmp) - _files(runs) - _files(root) == set(paths)


# -- resume and the configuration -------------------------------------------------------------------
def check_resume_other_mode(c: Ctx):
    results = c.tmp / "results"
    assert main(RUN + ["--tracker", "kcf", "--results", str(results)]) == 0  # kcf: roi mode by default
    folder = results / "rendered" / "kcf_identity"
    kept = {p.name: p.read_bytes() for p in folder.iterdir()}
    c.capsys.readouterr()
    c.one_line_error(RUN + ["--tracker", "kcf", "--mode", "frame", "--name", "kcf_identity", "--results", str(results)],
                     str(folder), "another configuration", "mode roi → frame", "--force")
    assert {p.name: p.read_bytes() for p in folder.iterdir()} == kept  # run.json not rewritten


def check_resume_other_tracker(c: Ctx):
    results = c.tmp / "results"
    assert main(RUN + ["--tracker", "kcf", "--results", str(results), "--name", "mine"]) == 0
    c.capsys.readouterr()
    c.one_line_error(RUN + ["--tracker", "csrt", "--results", str(results), "--name", "mine"],
                     "tracker kcf → csrt", "--force")


class _FileGamma:
    """A learned enhancer in miniature: its 'weights' file holds the gamma of its curve."""

    def __init__(self, weights: str):
        self.weights = weights
        gamma = float(Path(weights).read_text())
        self.lut = np.round((np.arange(256) / 255.0) ** gamma * 255).astype(np.uint8)

    def __call__(self, bgr):
        return cv2.LUT(bgr, self.lut)


def check_resume_other_enhancer_weights(c: Ctx):
    weights = c.tmp / "gamma.weights"
    weights.write_text("0.5")
    ENHANCERS.register("probe_file_gamma", _FileGamma)
    try:
        spec = RunSpec("kcf", "probe_file_gamma", mode="frame", enhancer_params={"weights": str(weights)})
        first = run(c.small, [spec], c.tmp / "results", progress=False)
        weights.write_text("0.8")  # retrained in place: same path, other weights
        with pytest.raises(ToolkitError, match="another configuration .*enhancer weights differ.*--force"):
            run(c.small, [spec], c.tmp / "results", progress=False)
        forced = run(c.small, [spec], c.tmp / "results", force=True, progress=False)
        assert forced.summary.done == len(c.small)
        assert json.loads((first[spec.run_name] / "run.json").read_text())["config"]["enhancer_weights"] == \
            __import__("hashlib").sha256(b"0.8").hexdigest()
    finally:
        ENHANCERS.unregister("probe_file_gamma")


def check_force_discards_other_configuration(c: Ctx):
    results = c.tmp / "results"
    run(c.small, [RunSpec("kcf", name="mine")], results, progress=False)
    folder = results / "rendered" / "mine"
    first, second = (s.name for s in c.small)
    run(c.small.select([first]), [RunSpec("csrt", name="mine")], results, force=True, progress=False)
    assert (folder / f"{first}.txt").exists()
    assert not (folder / f"{second}.txt").exists()  # kcf's boxes may not stay under a csrt run.json
    assert json.loads((folder / "run.json").read_text())["config"]["tracker"] == "csrt"


def check_results_without_record(c: Ctx):
    folder = c.tmp / "results" / "rendered" / "kcf_identity"
    folder.mkdir(parents=True)
    seq = c.small.sequences[0]
    (folder / f"{seq.name}.txt").write_text("".join("1,2,3,4\n" for _ in range(len(seq))))
    (folder / f"{seq.name}_time.txt").write_text("".join("0.0,0.0\n" for _ in range(len(seq))))
    with pytest.raises(ToolkitError, match="no record of the configuration"):
        run(c.small, [RunSpec("kcf")], c.tmp / "results", progress=False)


def _hold_lock(folder: Path) -> int:
    import fcntl

    folder.mkdir(parents=True, exist_ok=True)
    fd = os.open(folder / ".lock", os.O_RDWR | os.O_CREAT)
    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)  # what a running `toolkit run` holds
    return fd


def check_concurrent_writer(c: Ctx):
    folder = c.tmp / "results" / "rendered" / "kcf_identity"
    fd = _hold_lock(folder)
    try:
        c.one_line_error(RUN + ["--tracker", "kcf", "--results", str(c.tmp / "results")],
                         str(folder), "another toolkit process is writing to this run folder")
    finally:
        os.close(fd)
    assert sorted(p.name for p in folder.iterdir()) == [".lock"]  # nothing written, not even run.json


def check_ray_resume_other_configuration(c: Ctx):
    pytest.importorskip("ray")
    from toolkit.run.ray import RayExecutor

    run(c.small, [RunSpec("kcf", name="mine")], c.tmp / "results", progress=False)
    with pytest.raises(ToolkitError, match="tracker kcf → csrt"):
        run(c.small, [RunSpec("csrt", name="mine")], c.tmp / "results", progress=False, executor=RayExecutor())


def check_ray_concurrent_writer(c: Ctx):
    pytest.importorskip("ray")
    from toolkit.run.ray import RayExecutor

    fd = _hold_lock(c.tmp / "results" / "rendered" / "kcf_identity")
    try:
        with pytest.raises(ToolkitError, match="another toolkit process"):
            run(c.small, [RunSpec("kcf")], c.tmp / "results", progress=False, executor=RayExecutor())
    finally:
        os.close(fd)


# -- the Ray node's weights cache -------------------------------------------------------------------
def _node(c: Ctx) -> Path:
    import tempfile

    node = c.tmp / "node"
    node.mkdir()
    c.monkeypatch.setattr(tempfile, "tempdir", str(node))  # the node's temporary folder
    return node


def check_ray_cache_planted_file(c: Ctx):
    from toolkit.run.ray import ShippedFiles

    _node(c)
    real = c.tmp / "model.pth"
    real.write_bytes(b"the real weights \x00\x01")
    shipped = ShippedFiles.pack(str(real))
    path = Path(shipped.materialise())
    path.write_bytes(b"X" * real.stat().st_size)  # planted: same size, the predictable name
    assert Path(shipped.materialise()).read_bytes() == real.read_bytes()


def check_ray_cache_private(c: Ctx):
    from toolkit.run.ray import ShippedFiles

    node = _node(c)
    real = c.tmp / "model.pth"
    real.write_bytes(b"weights")
    path = Path(ShippedFiles.pack(str(real)).materialise())
    top = node / path.relative_to(node).parts[0]  # the folder the toolkit made in the node's tmp
    assert top.stat().st_mode & 0o777 == 0o700


# -- killed and stopped runs ------------------------------------------------------------------------
def _workers_of(pid: int) -> list[int]:
    """Pool workers (multiprocessing spawn children) of process ``pid``, from /proc."""
    found = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            stat = Path(f"/proc/{entry}/stat").read_text()
            cmdline = Path(f"/proc/{entry}/cmdline").read_bytes()
        except OSError:
            continue
        if int(stat.rsplit(")", 1)[1].split()[1]) == pid and b"spawn_main" in cmdline:
            found.append(int(entry))
    return found


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def _signal_pool_run(c: Ctx, signum: int):
    """Start `toolkit run --workers 2`, send ``signum`` to it once both workers run, and return its
    exit code, its stderr, the workers still alive 3 s after it exited, and the run folder."""
    if not Path("/proc/self/stat").exists():
        pytest.skip("needs /proc to find the worker processes")
    results = c.tmp / "results"
    cmd = [sys.executable, "-m", "toolkit", "run", "--tracker", "csrt", "--dataset", "rendered", "--workers", "2",
           "--results", str(results), "--no-progress"]
    proc = subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    workers = []
    try:
        deadline = time.time() + 120
        while len(workers) < 2 and time.time() < deadline and proc.poll() is None:
            time.sleep(0.1)
            workers = _workers_of(proc.pid)
        assert len(workers) == 2, "the pool should have started"
        time.sleep(0.5)  # into their first job
        proc.send_signal(signum)
        _, err = proc.communicate(timeout=60)
        deadline = time.time() + 3  # workers that die with their parent are gone well within this
        while any(_alive(p) for p in workers) and time.time() < deadline:
            time.sleep(0.1)
        alive = [p for p in workers if _alive(p)]
    finally:
        proc.kill()
        for pid in workers:  # before the fix they outlive the test
            try:
                os.kill(pid, signal.SIGKILL)
            except OSError:
                pass
    return proc.returncode, err, alive, results / "rendered" / "csrt_identity"


def _nothing_partial(folder: Path) -> None:
    assert not list(folder.glob(".*.tmp"))
    for result in folder.glob("render??.txt"):
        assert len(read_boxes(result)) == 60


def check_kill9_parent_kills_workers(c: Ctx):
    code, _, alive, folder = _signal_pool_run(c, signal.SIGKILL)
    assert code == -signal.SIGKILL and alive == []


def check_sigterm_stops_cleanly(c: Ctx):
    code, err, alive, folder = _signal_pool_run(c, signal.SIGTERM)
    assert alive == [] and code == 128 + signal.SIGTERM
    assert err.count("\n") == 1 and "stopped by SIGTERM" in err, err
    _nothing_partial(folder)


def check_kill9_rerun_byte_identical(c: Ctx):
    # kcf: about a second per sequence here, while the kill lands within 0.1 s of the first result
    cmd = [sys.executable, "-m", "toolkit", "run", "--tracker", "kcf", "--dataset", "rendered", "--results",
           str(c.tmp / "killed"), "--no-progress"]
    folder = c.tmp / "killed" / "rendered" / "kcf_identity"
    assert_killed_run_resumes(cmd, folder, timeout=120)
    reference = run(create_dataset("rendered"), [RunSpec("kcf")], c.tmp / "whole", progress=False)["kcf_identity"]
    for result in sorted(reference.glob("render??.txt")):
        assert (folder / result.name).read_bytes() == result.read_bytes(), result.name


# -- single-process runs stopped by a signal inside numba (LIME's solver) -------------------------
NIGHT_SEQUENCES = {"a": 3, "b": 16}  # frames; the signal lands in b, after a's results are written


@pytest.fixture(scope="module")
def lime_night(tmp_path_factory):
    """Night frames (320×240) where LIME's numba solver takes most of each frame's tens of ms: a
    data_seq/ + anno/ root of two sequences, and the uninterrupted results a stopped command is held to."""
    from datasets.rendered import render_moving_target
    from toolkit.core.io import format_boxes

    root = tmp_path_factory.mktemp("lime_night")
    for seed, (name, frames) in enumerate(NIGHT_SEQUENCES.items()):
        images, boxes = render_moving_target(seed, frames, night=True)
        (root / "data_seq" / name).mkdir(parents=True)
        for k, image in enumerate(images, start=1):
            cv2.imwrite(str(root / "data_seq" / name / f"{k:06d}.png"), image)
        (root / "anno").mkdir(exist_ok=True)
        (root / "anno" / f"{name}.txt").write_text(format_boxes(boxes))
    run(create_dataset("uavdark135", root=root), [RunSpec("kcf", "lime", mode="frame")], root / "ref", progress=False)
    assert main(["enhance", str(root / "data_seq" / "b"), "--enhancer", "lime", "--out", str(root / "ref_png"),
                 "--no-progress"]) == 0
    return root


def _signal_argv(command: str, root: Path, out: Path) -> list[str]:
    return {
        "run": ["run", "--tracker", "kcf", "--enhancer", "lime", "--mode", "frame", "--workers", "1",
                "--dataset", "uavdark135", "--root", str(root), "--results", str(out), "--no-progress"],
        "enhance": ["enhance", str(root / "data_seq" / "b"), "--enhancer", "lime", "--out", str(out), "--no-progress"],
        "track": ["track", "--video", str(root / "data_seq" / "b"), "--tracker", "kcf", "--enhancer", "lime",
                  "--mode", "frame", "--init", ",".join(read_boxes(root / "anno" / "b.txt")[0].astype(int).astype(str)),
                  "--out", str(out)],
    }[command]


def _first_output(command: str, out: Path) -> bool:
    """The command is into its frames: a first result written (run: sequence a; enhance: an image),
    or track's first annotated frame in its temporary video."""
    pattern = {"run": "*/kcf_lime/a.txt", "enhance": "*.png", "track": ".annotated.tmp.mp4"}[command]
    return bool(list(out.glob(pattern)))


def check_signal_stops_single_process(command: str, signum: int, c: Ctx):
    root = c.request.getfixturevalue("lime_night")
    out = c.tmp / "out"
    argv = _signal_argv(command, root, out)
    env = dict(os.environ, NUMBA_NUM_THREADS="1")  # as this process's numba: no two pools spinning on two cores
    proc = subprocess.Popen([sys.executable, "-m", "toolkit", *argv], cwd=REPO, env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.time() + 60
        while not _first_output(command, out) and proc.poll() is None and time.time() < deadline:
            time.sleep(0.01)
        assert proc.poll() is None, "the signal should land while the command is in its frames"
        proc.send_signal(signum)  # the next frame is in LIME's solver, as nearly all of each frame is
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 128 + signum, err[-2000:]
    name = signal.Signals(signum).name
    assert err.startswith(f"toolkit: stopped by {name}") and err.count("\n") == 1, err[-2000:]
    assert not [p for p in out.rglob(".*") if p.is_file() and "tmp" in p.name]  # no stray temporaries
    if command == "run":
        folder, reference = out / "uavdark135" / "kcf_lime", root / "ref" / "uavdark135" / "kcf_lime"
        assert (folder / "a.txt").read_bytes() == (reference / "a.txt").read_bytes()
        assert not (folder / "b.txt").exists() and not (folder / "b_time.txt").exists()  # stopped inside b
        assert main(argv) == 0  # the rerun resumes: b alone, to the uninterrupted run's bytes
        for result in ("a.txt", "b.txt"):
            assert (folder / result).read_bytes() == (reference / result).read_bytes(), result
    elif command == "enhance":
        written = sorted(p.name for p in out.glob("*.png"))
        assert 1 <= len(written) < NIGHT_SEQUENCES["b"], written
        for png in written:  # every image there is whole: the uninterrupted command's bytes
            assert (out / png).read_bytes() == (root / "ref_png" / png).read_bytes(), png
    else:
        assert not out.exists()  # track keeps nothing of a stopped pass, and removes the --out it made


def check_signal_held_to_safe_point(c: Ctx):
    from toolkit.core.signals import Interrupted, safe_point, signals_held, stop_on_signals

    before = signal.getsignal(signal.SIGTERM)
    reached = []
    with pytest.raises(Interrupted) as stop:
        with stop_on_signals("what was kept"):
            with signals_held():
                os.kill(os.getpid(), signal.SIGTERM)  # its handler runs here, as it would inside a kernel
                reached.append("the frame's work")
                safe_point()
                reached.append("the next frame")
    assert reached == ["the frame's work"]
    assert stop.value.exit_code == 143 and stop.value.note == "what was kept"
    assert signal.getsignal(signal.SIGTERM) is before


def _signal_rows() -> list[Case]:
    before = {"run": "SystemError traceback from numba's dispatcher (exit 1)",
              "enhance": "SIGTERM: killed silently (-15); SIGINT: SystemError traceback (exit 1)",
              "track": "SIGTERM: killed (-15), .annotated.tmp.mp4 left; SIGINT: SystemError traceback (exit 1)"}
    after = {"run": "one line, a's results kept, b absent, rerun byte-identical",
             "enhance": "one line, every PNG written is whole", "track": "one line, --out removed"}
    return [Case(f"{signum.name.lower()}-{command}-single-process",
                 f"{signum.name} of `{command}` (one process, kcf + lime) inside LIME's numba solver",
                 before[command], f"exit {128 + signum}, {after[command]}",
                 functools.partial(check_signal_stops_single_process, command, signum))
            for command in ("run", "enhance", "track") for signum in (signal.SIGTERM, signal.SIGINT)] + [
        Case("signal-held-to-safe-point", "SIGTERM inside a held block (in this process)",
             "raised where the handler ran (inside numba: SystemError)",
             "held to the next safe_point, then Interrupted (exit 143); handlers restored",
             check_signal_held_to_safe_point)]


CASES = [
    Case("name-dotdot", "run --name ../../x", "wrote RESULTS/../x/<dataset>/…", "one-line error, nothing written",
         check_name_dotdot),
    Case("name-absolute", "run --name /abs/folder", "wrote into /abs/folder, deleted its .*.tmp files",
         "one-line error, nothing touched", check_name_absolute),
    Case("foreign-tmp", "a .notes.tmp of the user's in a run folder", "deleted", "kept; only the toolkit's own "
         "stale temporaries are removed", check_foreign_temporaries_kept),
    Case("sequence-dotdot", "sequence named ../../../x", "result files written outside --results",
         "one-line error naming the sequence", check_sequence_name_dotdot),
    Case("plugin-dotdot", "a plug-in registered as ../../../x", "run folder outside --results",
         "one-line error naming the tracker", check_plugin_name_dotdot),
    Case("plot-attributes-json", "attributes.json attribute ../../../x", "plot .png/.pdf written outside --out",
         "every plot under --out (or a one-line error)", check_plot_attribute_json),
    Case("plot-pysot-json", "pysot dataset JSON attr ../../../x", "plot .png/.pdf written outside --out",
         "every plot under --out (or a one-line error)", check_plot_pysot_json),
    Case("plot-attribute-dots", "attributes A.B, A.C, x/y", "A.B and A.C both plotted to success_A.png",
         "one file per attribute", check_plot_attribute_with_dot),
    Case("resume-other-mode", "rerun into a run folder with another --mode", "finished sequences skipped, "
         "run.json rewritten (wrong attribution)", "one-line error suggesting --force", check_resume_other_mode),
    Case("resume-other-tracker", "rerun --name X with another tracker", "kcf's boxes kept under csrt's run.json",
         "one-line error suggesting --force", check_resume_other_tracker),
    Case("resume-other-weights", "enhancer weights retrained in place", "old results kept",
         "error; --force starts over; run.json records the weights' sha256", check_resume_other_enhancer_weights),
    Case("force-discards", "--force with another configuration on a subset", "results of the old configuration "
         "left for the other sequences", "the folder's old results discarded", check_force_discards_other_configuration),
    Case("results-without-record", "result files, no run.json", "kept as if this run's", "error suggesting --force",
         check_results_without_record),
    Case("concurrent-writer", "a second run while one writes the folder", "both wrote; run.json of one, boxes of "
         "the other", "one-line error naming the folder", check_concurrent_writer),
    Case("ray-resume-other-config", "--executor ray into a folder of another configuration", "skipped, rewrote "
         "run.json", "same error as local", check_ray_resume_other_configuration),
    Case("ray-concurrent-writer", "--executor ray while another run writes the folder", "both wrote",
         "same error as local", check_ray_concurrent_writer),
    Case("ray-cache-planted", "planted same-size file at the node's weights path", "planted file loaded",
         "digest checked, real weights rewritten", check_ray_cache_planted_file),
    Case("ray-cache-private", "the node's weights folder", "/tmp/toolkit-ray, mode 0755, shared by all users",
         "per user, mode 0700", check_ray_cache_private),
    Case("kill9-workers", "kill -9 of `run --workers 2`", "workers orphaned, still computing",
         "workers die with the parent", check_kill9_parent_kills_workers),
    Case("sigterm", "SIGTERM of `run --workers 2`", "parent died silently (-15), workers orphaned",
         "exit 143, one line, workers stopped, nothing partial", check_sigterm_stops_cleanly),
    Case("kill9-rerun-identical", "kill -9, then rerun (kept)", "byte-identical", "byte-identical",
         check_kill9_rerun_byte_identical),
    *_signal_rows(),
]


@pytest.fixture(scope="module")
def small():
    return create_dataset("rendered", sequences=2, frames=20)


@pytest.mark.parametrize("case", CASES, ids=[case.id for case in CASES])
def test_probe(case, tmp_path, capsys, monkeypatch, small, request):
    case.check(Ctx(tmp_path, capsys, monkeypatch, small, request))
