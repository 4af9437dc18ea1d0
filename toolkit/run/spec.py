"""What one run is: :class:`RunSpec` (the tracker and the enhancer, each a
:class:`~toolkit.core.plugin_spec.PluginSpec`, and the integration mode), its name, the mode it
resolves to, and the plug-ins it builds.

The enhancer reaches the tracker by one of three integration modes (``patch``: the tracker enhances
its own crops; ``roi``: the runner enhances a square window of side k·√(w·h) around the previous box;
``frame``: the whole frame). A process builds each enhancer once and reuses it for every sequence
(:func:`build_plugins`); trackers keep state across frames (OpenCV's MIL even across sequences), so
each sequence builds its own, the first taking the one planning built to check it (:func:`checked_tracker`).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Optional

from toolkit.core.errors import ToolkitError
from toolkit.core.plugin_spec import PluginSpec
from toolkit.core.registry import FILE_PARAMETERS

MODES = ("patch", "roi", "frame")
#: plug-in parameters that name files or folders (the registry's list): recorded by content in
#: run.json, shipped by content to Ray tasks
FILE_PARAMS = FILE_PARAMETERS
ROI_SCALE = 4.0  # window side = k·sqrt(w·h); k = 4 is close to the search area of Siamese trackers


@dataclass(frozen=True)
class RunSpec:
    """What one run is: the tracker and the enhancer with their parameters, and the integration mode.

    A plain name stands for the plug-in without parameters: ``RunSpec("csrt", "lime")``."""

    tracker: PluginSpec
    enhancer: PluginSpec = "identity"  # type: ignore[assignment]  # a name becomes its PluginSpec
    mode: Optional[str] = None  # None: patch if the tracker supports it, else roi
    name: Optional[str] = None
    roi_scale: float = ROI_SCALE
    roi_feather: float = 0.0  # share of the window side over which the enhanced window fades into the frame

    def __post_init__(self):
        for kind in ("tracker", "enhancer"):
            value = getattr(self, kind)
            if not isinstance(value, PluginSpec):
                object.__setattr__(self, kind, PluginSpec(kind, value))
            elif value.kind != kind:
                raise ValueError(f"RunSpec.{kind} must be a {kind}, not the {value.kind} {value.name}")

    @property
    def run_name(self) -> str:
        return self.name or f"{self.tracker.name}_{self.enhancer.name}"

    @property
    def plugins(self) -> tuple[PluginSpec, PluginSpec]:
        return self.tracker, self.enhancer


def resolve_mode(spec: RunSpec) -> str:
    """The integration mode of ``spec`` (the tracker's class says whether it crops its own patches)."""
    if not spec.roi_scale > 0:
        raise ToolkitError(f"--roi-scale must be positive, got {spec.roi_scale:g}")
    if not 0 <= spec.roi_feather <= 0.5:
        raise ToolkitError(f"--roi-feather must lie in [0, 0.5], got {spec.roi_feather:g}")
    if spec.mode is None:
        return "patch" if spec.tracker.supports_patch else "roi"
    if spec.mode not in MODES:
        raise ToolkitError(f"unknown mode {spec.mode!r} (choose from {', '.join(MODES)})")
    if spec.mode == "patch" and not spec.tracker.supports_patch:
        raise ToolkitError(
            f"tracker {spec.tracker.name} does not crop its own patches, so --mode patch is impossible; use roi or frame"
        )
    return spec.mode


#: the enhancers this process built, by what they were built from; a few, so a grid's jobs (grouped by run)
#: reuse theirs without a long run holding every network it ever built
_BUILT_ENHANCERS: dict[tuple, object] = {}
_KEPT_BUILT = 4  # enhancers and unused trackers each


#: trackers planning built to check them, not used yet: the next sequence of the tracker in this
#: process takes its one (a fresh tracker is a fresh tracker), so a --workers 1 run builds one per sequence
_UNUSED_TRACKERS: dict[tuple, object] = {}


def build_plugins(spec: RunSpec):
    """A new tracker (planning's, if unused), the process's enhancer of ``spec`` (built on first use), and
    the mode."""
    mode = resolve_mode(spec)
    tracker = _UNUSED_TRACKERS.pop(_built_key(spec.tracker), None)
    return tracker if tracker is not None else spec.tracker.build(), built_enhancer(spec.enhancer), mode


def checked_tracker(tracker: PluginSpec):
    """``tracker`` built once while planning, so that weights which do not load are a one-line error
    before anything is written; kept for the first sequence of this process (a few at most)."""
    key = _built_key(tracker)
    if key not in _UNUSED_TRACKERS:
        built = tracker.build()
        while len(_UNUSED_TRACKERS) >= _KEPT_BUILT:
            _UNUSED_TRACKERS.pop(next(iter(_UNUSED_TRACKERS)))
        _UNUSED_TRACKERS[key] = built
    return _UNUSED_TRACKERS[key]


def _built_key(plugin: PluginSpec) -> tuple:
    """What a built plug-in was built from: its factory, its parameters, its files' sizes and times."""
    return plugin.name, plugin.entry.factory, plugin.key, _file_stamps(plugin.arguments)


def built_enhancer(enhancer: PluginSpec):
    """The enhancer ``enhancer`` stands for, built once per process: an enhancer keeps no state from one
    image to the next, so every sequence may share one (a chain's stage times are read after each
    frame); one that does (``reusable`` False: SCT's train mode) is built for each sequence."""
    key = _built_key(enhancer)
    if key not in _BUILT_ENHANCERS:
        built = enhancer.build()
        if not getattr(built, "reusable", True):
            return built
        while len(_BUILT_ENHANCERS) >= _KEPT_BUILT:
            _BUILT_ENHANCERS.pop(next(iter(_BUILT_ENHANCERS)))
        _BUILT_ENHANCERS[key] = built
    return _BUILT_ENHANCERS[key]


def _file_stamps(arguments: dict) -> tuple:
    """Size and modification time of each file argument: weights rewritten at the same path are rebuilt."""
    stamps = []
    for parameter in FILE_PARAMS:
        try:
            info = os.stat(arguments[parameter])
        except (KeyError, TypeError, OSError):
            continue
        stamps.append((parameter, info.st_size, info.st_mtime_ns))
    return tuple(stamps)
