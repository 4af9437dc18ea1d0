"""``toolkit bench trackers``: frames per second of each learned tracker, alone and with each enhancer on its patches.

One run over the first ``frames`` images of ``../shared/data/uavdark135_person11`` (1920×1080 night
frames), in this process, for every learned tracker (NanoTrack, SiamAPN, SiamRPN++, DiMP50, PrDiMP50) × (no
enhancer, then every registered enhancer that is available here, in ``patch`` mode). Only
``track()`` calls are timed (init and one warm-up frame excluded); the enhancer's share is the time spent inside
``enhance_tensor`` on the search crops, booked as the runner books it. SiamAPN / SiamRPN++ run on the
seeded random weights of ``../shared/reference``, DiMP50 / PrDiMP50 on the goldens' stand-in weights
(regenerated once into the cache), when no trained weights are given: the speed of a network does not
depend on its weight values.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import cv2
import numpy as np

from toolkit.core.paths import SHARED
from toolkit.core.plugin_spec import PluginSpec
from toolkit.core.registry import ENHANCERS
from toolkit.core.weights import find_weights
from toolkit.run.stepper import TimedEnhancer

FRAMES = SHARED / "data" / "uavdark135_person11"
INIT_BOX = (1045, 518, 110, 366)  # the walking person in frame 1 (the Siamese goldens' box)
RANDOM_WEIGHTS = {"siamapn": SHARED / "reference" / "siamapn" / "random_weights_official_layout.pth",
                  "siamrpnpp": SHARED / "reference" / "siamrpn_alex" / "random_weights_official_layout.pth"}


DIMP_REFERENCE = SHARED / "reference" / "dimp"


def _dimp_standin(name: str) -> str:
    """The DiMP goldens' stand-in checkpoint (``make_weights.py``, numpy only), built once into the cache."""
    import importlib.util
    import json

    import torch

    from toolkit.core.cache import build_once, cache_dir

    def build(folder: Path) -> None:
        spec = importlib.util.spec_from_file_location("dimp_make_weights", DIMP_REFERENCE / "make_weights.py")
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        layout = json.loads((DIMP_REFERENCE / "state_dict_layout.json").read_text())[name]
        weights = module.make_weights([(e["key"], e["shape"]) for e in layout], seed=0)
        torch.save({"net": {k: torch.from_numpy(v) for k, v in weights.items()}}, folder / "standin.pth")

    return str(build_once(cache_dir("dimp-standin") / name, build) / "standin.pth")


def _tracker_params(name: str) -> tuple[dict, str]:
    if name in RANDOM_WEIGHTS and not find_weights(None):
        return {"weights": str(RANDOM_WEIGHTS[name])}, "random weights (speed only)"
    if name in ("dimp50", "prdimp50") and not find_weights(None) and DIMP_REFERENCE.is_dir():
        return {"weights": _dimp_standin(name)}, "stand-in weights (speed only)"
    return {}, ""


def _time_run(tracker, frames: list[np.ndarray], enhancer) -> tuple[float, float]:
    """(frames per second of track(), share of that time spent in the enhancer)."""
    timed = None
    if enhancer is not None:
        timed = TimedEnhancer(enhancer)
        tracker.set_enhancer(timed)
    tracker.init(frames[0], INIT_BOX)
    tracker.track(frames[1])  # warm-up: first-call allocations of torch / onnxruntime are not tracking speed
    if timed is not None:
        timed.seconds = 0.0
    start = time.perf_counter()
    for frame in frames[2:]:
        tracker.track(frame)
    elapsed = time.perf_counter() - start
    return (len(frames) - 2) / elapsed, (timed.seconds / elapsed if timed is not None else 0.0)


def bench_trackers(frames: int = 30) -> int:
    """Print a table of FPS and enhancer share for every learned tracker × (none + each available enhancer)."""
    import torch

    paths = sorted(FRAMES.glob("*.jpg"))[:max(3, frames + 2)]
    if len(paths) < 3:
        print(f"bench trackers: frames not found in {FRAMES}")
        return 1
    images = [cv2.imread(str(p)) for p in paths]
    enhancers = []
    for entry in ENHANCERS:
        try:
            ok, why = entry.availability()
        except Exception as exc:  # a plug-in whose check fails is reported, not fatal
            ok, why = False, f"{type(exc).__name__}: {exc}"
        if ok:
            enhancers.append(entry.name)
        else:
            print(f"enhancer {entry.name}: skipped ({why})")
    # the machine may be shared: print the load so noisy numbers can be recognised as such
    load = "load average %.2f %.2f %.2f" % os.getloadavg() if hasattr(os, "getloadavg") else "load unknown"
    print(f"{len(images) - 2} timed frames (after init and one warm-up frame) of {images[0].shape[1]}×{images[0].shape[0]} ({FRAMES.name}); "
          f"torch {torch.__version__}, {torch.get_num_threads()} threads; {load}")
    print(f"{'tracker':<11} {'enhancer (patch)':<17} {'FPS':>8} {'ms/frame':>9} {'enhancer %':>11}  note")
    for name in ("nanotrack", "siamapn", "siamrpnpp", "dimp50", "prdimp50"):
        params, note = _tracker_params(name)
        try:
            tracker_spec = PluginSpec("tracker", name, params).validated()
            tracker_spec.build()
        except Exception as exc:
            print(f"{name:<11} not runnable here: {exc}")
            continue
        for enhancer_name in [None] + enhancers:
            tracker = tracker_spec.build()  # a fresh one per enhancer: a tracker keeps state
            enhancer = None if enhancer_name is None else PluginSpec("enhancer", enhancer_name).build()
            fps, share = _time_run(tracker, images, enhancer)
            print(f"{name:<11} {enhancer_name or '-':<17} {fps:8.1f} {1000 / fps:9.1f} {100 * share:10.1f}%  {note}")
    return 0
