"""One-pass evaluation (OPE) runner: every tracker × enhancer combination on every sequence.

The tracker is initialised on frame 0 with the ground-truth box and tracks every later frame; the
enhancer reaches it by one of three integration modes (``patch``: the tracker enhances its own
crops; ``roi``: the runner enhances a square window of side k·√(w·h) around the previous box;
``frame``: the whole frame). Results are written as ``RESULTS/<dataset>/<run>/<seq>.txt`` (pysot's
``x,y,w,h`` rows) and ``<seq>_time.txt`` (enhancer and tracker seconds per frame), each atomically,
so an interrupted run resumes where it stopped. Workers are separate processes; each job builds
its own tracker and enhancer from names and parameters, so results do not depend on ``--workers``.
"""

from __future__ import annotations

import json
import math
import multiprocessing
import platform
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from datasets.base import Dataset, Sequence
from toolkit import __version__
from toolkit.errors import ToolkitError
from toolkit.io import atomic_write_text, format_boxes, read_boxes
from toolkit.registry import create_enhancer, create_tracker

MODES = ("patch", "roi", "frame")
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


def build_plugins(spec: RunSpec):
    tracker = create_tracker(spec.tracker, **spec.tracker_params)
    enhancer = create_enhancer(spec.enhancer, **spec.enhancer_params)
    return tracker, enhancer, resolve_mode(spec, tracker)


def track_sequence(spec: RunSpec, sequence: Sequence, on_frame: Optional[Callable[[], None]] = None) -> SequenceResult:
    """Run one tracker/enhancer pair over one sequence (OPE: init on frame 0's ground truth)."""
    tracker, enhancer, mode = build_plugins(spec)
    n = len(sequence)
    if n == 0:
        raise ToolkitError(f"sequence {sequence.name} has no frames")
    init_box = tuple(float(v) for v in sequence.ground_truth[0])
    boxes = np.zeros((n, 4), np.float64)
    enhancer_s = np.zeros(n)
    tracker_s = np.zeros(n)
    timed = _TimedEnhancer(enhancer)
    if mode == "patch":
        tracker.set_enhancer(timed)
    previous = init_box
    for index, frame in enumerate(sequence.frames()):
        if index >= n:
            break
        start = time.perf_counter()
        if mode == "frame":
            frame = enhancer(frame)
        elif mode == "roi":
            x0, y0, x1, y1 = roi_window(previous, frame.shape, spec.roi_scale)
            enhanced = enhancer(np.ascontiguousarray(frame[y0:y1, x0:x1]))
            frame = frame.copy()  # the sequence's frame stays untouched
            frame[y0:y1, x0:x1] = enhanced
        enhancer_s[index] = time.perf_counter() - start
        timed.seconds = 0.0
        start = time.perf_counter()
        if index == 0:
            tracker.init(frame, init_box)
            box = init_box
        else:
            box = tracker.track(frame)
        elapsed = time.perf_counter() - start
        enhancer_s[index] += timed.seconds
        tracker_s[index] = elapsed - timed.seconds
        boxes[index] = box
        previous = tuple(float(v) for v in box)
        if on_frame is not None:
            on_frame()
    return SequenceResult(boxes, enhancer_s, tracker_s)


# -- files -------------------------------------------------------------------------------------------
def run_dir(results: Path, dataset: Dataset, spec: RunSpec) -> Path:
    return Path(results) / dataset.name / spec.run_name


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
    times = "".join(f"{e!r},{t!r}\n" for e, t in zip(result.enhancer_seconds.tolist(), result.tracker_seconds.tolist()))
    atomic_write_text(folder / f"{sequence.name}_time.txt", times)
    atomic_write_text(folder / f"{sequence.name}.txt", format_boxes(result.boxes))  # the completion marker


def write_run_metadata(folder: Path, dataset: Dataset, spec: RunSpec, mode: str) -> None:
    meta = {"tracker": spec.tracker, "enhancer": spec.enhancer, "mode": mode,
            "tracker_params": spec.tracker_params, "enhancer_params": spec.enhancer_params,
            "roi_scale": spec.roi_scale if mode == "roi" else None,
            "dataset": dataset.name, "root": str(dataset.root), "toolkit_version": __version__,
            "python": platform.python_version()}
    atomic_write_text(folder / "run.json", json.dumps(meta, indent=2, default=str) + "\n")


def _remove_stale_temporaries(folder: Path) -> None:
    for tmp in folder.glob(".*.tmp"):
        tmp.unlink(missing_ok=True)


def _job(spec: RunSpec, sequence: Sequence) -> tuple[str, SequenceResult]:
    import cv2

    cv2.setNumThreads(1)  # one sequence per process: threads would only fight over the cores
    return sequence.name, track_sequence(spec, sequence)


def check_spec(spec: RunSpec) -> str:
    """Fail fast, before any work, on unknown names, bad parameters or an impossible mode."""
    return build_plugins(spec)[2]


def run(dataset: Dataset, specs: list[RunSpec], results: Path, workers: int = 1, force: bool = False,
        progress: bool = True) -> dict[str, Path]:
    """Run every spec on every sequence of ``dataset``; return {run name: result folder}."""
    from tqdm import tqdm

    names = [s.run_name for s in specs]
    if len(set(names)) != len(names):
        raise ToolkitError(f"two runs would write to the same folder: {names}")
    folders = {}
    modes = [check_spec(spec) for spec in specs]
    dataset.prepare(workers=workers, progress=progress)
    for spec, mode in zip(specs, modes):
        folder = run_dir(results, dataset, spec)
        folder.mkdir(parents=True, exist_ok=True)
        _remove_stale_temporaries(folder)
        write_run_metadata(folder, dataset, spec, mode)
        todo = [s for s in dataset if force or not is_finished(folder, s)]
        total = sum(len(s) for s in todo)
        skipped = len(dataset) - len(todo)
        desc = spec.run_name + (f" ({skipped} done)" if skipped else "")
        with tqdm(total=total, desc=desc, unit="frame", disable=None if progress else True, leave=True) as bar:
            if workers <= 1:
                for sequence in todo:
                    write_result(folder, sequence, track_sequence(spec, sequence, on_frame=lambda: bar.update(1)))
            else:
                _run_parallel(spec, todo, folder, workers, bar)
        folders[spec.run_name] = folder
    return folders


def _run_parallel(spec: RunSpec, todo: list[Sequence], folder: Path, workers: int, bar) -> None:
    by_name = {s.name: s for s in todo}
    # spawn, not fork: torch and OpenCV thread pools do not survive a fork reliably
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=min(workers, len(todo) or 1), mp_context=context) as pool:
        pending = {pool.submit(_job, spec, s) for s in todo}
        try:
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for future in done:
                    name, result = future.result()
                    write_result(folder, by_name[name], result)
                    bar.update(len(by_name[name]))
        except BaseException:
            for future in pending:
                future.cancel()
            raise
