"""One-pass evaluation (OPE) runner: every tracker × enhancer combination on every sequence.

The tracker is initialised on frame 0 with the ground-truth box and tracks every later frame; the
enhancer reaches it by one of three integration modes (``patch``: the tracker enhances its own
crops; ``roi``: the runner enhances a square window of side k·√(w·h) around the previous box;
``frame``: the whole frame). Results are written as ``RESULTS/<dataset>/<run>/<seq>.txt`` (pysot's
``x,y,w,h`` rows) and ``<seq>_time.txt`` (enhancer and tracker seconds per frame), each atomically,
so an interrupted run resumes where it stopped. Workers are separate processes; each job builds
its own tracker and enhancer from names and parameters, so results do not depend on ``--workers``.

A run folder belongs to one configuration: ``run.json`` records a digest of everything that
determines the boxes (plug-ins, their parameters, the content of their weights, mode, window,
dataset), resuming under another configuration is refused (``force`` discards the old results), and
a lock file keeps a second process out while one writes. Every name that becomes a path (dataset,
run, sequence) must be a single path component, so every write stays under the results folder.

:func:`run` = :func:`plan_run` (checks, run.json, the jobs left after resuming) + an executor that
runs the jobs (:class:`LocalExecutor` here, :class:`toolkit.ray_executor.RayExecutor` on Ray) + this
process writing every result file as each job comes back.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import multiprocessing
import os
import platform
import re
import signal
import sys
import threading
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from datasets.base import Dataset, Sequence
from toolkit import __version__
from toolkit.core.errors import ToolkitError
from toolkit.core.io import atomic_write_text, format_boxes, read_boxes, safe_component
from toolkit.core.registry import create_enhancer, create_tracker
from trackers.base import check_init_box

MODES = ("patch", "roi", "frame")
#: plug-in parameters that name files or folders: recorded by content, shipped by content to Ray tasks
FILE_PARAMS = ("weights", "onnx_model")
ROI_SCALE = 4.0  # window side = k·sqrt(w·h); k = 4 is close to the search area of Siamese trackers


@dataclass(frozen=True)
class RunSpec:
    """What one run is: plug-in names, their parameters, and the integration mode."""

    tracker: str
    enhancer: str = "identity"
    mode: Optional[str] = None  # None: patch if the tracker supports it, else roi
    tracker_params: dict = field(default_factory=dict)
    enhancer_params: dict = field(default_factory=dict)
    name: Optional[str] = None
    roi_scale: float = ROI_SCALE
    roi_feather: float = 0.0  # share of the window side over which the enhanced window fades into the frame

    @property
    def run_name(self) -> str:
        return self.name or f"{self.tracker}_{self.enhancer}"


@dataclass
class SequenceResult:
    boxes: np.ndarray  # frames × 4
    enhancer_seconds: np.ndarray  # frames
    tracker_seconds: np.ndarray  # frames


class _TimedEnhancer:
    """Wraps an enhancer handed to a tracker in patch mode, so its time is booked as enhancer time."""

    def __init__(self, enhancer):
        self.enhancer = enhancer
        self.seconds = 0.0

    def __call__(self, image):
        start = time.perf_counter()
        try:
            return self.enhancer(image)
        finally:
            self.seconds += time.perf_counter() - start

    def enhance_tensor(self, tensor):
        start = time.perf_counter()
        try:
            return self.enhancer.enhance_tensor(tensor)
        finally:
            self.seconds += time.perf_counter() - start

    def __getattr__(self, item):
        return getattr(self.enhancer, item)


def resolve_mode(spec: RunSpec, tracker) -> str:
    if not spec.roi_scale > 0:
        raise ToolkitError(f"--roi-scale must be positive, got {spec.roi_scale:g}")
    if not 0 <= spec.roi_feather <= 0.5:
        raise ToolkitError(f"--roi-feather must lie in [0, 0.5], got {spec.roi_feather:g}")
    if spec.mode is None:
        return "patch" if tracker.supports_patch else "roi"
    if spec.mode not in MODES:
        raise ToolkitError(f"unknown mode {spec.mode!r} (choose from {', '.join(MODES)})")
    if spec.mode == "patch" and not tracker.supports_patch:
        raise ToolkitError(
            f"tracker {spec.tracker} does not crop its own patches, so --mode patch is impossible; use roi or frame"
        )
    return spec.mode


def roi_window(box, frame_shape, scale: float = ROI_SCALE) -> tuple[int, int, int, int]:
    """Square window of side scale·√(w·h) centred on ``box``, clipped to the frame: (x0, y0, x1, y1)."""
    height, width = frame_shape[:2]
    x, y, w, h = box
    if not np.isfinite([x, y, w, h]).all() or w <= 0 or h <= 0:
        return 0, 0, width, height
    side = scale * math.sqrt(w * h)
    cx, cy = x + w / 2, y + h / 2
    x0, y0 = int(max(0, math.floor(cx - side / 2))), int(max(0, math.floor(cy - side / 2)))
    x1, y1 = int(min(width, math.ceil(cx + side / 2))), int(min(height, math.ceil(cy + side / 2)))
    if x1 <= x0 or y1 <= y0:
        return 0, 0, width, height
    return x0, y0, x1, y1


def feather_ramp(n: int, ramp: float, fade_start: bool, fade_end: bool) -> np.ndarray:
    """Weights along one side of the window: 1 inside, falling linearly to 0 over ``ramp`` pixels at
    each end that lies inside the frame (an end at the frame border has nothing to blend into)."""
    centres = np.arange(n) + 0.5
    weights = np.ones(n)
    if ramp > 0 and fade_start:
        weights = np.minimum(weights, centres / ramp)
    if ramp > 0 and fade_end:
        weights = np.minimum(weights, (n - centres) / ramp)
    return np.clip(weights, 0.0, 1.0)


def feather_blend(original: np.ndarray, enhanced: np.ndarray, window, frame_shape, feather: float) -> np.ndarray:
    """``enhanced`` faded into ``original`` towards the window's edges, so no bright/dark step is left
    in the frame for the tracker to lock onto; ``feather`` is the ramp width as a share of the side."""
    x0, y0, x1, y1 = window
    height, width = frame_shape[:2]
    side = max(x1 - x0, y1 - y0)
    rows = feather_ramp(y1 - y0, feather * side, y0 > 0, y1 < height)
    cols = feather_ramp(x1 - x0, feather * side, x0 > 0, x1 < width)
    mask = (rows[:, None] * cols[None, :])[..., None]
    blended = original + mask * (enhanced.astype(np.float64) - original)
    return np.rint(blended).astype(np.uint8)


def build_plugins(spec: RunSpec):
    tracker = create_tracker(spec.tracker, **spec.tracker_params)
    enhancer = create_enhancer(spec.enhancer, **spec.enhancer_params)
    return tracker, enhancer, resolve_mode(spec, tracker)


def track_sequence(spec: RunSpec, sequence: Sequence, on_frame: Optional[Callable[[], None]] = None) -> SequenceResult:
    """Run one tracker/enhancer pair over one sequence (OPE: init on frame 0's ground truth)."""
    return track_sequence_group([spec], sequence, on_frame)[0]


def track_sequence_group(specs: list[RunSpec], sequence: Sequence,
                         on_frame: Optional[Callable[[], None]] = None) -> list[SequenceResult]:
    """Several runs over one pass of the sequence's frames.

    Runs in ``frame`` mode with the same enhancer share one enhancement per frame (it does not depend
    on the tracker); each run's enhancer time is still that full enhancement, as if it ran alone.
    ``roi`` and ``patch`` runs go one per group, since their enhancement depends on the tracker.
    """
    stepper = GroupStepper(specs)
    n = len(sequence)
    if n == 0:
        raise ToolkitError(f"sequence {sequence.name} has no frames")
    stepper.init_box = tuple(float(v) for v in sequence.ground_truth[0])
    results = [SequenceResult(np.zeros((n, 4)), np.zeros(n), np.zeros(n)) for _ in specs]
    for index, frame in enumerate(sequence.frames()):
        if index >= n:
            break
        for k, step in enumerate(stepper.step(frame, index)):
            results[k].enhancer_seconds[index] = step.enhancer_seconds
            results[k].tracker_seconds[index] = step.tracker_seconds
            results[k].boxes[index] = step.box
        if on_frame is not None:
            on_frame()
    return results


@dataclass
class StepResult:
    box: tuple  # x, y, w, h
    enhancer_seconds: float
    tracker_seconds: float
    view: Optional[np.ndarray] = None  # what the tracker saw (enhanced in roi/frame mode)


class GroupStepper:
    """The per-frame body of a run: builds the plug-ins of ``specs`` and steps them one frame at a time.

    ``step(frame, 0)`` initialises every tracker on ``init_box``; later indices track. ``toolkit run``
    (through :func:`track_sequence_group`) and ``toolkit track`` both go through here, so a video and a
    benchmark sequence with the same frames give the same boxes.
    """

    def __init__(self, specs: list[RunSpec], init_box=None):
        self.specs = list(specs)
        self.plugins = [build_plugins(spec) for spec in self.specs]
        self.modes = {mode for _, _, mode in self.plugins}
        if len(self.specs) > 1 and (self.modes != {"frame"}
                                    or len({(s.enhancer, _params_key(s)) for s in self.specs}) > 1):
            raise AssertionError("only frame-mode runs of one enhancer share a pass")
        self.init_box = None if init_box is None else tuple(float(v) for v in init_box)
        self.timed = [_TimedEnhancer(enhancer) for _, enhancer, _ in self.plugins]
        for (tracker, _, mode), t in zip(self.plugins, self.timed):
            if mode == "patch":
                tracker.set_enhancer(t)
        self.previous = [self.init_box] * len(self.specs)

    def step(self, frame: np.ndarray, index: int) -> list[StepResult]:
        init_box = self.init_box
        if index == 0:
            if init_box is None:
                raise ToolkitError("no initial box to start tracking from")
            check_init_box(init_box, frame.shape)
            self.previous = [init_box] * len(self.specs)
        plugins, timed, specs, modes, previous = self.plugins, self.timed, self.specs, self.modes, self.previous
        out = []
        shared, shared_seconds = None, 0.0
        if "frame" in modes:
            start = time.perf_counter()
            shared = plugins[0][1](frame)
            shared_seconds = time.perf_counter() - start
        for k, ((tracker, enhancer, mode), t, spec) in enumerate(zip(plugins, timed, specs)):
            start = time.perf_counter()
            if mode == "frame":
                view = shared
            elif mode == "roi":
                x0, y0, x1, y1 = roi_window(previous[k], frame.shape, spec.roi_scale)
                view = frame.copy()  # the sequence's frame stays untouched
                window = np.ascontiguousarray(frame[y0:y1, x0:x1])
                lit = enhancer(window)
                if spec.roi_feather > 0:
                    lit = feather_blend(window, lit, (x0, y0, x1, y1), frame.shape, spec.roi_feather)
                view[y0:y1, x0:x1] = lit
            else:
                view = frame
            enhancer_seconds = time.perf_counter() - start + (shared_seconds if mode == "frame" else 0.0)
            t.seconds = 0.0
            start = time.perf_counter()
            if index == 0:
                tracker.init(view, init_box)
                box = init_box
            else:
                box = tracker.track(view)
            elapsed = time.perf_counter() - start
            out.append(StepResult(box, enhancer_seconds + t.seconds, elapsed - t.seconds, view))
            previous[k] = tuple(float(v) for v in box)
        return out


def _params_key(spec: RunSpec) -> str:
    return json.dumps(spec.enhancer_params, sort_keys=True, default=str)


def group_specs(specs: list[RunSpec], modes: list[str]) -> list[list[RunSpec]]:
    """Frame-mode runs of the same enhancer and parameters share a pass; every other run goes alone."""
    groups: dict = {}
    for i, (spec, mode) in enumerate(zip(specs, modes)):
        key = ("frame", spec.enhancer, _params_key(spec)) if mode == "frame" else ("alone", i)
        groups.setdefault(key, []).append(spec)
    return list(groups.values())


# -- files -------------------------------------------------------------------------------------------
def run_dir(results: Path, dataset: Dataset, spec: RunSpec) -> Path:
    """``RESULTS/<dataset>/<run>``; a name that is not one path component is an error."""
    if spec.name is None:  # the default run name is made of the plug-in names
        safe_component(spec.tracker, "tracker")
        safe_component(spec.enhancer, "enhancer")
    return Path(results) / safe_component(dataset.name, "dataset") / safe_component(spec.run_name, "run")


def is_finished(folder: Path, sequence: Sequence) -> bool:
    """A sequence is finished when its result file exists with one row per frame (written last)."""
    result = folder / f"{sequence.name}.txt"
    if not result.exists() or not (folder / f"{sequence.name}_time.txt").exists():
        return False
    try:
        return len(read_boxes(result)) == len(sequence)
    except ToolkitError:
        return False


def write_result(folder: Path, sequence: Sequence, result: SequenceResult) -> None:
    safe_component(sequence.name, "sequence")
    times = "".join(f"{e!r},{t!r}\n" for e, t in zip(result.enhancer_seconds.tolist(), result.tracker_seconds.tolist()))
    atomic_write_text(folder / f"{sequence.name}_time.txt", times)
    atomic_write_text(folder / f"{sequence.name}.txt", format_boxes(result.boxes))  # the completion marker


def write_run_metadata(folder: Path, dataset: Dataset, spec: RunSpec, mode: str,
                       config: Optional[dict] = None) -> None:
    meta = {"tracker": spec.tracker, "enhancer": spec.enhancer, "mode": mode,
            "tracker_params": spec.tracker_params, "enhancer_params": spec.enhancer_params,
            "roi_scale": spec.roi_scale if mode == "roi" else None,
            "roi_feather": spec.roi_feather if mode == "roi" else None,
            "dataset": dataset.name, "root": str(dataset.root), "toolkit_version": __version__,
            "python": platform.python_version()}
    if config is not None:
        meta.update(config_digest=config_digest(config), config=config)
    atomic_write_text(folder / "run.json", json.dumps(meta, indent=2, default=str, allow_nan=False) + "\n")


#: the temporaries :func:`toolkit.core.io.atomic_write_bytes` leaves when killed while writing a result
#: file or run.json (mkstemp adds 8 characters); a ``.tmp`` file of another name is not ours to delete
_OWN_TEMPORARY = re.compile(r"\.(?:.+\.txt|run\.json)\.[A-Za-z0-9_]{8}\.tmp")


def _remove_stale_temporaries(folder: Path) -> None:
    """Called with the folder's lock held, so no other run is writing these right now."""
    for tmp in folder.glob(".*.tmp"):
        if _OWN_TEMPORARY.fullmatch(tmp.name) and tmp.is_file() and not tmp.is_symlink():
            tmp.unlink(missing_ok=True)


# -- what a run folder's boxes depend on --------------------------------------------------------------
def content_digest(path: str | os.PathLike) -> str:
    """sha256 of a file, or of a folder's files (names and contents, sorted; NanoTrack's two models)."""
    path = Path(path)

    def file_digest(file: Path) -> str:
        digest = hashlib.sha256()
        with open(file, "rb") as fh:
            for chunk in iter(lambda: fh.read(1 << 20), b""):
                digest.update(chunk)
        return digest.hexdigest()

    if not path.is_dir():
        return file_digest(path)
    digest = hashlib.sha256()
    for file in sorted(f for f in path.iterdir() if f.is_file()):
        digest.update(file.name.encode() + b"\0" + bytes.fromhex(file_digest(file)))
    return digest.hexdigest()


def run_config(dataset: Dataset, spec: RunSpec, mode: str, weights: dict[str, str],
               device: Optional[str] = None, digests: Optional[dict] = None) -> dict:
    """Everything that determines the boxes of a run, as JSON: files by content, not by where they lie.

    ``weights``: the file or folder each plug-in loaded (explicit or its default); ``device``: the one
    an executor gives plug-ins that take a ``device`` parameter and were given none (Ray with GPUs).
    The toolkit's version is left out on purpose: an upgrade does not invalidate every result.
    ``digests``: path → digest already computed in this planning (a grid shares its weights files).
    """
    from toolkit.core.registry import accepts_parameter

    digests = {} if digests is None else digests

    def digest_of(path) -> str:
        if str(path) not in digests:
            digests[str(path)] = content_digest(path)
        return digests[str(path)]

    config = {}
    for kind, name, params in (("tracker", spec.tracker, spec.tracker_params),
                               ("enhancer", spec.enhancer, spec.enhancer_params)):
        recorded = {}
        for key, value in sorted(params.items()):
            if key == "weights":
                continue  # recorded by content below
            if key in FILE_PARAMS and value is not None and Path(value).exists():
                value = {"sha256": digest_of(value)}
            recorded[key] = value
        if device is not None and "device" not in params and accepts_parameter(kind, name, "device", unreadable=False):
            recorded["device"] = device
        config[kind] = name
        config[f"{kind}_params"] = recorded
        config[f"{kind}_weights"] = digest_of(weights[kind]) if weights.get(kind) else None
    config["mode"] = mode
    config["roi_scale"] = spec.roi_scale if mode == "roi" else None
    config["roi_feather"] = spec.roi_feather if mode == "roi" else None
    config["dataset"] = dataset.name
    # the data itself: another root of the same dataset holds other frames under the same names
    config["dataset_root"] = str(Path(dataset.root).resolve()) if dataset.root is not None else None
    return json.loads(json.dumps(config, default=str, allow_nan=False))  # as it reads back from run.json


def config_digest(config: dict) -> str:
    return hashlib.sha256(json.dumps(config, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


_CONFIG_WORDS = {"tracker_params": "tracker parameters", "enhancer_params": "enhancer parameters",
                 "tracker_weights": "tracker weights", "enhancer_weights": "enhancer weights",
                 "roi_scale": "--roi-scale", "roi_feather": "--roi-feather", "dataset_root": "dataset root"}


def _differences(old: dict, new: dict) -> str:
    shown = []
    for key in new:
        if key.startswith("roi_") and old.get("mode") != new["mode"]:
            continue  # they apply in roi mode only: the mode says it
        if old.get(key) != new[key]:
            word = _CONFIG_WORDS.get(key, key)
            if key.endswith(("_params", "_weights")) or key == "dataset_root":
                shown.append(f"{word} differ" if word.endswith("s") else f"{word} differs")
            else:
                shown.append(f"{word} {old.get(key)} → {new[key]}")
    return "; ".join(shown) or "the record differs"


def _result_files(folder: Path) -> list[Path]:
    return [f for f in folder.glob("*.txt") if f.is_file() or f.is_symlink()]


def claim_run_folder(folder: Path, config: dict, force: bool) -> None:
    """Make ``folder`` (locked by this process) belong to ``config``.

    Results of another configuration, or results without a record of theirs, are refused, since
    resuming would mix them with new ones under a run.json they do not match; with ``force`` they are
    discarded and the run starts over.
    """
    results = _result_files(folder)
    if not results:
        return
    old = None
    try:
        meta = json.loads((folder / "run.json").read_text(encoding="utf-8"))
        if isinstance(meta, dict) and meta.get("config_digest") and isinstance(meta.get("config"), dict):
            old = meta
    except (OSError, ValueError):
        pass
    if old is not None and old["config_digest"] == config_digest(config):
        return
    if not force:
        why = (f"results of another configuration ({_differences(old['config'], config)})" if old is not None else
               "results with no record of the configuration that made them (no run.json, or one written by an "
               "older toolkit)")
        raise ToolkitError(f"run folder holds {why}: use --force to discard them and start over, or "
                           f"--results/--name for another folder", folder)
    for file in results:
        file.unlink(missing_ok=True)


class RunLock:
    """An exclusive, non-blocking ``flock`` on ``<run folder>/.lock``, held while this process writes there.

    The kernel drops it when the process dies (even by SIGKILL), so no stale lock is ever left behind.
    """

    def __init__(self, folder: Path):
        self.folder, self.fd = folder, None
        try:
            import fcntl
        except ImportError:  # not POSIX: no exclusion, as before
            return
        fd = os.open(folder / ".lock", os.O_RDWR | os.O_CREAT | getattr(os, "O_CLOEXEC", 0)
                     | getattr(os, "O_NOFOLLOW", 0), 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            raise ToolkitError("another toolkit process is writing to this run folder (it holds .lock); "
                               "wait for it to finish, or use --results/--name for another folder", folder) from None
        self.fd = fd

    def release(self) -> None:
        if self.fd is not None:
            os.close(self.fd)  # closing the descriptor releases the flock
            self.fd = None


#: read by torch, MKL, OpenBLAS and numba when they load; set before any of them is imported
THREAD_VARIABLES = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMBA_NUM_THREADS")


def _init_worker(parent: Optional[int] = None) -> None:
    """One sequence per process: threads would only fight over the cores (torch reads these at import).

    With ``parent`` (the runner's pid) the worker dies with it: killed (even by SIGKILL) or gone, it
    leaves no orphan computing on. Ctrl-C reaches the whole process group; the parent alone handles it
    and stops the workers, so they ignore SIGINT.
    """
    set_thread_count(1)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if parent is not None:
        _die_with_parent(parent)


PR_SET_PDEATHSIG = 1  # <linux/prctl.h>
PARENT_POLL_SECONDS = 0.5


def _die_with_parent(parent: int) -> None:
    """Linux: the kernel sends SIGKILL when the parent dies (prctl PR_SET_PDEATHSIG); elsewhere, and as a
    fallback, a thread polls the parent pid."""
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent:  # died before prctl took effect
        os._exit(1)
    threading.Thread(target=_watch_parent, args=(parent,), name="toolkit-parent-watch", daemon=True).start()


def _watch_parent(parent: int) -> None:
    while os.getppid() == parent:
        time.sleep(PARENT_POLL_SECONDS)
    os._exit(1)


class Interrupted(KeyboardInterrupt):
    """A run stopped by a signal; finished sequences are written, nothing partial is left."""

    def __init__(self, signum: int):
        self.signum = signum
        self.signame = signal.Signals(signum).name
        super().__init__(self.signame)


@contextlib.contextmanager
def stop_on_signals(signums=(signal.SIGTERM, signal.SIGHUP)):
    """Turn ``signums`` into :class:`Interrupted` in the main thread, so a run unwinds as on Ctrl-C:
    the pool's workers are stopped, a result being written is removed whole (atomic writes), and
    locks are released. Only the first signal interrupts; later ones, during that cleanup, are ignored.
    Does nothing outside the main thread (signal handlers can only be set there)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    fired = []

    def handler(signum, frame):
        if fired:
            return
        fired.append(signum)
        raise Interrupted(signum)

    previous = {s: signal.signal(s, handler) for s in signums}
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


def set_thread_count(threads: int) -> None:
    """Let every numeric library in this process use ``threads`` threads (call before torch loads)."""
    import os

    import cv2

    for variable in THREAD_VARIABLES:
        os.environ[variable] = str(threads)
    cv2.setNumThreads(threads)
    _set_numba_threads(threads)


def _set_numba_threads(threads: int) -> None:
    """Once numba has loaded, NUMBA_NUM_THREADS must keep the value it loaded with: kernels from its
    cache start the thread pool with that many threads, and at its next configuration reload (before
    any compilation) it refuses to see the variable changed. So restore the variable and use fewer
    of the pool's threads instead (``numba.set_num_threads``, per calling thread)."""
    import os
    import sys

    numba = sys.modules.get("numba")
    if numba is None:  # it will read the variable when it loads
        return
    loaded = numba.config.NUMBA_NUM_THREADS
    os.environ["NUMBA_NUM_THREADS"] = str(loaded)
    numba.set_num_threads(max(1, min(threads, loaded)))


def _job(specs: list[RunSpec], sequence: Sequence) -> tuple[str, list[SequenceResult]]:
    return sequence.name, track_sequence_group(specs, sequence)


# -- planning ----------------------------------------------------------------------------------------
@dataclass
class Job:
    """One unit of work: the runs of one group still to do on one sequence (one process or Ray task)."""

    sequence: Sequence
    specs: list[RunSpec]

    @property
    def frames(self) -> int:
        """Frames tracked, counted once per run (a shared frame-mode pass counts once for each tracker)."""
        return len(self.sequence) * len(self.specs)


@dataclass
class JobFailure:
    sequence: str
    runs: list[str]
    error: str

    def __str__(self) -> str:
        return f"{self.sequence} ({', '.join(self.runs)}): {self.error}"


@dataclass
class Plan:
    """What a run will do: result folders (with run.json written), the jobs left, what was already done."""

    dataset: Dataset
    specs: list[RunSpec]
    modes: dict[str, str]  # run name → integration mode
    folders: dict[str, Path]
    groups: list[tuple[list[RunSpec], list[Job]]]  # runs sharing a pass, and their jobs in dataset order
    skipped: int  # (run, sequence) pairs finished by an earlier run
    #: run name → {"tracker"/"enhancer": the weights file or folder the plug-in loaded}, explicit or
    #: found by default; an executor without a shared file system ships these to its workers
    weights: dict[str, dict[str, str]]
    #: the run folders' locks, held from planning until :meth:`close` (``run`` calls it at the end)
    locks: list[RunLock] = field(default_factory=list)

    def close(self) -> None:
        for lock in self.locks:
            lock.release()
        self.locks = []

    @property
    def jobs(self) -> list[Job]:
        return [job for _, jobs in self.groups for job in jobs]

    @property
    def frames(self) -> int:
        return sum(job.frames for job in self.jobs)

    def describe_done(self) -> str:
        return f" ({self.skipped} done)" if self.skipped else ""


def _loaded_weights(plugin, params: dict) -> Optional[str]:
    """The weights path a plug-in loaded (its ``weights`` attribute), if it is a file or folder here."""
    path = params.get("weights") or getattr(plugin, "weights", None)
    if isinstance(path, (str, Path)) and Path(path).exists():
        return str(path)
    return None


def plan_run(dataset: Dataset, specs: list[RunSpec], results: Path, force: bool = False, workers: int = 1,
             progress: bool = True, device: Optional[str] = None) -> Plan:
    """Check every spec, lock and claim the run folders, write run.json, prepare the frames, and list the
    jobs still to do. The returned plan holds the folders' locks until its :meth:`Plan.close`.

    ``force``: re-run finished sequences, and discard results of another configuration (else an error).
    ``device``: what the executor gives plug-ins with a ``device`` parameter left unset (see run_config).
    """
    names = [s.run_name for s in specs]
    if len(set(names)) != len(names):
        raise ToolkitError(f"two runs would write to the same folder: {names}")
    for sequence in dataset:
        safe_component(sequence.name, "sequence")
    targets = {spec.run_name: run_dir(results, dataset, spec) for spec in specs}
    modes, weights = {}, {}
    for spec in specs:  # fail fast, before any work, on unknown names, bad parameters or an impossible mode
        tracker, enhancer, mode = build_plugins(spec)
        modes[spec.run_name] = mode
        found = {"tracker": _loaded_weights(tracker, spec.tracker_params),
                 "enhancer": _loaded_weights(enhancer, spec.enhancer_params)}
        weights[spec.run_name] = {kind: path for kind, path in found.items() if path}
    locks, digests = [], {}
    try:
        for spec in specs:  # before rendering, so a refused folder is refused at once
            folder = targets[spec.run_name]
            folder.mkdir(parents=True, exist_ok=True)
            locks.append(RunLock(folder))
            config = run_config(dataset, spec, modes[spec.run_name], weights[spec.run_name], device, digests)
            claim_run_folder(folder, config, force)
            _remove_stale_temporaries(folder)
            write_run_metadata(folder, dataset, spec, modes[spec.run_name], config)
        dataset.prepare(workers=workers, progress=progress)
        folders, groups, skipped = {}, [], 0
        for group in group_specs(specs, [modes[s.run_name] for s in specs]):
            for spec in group:
                folders[spec.run_name] = targets[spec.run_name]
            jobs = []
            for sequence in dataset:
                pending = [spec for spec in group if force or not is_finished(folders[spec.run_name], sequence)]
                skipped += len(group) - len(pending)
                if pending:
                    jobs.append(Job(sequence, pending))
            groups.append((group, jobs))
    except BaseException:
        for lock in locks:
            lock.release()
        raise
    return Plan(dataset, list(specs), modes, folders, groups, skipped, weights, locks)


# -- accounting --------------------------------------------------------------------------------------
@dataclass
class RunSummary:
    """Counts in (run, sequence) pairs; frames counted once per run, as the progress bar does."""

    executor: str
    done: int
    skipped: int
    failed: int
    frames: int
    seconds: float
    failures: list[JobFailure] = field(default_factory=list)

    def line(self) -> str:
        rate = f", {self.frames / self.seconds:,.1f} frames/s" if self.seconds > 0 and self.frames else ""
        return (f"{self.done} done, {self.skipped} skipped, {self.failed} failed (run × sequence); "
                f"{self.frames:,} frames in {self.seconds:.1f} s{rate} [{self.executor}]")


class RunFolders(dict):
    """{run name: result folder}, as :func:`run` always returned, plus the run's :class:`RunSummary`."""

    summary: Optional[RunSummary] = None


class JobsFailed(ToolkitError):
    """Some jobs failed after every retry; the others finished and their results are written."""

    def __init__(self, summary: RunSummary, folders: RunFolders):
        self.summary, self.folders = summary, folders
        shown = "; ".join(str(f) for f in summary.failures[:3])
        more = f"; and {len(summary.failures) - 3} more" if len(summary.failures) > 3 else ""
        super().__init__(f"{summary.failed} of {summary.done + summary.failed} job(s) failed: {shown}{more}")


# -- executors ---------------------------------------------------------------------------------------
class LocalExecutor:
    """This machine: the jobs in this process (``workers`` = 1) or a pool of spawned processes.

    The first failure stops the run with its error, as the runner always did.
    """

    name = "local"

    def __init__(self, workers: int = 1):
        if workers < 1:
            raise ToolkitError("--workers must be at least 1")
        self.workers = workers

    @property
    def describe(self) -> str:
        return f"local, {self.workers} worker(s)"

    def execute(self, plan: Plan, on_done: Callable[[Job, list[SequenceResult]], None],
                progress: bool = True) -> list[JobFailure]:
        from tqdm import tqdm

        disable = None if progress else True
        if self.workers <= 1:
            for group, jobs in plan.groups:
                done = len(plan.dataset) * len(group) - sum(len(job.specs) for job in jobs)
                desc = " + ".join(s.run_name for s in group) + (f" ({done} done)" if done else "")
                with tqdm(total=sum(job.frames for job in jobs), desc=desc, unit="frame", disable=disable,
                          leave=True) as bar:
                    for job in jobs:
                        outputs = track_sequence_group(job.specs, job.sequence,
                                                       on_frame=lambda k=len(job.specs): bar.update(k))
                        on_done(job, outputs)
            return []
        # one pool for every run: workers start once, and short runs fill the gaps of long ones
        jobs = sorted(plan.jobs, key=lambda job: -job.frames)
        with tqdm(total=plan.frames, desc=f"{len(plan.specs)} run(s), {self.workers} workers{plan.describe_done()}",
                  unit="frame", disable=disable, leave=True) as bar:
            _run_parallel(jobs, self.workers, on_done, bar)
        return []


def run(dataset: Dataset, specs: list[RunSpec], results: Path, workers: int = 1, force: bool = False,
        progress: bool = True, executor=None) -> RunFolders:
    """Run every spec on every sequence of ``dataset``; return {run name: result folder}.

    ``executor`` runs the jobs (default: :class:`LocalExecutor` with ``workers``; or
    :class:`toolkit.ray_executor.RayExecutor`); whichever it is, this process writes every result file,
    so the layout and the resume behaviour do not depend on it. Raises :class:`JobsFailed` (after
    writing every result that did finish) when the executor reports failed jobs.
    """
    start = time.perf_counter()
    executor = executor if executor is not None else LocalExecutor(workers)
    plan = plan_run(dataset, specs, results, force=force, workers=getattr(executor, "workers", workers),
                    progress=progress, device=getattr(executor, "device", None))
    done = []

    def on_done(job: Job, outputs: list[SequenceResult]) -> None:
        for spec, result in zip(job.specs, outputs):
            write_result(plan.folders[spec.run_name], job.sequence, result)
        done.append(job)

    try:
        failures = executor.execute(plan, on_done, progress)
    finally:
        plan.close()
    summary = RunSummary(executor.describe, done=sum(len(job.specs) for job in done), skipped=plan.skipped,
                         failed=sum(len(f.runs) for f in failures), frames=sum(job.frames for job in done),
                         seconds=time.perf_counter() - start, failures=list(failures))
    folders = RunFolders(plan.folders)
    folders.summary = summary
    if failures:
        raise JobsFailed(summary, folders)
    return folders


def _run_parallel(jobs: list[Job], workers: int, on_done, bar) -> None:
    # spawn, not fork: torch and OpenCV thread pools do not survive a fork reliably
    context = multiprocessing.get_context("spawn")
    pool = ProcessPoolExecutor(max_workers=min(workers, len(jobs) or 1), mp_context=context,
                               initializer=_init_worker, initargs=(os.getpid(),))
    finished = False
    try:
        pending_jobs = {pool.submit(_job, job.specs, job.sequence): job for job in jobs}
        while pending_jobs:
            done, _ = wait(pending_jobs, return_when=FIRST_COMPLETED)
            for future in done:
                job = pending_jobs.pop(future)
                _, outputs = future.result()
                on_done(job, outputs)
                bar.update(job.frames)
        finished = True
    finally:
        if finished:
            pool.shutdown(wait=True)
        else:  # interrupted or failed: the jobs still running are dropped, not waited for
            _stop_workers(pool)


def _stop_workers(pool: ProcessPoolExecutor, grace: float = 2.0) -> None:
    processes = list((getattr(pool, "_processes", None) or {}).values())  # no public handle before 3.14
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        if process.is_alive():
            process.terminate()
    deadline = time.monotonic() + grace
    for process in processes:
        process.join(max(0.0, deadline - time.monotonic()))
        if process.is_alive():
            process.kill()
            process.join(1.0)
