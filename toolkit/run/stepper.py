"""The per-frame work of a run: :class:`GroupStepper` steps the plug-ins of one or more runs over a
sequence's frames (OPE: init on frame 0's ground truth, track every later frame), and
:func:`track_sequence_group` collects the boxes and per-frame timings.

In ``roi`` mode the enhanced window (:func:`roi_window`) can be feathered into the frame
(:func:`feather_blend`); in ``patch`` mode the tracker's enhancer is wrapped in :class:`TimedEnhancer`
so its time is booked as enhancer time. ``toolkit run`` and ``toolkit track`` both step through here.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np

from datasets.base import Sequence
from toolkit.core.cores import threads_for_idle_cores
from toolkit.core.errors import ToolkitError
from toolkit.core.signals import safe_point, signals_held
from toolkit.run.spec import ROI_SCALE, RunSpec, build_plugins
from trackers.base import check_init_box


@dataclass
class SequenceResult:
    boxes: np.ndarray  # frames × 4
    enhancer_seconds: np.ndarray  # frames
    tracker_seconds: np.ndarray  # frames
    stage_seconds: Optional[np.ndarray] = None  # frames × stages, for a chain of enhancers


class TimedEnhancer:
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
            with threads_for_idle_cores():  # as Enhancer.__call__ does for uint8 images
                return self.enhancer.enhance_tensor(tensor)
        finally:
            self.seconds += time.perf_counter() - start

    def __getattr__(self, item):
        return getattr(self.enhancer, item)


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
    results = [SequenceResult(np.zeros((n, 4)), np.zeros(n), np.zeros(n),
                              np.zeros((n, len(enhancer.stages))) if hasattr(enhancer, "stages") else None)
               for _, enhancer, _ in stepper.plugins]
    with signals_held():  # a signal stops the pass between frames, never inside a plug-in's native code
        for index, frame in enumerate(sequence.frames()):
            if index >= n:
                break
            for k, step in enumerate(stepper.step(frame, index)):
                results[k].enhancer_seconds[index] = step.enhancer_seconds
                results[k].tracker_seconds[index] = step.tracker_seconds
                results[k].boxes[index] = step.box
                if results[k].stage_seconds is not None:
                    results[k].stage_seconds[index] = step.stage_seconds
            if on_frame is not None:
                on_frame()
            safe_point()
    return results


@dataclass
class StepResult:
    box: tuple  # x, y, w, h
    enhancer_seconds: float
    tracker_seconds: float
    view: Optional[np.ndarray] = None  # what the tracker saw (enhanced in roi/frame mode)
    stage_seconds: tuple = ()  # a chain's enhancer seconds per stage (they add up to enhancer_seconds' share)


class GroupStepper:
    """The per-frame body of a run: builds the trackers of ``specs`` (their enhancers are the process's,
    :func:`~toolkit.run.spec.build_plugins`) and steps them one frame at a time.

    ``step(frame, 0)`` initialises every tracker on ``init_box``; later indices track. ``toolkit run``
    (through :func:`track_sequence_group`) and ``toolkit track`` both go through here, so a video and a
    benchmark sequence with the same frames give the same boxes.
    """

    def __init__(self, specs: list[RunSpec], init_box=None):
        self.specs = list(specs)
        self.plugins = [build_plugins(spec) for spec in self.specs]
        self.modes = {mode for _, _, mode in self.plugins}
        if len(self.specs) > 1 and (self.modes != {"frame"} or len({s.enhancer for s in self.specs}) > 1):
            raise AssertionError("only frame-mode runs of one enhancer share a pass")
        for _, enhancer, _ in self.plugins:
            _take_stage_seconds(enhancer)  # a reused chain starts the sequence at zero
        self.init_box = None if init_box is None else tuple(float(v) for v in init_box)
        self.timed = [TimedEnhancer(enhancer) for _, enhancer, _ in self.plugins]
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
        shared, shared_seconds, shared_stages = None, 0.0, ()
        if "frame" in modes:
            start = time.perf_counter()
            shared = plugins[0][1](frame)
            shared_seconds = time.perf_counter() - start
            shared_stages = _take_stage_seconds(plugins[0][1])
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
            stages = shared_stages if mode == "frame" else _take_stage_seconds(enhancer)
            out.append(StepResult(box, enhancer_seconds + t.seconds, elapsed - t.seconds, view, stages))
            previous[k] = tuple(float(v) for v in box)
        return out


def _take_stage_seconds(enhancer) -> tuple:
    """A chain's per-stage seconds since the last frame (``()`` for a single enhancer)."""
    take = getattr(enhancer, "take_stage_seconds", None)
    return tuple(take()) if take is not None else ()
