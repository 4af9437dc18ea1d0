"""What one run is: :class:`RunSpec` (plug-in names, their parameters, the integration mode), its name,
the mode it resolves to, and the plug-ins it builds.

The enhancer reaches the tracker by one of three integration modes (``patch``: the tracker enhances
its own crops; ``roi``: the runner enhances a square window of side k·√(w·h) around the previous box;
``frame``: the whole frame).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Optional

from toolkit.core.errors import ToolkitError
from toolkit.core.registry import FILE_PARAMETERS, create_enhancer, create_tracker

MODES = ("patch", "roi", "frame")
#: plug-in parameters that name files or folders (the registry's list): recorded by content in
#: run.json, shipped by content to Ray tasks
FILE_PARAMS = FILE_PARAMETERS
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


def build_plugins(spec: RunSpec):
    tracker = create_tracker(spec.tracker, **spec.tracker_params)
    enhancer = create_enhancer(spec.enhancer, **spec.enhancer_params)
    return tracker, enhancer, resolve_mode(spec, tracker)


def enhancer_key(spec: RunSpec) -> str:
    """The enhancer's parameters as one string: frame-mode runs share a pass when enhancer and key agree."""
    return json.dumps(spec.enhancer_params, sort_keys=True, default=str)
