"""NanoTrack v2 (HonglinChu/SiamTrackers): the released ONNX networks through onnxruntime, our post-processing.

Two presets (``../shared/reference/nanotrack/README.md``), also its tags ``nanotrack.authors`` and
``nanotrack.opencv`` (declared in :mod:`trackers`):

* ``authors`` (default): the SiamTrackers Python ``NanoTracker`` with ``configv2.yaml`` — exemplar
  127, instance 255, 16×16 score map (TRACK.OUTPUT_SIZE), stride 16, points −128 + 16k (k = 0..15,
  so the grid runs −128…112 and is not centred on the Hanning peak), penalty_k 0.15, window
  influence 0.49, lr 0.385, context 0.5; BGR 0–255 input; pysot crops and post-processing.
* ``opencv``: OpenCV 5.1's ``cv2.TrackerNano`` rules, hard-coded there — window influence 0.455,
  lr 0.37, penalty_k 0.055, RGB input, sqrt of the outer Hanning product, truncating crop sides and
  origin, padding with the current frame's mean, float32 state, integer output rect (the
  ``"opencv"`` convention of :mod:`trackers.siamese`). The init box is used as given: OpenCV takes an
  integer ``cv::Rect``, so pass integer boxes to compare with it.

Networks: ``nanotrack_backbone_sim.onnx`` (image → 48×16×16 for 255², 48×8×8 for 127²) and
``nanotrack_head_sim.onnx`` (``input1`` template feature, ``input2`` search feature → ``output1``
cls logits 2×16×16, ``output2`` distances left, top, right, bottom). The backbone declares a fixed
255×255 input, which onnxruntime enforces; the 127×127 template pass runs on an **in-memory copy
of the backbone whose input/output H and W are symbolic** (:mod:`trackers.models.onnx_shapes`,
protobuf edited directly, no ``onnx`` package needed), while search crops run on the file as
released — the same split the reference golden used, so its template features match exactly.
Weights: ``weights=DIR`` (``--tracker-weights DIR``) or ``$TOOLKIT_WEIGHTS`` holding both files, else the
weights cache (``toolkit weights fetch nanotrack``: the sources declared with its tags in
:mod:`trackers`), else the copies in ``../shared/reference/nanotrack``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import numpy as np

from toolkit.core.cores import onnxruntime_options
from toolkit.core.errors import ToolkitError, first_line
from toolkit.core.paths import SHARED_REFERENCE
from toolkit.core.registry import TRACKERS, Tag
from toolkit.core.sources import Source
from toolkit.core.weights import WEIGHTS_ENV, find_weights
from trackers.siamese import SiameseConfig, SiameseTracker, hanning_window, softmax_foreground

BACKBONE, HEAD = "nanotrack_backbone_sim.onnx", "nanotrack_head_sim.onnx"
SHARED_MODELS = SHARED_REFERENCE / "nanotrack"
RELEASE = "https://github.com/HonglinChu/SiamTrackers/tree/master/NanoTrack/models/nanotrackv2"
STRIDE, SCORE_SIZE = 16, 16

PRESETS = {
    # SiamTrackers NanoTrack/models/config/configv2.yaml over nanotrack/core/config.py
    "authors": SiameseConfig(exemplar_size=127, instance_size=255, penalty_k=0.15, window_influence=0.49, lr=0.385),
    # constants hard-coded in OpenCV 5.1 modules/video/src/tracking/tracker_nano.cpp (README re-derivation)
    "opencv": SiameseConfig(exemplar_size=127, instance_size=255, penalty_k=0.055, window_influence=0.455, lr=0.37,
                            convention="opencv", input_order="rgb"),
}


def _holds_models(folder: Path) -> bool:
    return (folder / BACKBONE).is_file() and (folder / HEAD).is_file()


def find_models(weights: Optional[str] = None) -> Optional[Path]:
    """``weights`` (must hold both files), else ``$TOOLKIT_WEIGHTS`` if it does, else the weights cache,
    else ../shared's copy."""
    if weights:
        folder = Path(weights)
        if not _holds_models(folder):
            raise ToolkitError(f"nanotrack: --tracker-weights must be a folder holding {BACKBONE} and {HEAD} "
                               f"(NanoTrack v2, {RELEASE})", folder)
        return folder
    for candidate in (find_weights(None), _fetched(), SHARED_MODELS):  # $TOOLKIT_WEIGHTS may be another tracker's
        if candidate and _holds_models(Path(candidate)):
            return Path(candidate)
    return None


def _fetched() -> Path:
    """The cache folder that ``toolkit weights fetch nanotrack`` fills (both tags share the two files)."""
    entry = TRACKERS.get("nanotrack")
    return entry.tags[entry.default_tag].downloads()[0].parent


def check_model_io(session, inputs: set, outputs: int, path: Path, role: str) -> None:
    """A one-line error when a file is not the expected network (e.g. backbone and head swapped)."""
    found = {v.name for v in session.get_inputs()}
    if found != inputs or len(session.get_outputs()) != outputs:
        raise ToolkitError(f"nanotrack: this is not the NanoTrack v2 {role} (inputs {', '.join(sorted(found))}; "
                           f"expected {', '.join(sorted(inputs))}): are the two files swapped?", path)


def generate_points(stride: int = STRIDE, size: int = SCORE_SIZE) -> np.ndarray:
    """(size², 2) float32 (x, y) of each score cell relative to the crop centre, index 16·row + col."""
    grid = -(size // 2) * stride + stride * np.arange(size)
    xx, yy = np.meshgrid(grid, grid)
    return np.stack([xx.ravel(), yy.ravel()], 1).astype(np.float32)


def decode_point_distances(loc: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(4, N) distances (left, top, right, bottom) from each point → (4, N) float32 (cx, cy, w, h)."""
    d = loc.reshape(4, -1).astype(np.float32)
    x1, y1 = points[:, 0] - d[0], points[:, 1] - d[1]
    x2, y2 = points[:, 0] + d[2], points[:, 1] + d[3]
    return np.stack([(x1 + x2) * 0.5, (y1 + y2) * 0.5, x2 - x1, y2 - y1])


class NanoTrack(SiameseTracker):
    """NanoTrack v2 (ONNX via onnxruntime); presets 'authors' (SiamTrackers) and 'opencv' (cv2.TrackerNano)."""

    def __init__(self, weights: Optional[str] = None, preset: str = "authors", threads: int = 1):
        super().__init__()
        if preset not in PRESETS:
            raise ToolkitError(f"nanotrack: unknown preset {preset!r} (choose from {', '.join(PRESETS)})")
        folder = find_models(weights)
        if folder is None:
            raise ToolkitError(f"nanotrack needs the NanoTrack v2 ONNX models ({BACKBONE}, {HEAD}) from {RELEASE}: "
                               f"`toolkit weights fetch nanotrack` downloads them, or pass --tracker-weights DIR or set "
                               f"{WEIGHTS_ENV}=DIR")
        import onnxruntime as ort

        from trackers.models.onnx_shapes import free_spatial_dims

        self.preset, self.config, self.weights = preset, PRESETS[preset], str(folder)
        # one thread by default: the runner parallelises over sequences
        options = onnxruntime_options(threads)
        providers = ["CPUExecutionProvider"]
        try:
            backbone_bytes = (folder / BACKBONE).read_bytes()
            self.backbone = ort.InferenceSession(backbone_bytes, options, providers=providers)
            names = [v.name for v in self.backbone.get_inputs() + self.backbone.get_outputs()]
            self.template_backbone = ort.InferenceSession(free_spatial_dims(backbone_bytes, names), options,
                                                          providers=providers)
            self.head = ort.InferenceSession(str(folder / HEAD), options, providers=providers)
        except Exception as exc:  # a corrupt or foreign file: one line, not an ORT traceback
            raise ToolkitError(f"nanotrack: cannot load the ONNX models: {first_line(exc, with_type=True)}",
                               folder) from None
        check_model_io(self.backbone, {"input"}, 1, folder / BACKBONE, "backbone")
        check_model_io(self.head, {"input1", "input2"}, 2, folder / HEAD, "head")
        self.points = generate_points()
        self.zf: Optional[np.ndarray] = None
        self.last_outputs: dict = {}

    @classmethod
    def availability(cls) -> tuple[bool, str]:
        return (True, "") if find_models() else (False, "ONNX models not found: `toolkit weights fetch nanotrack` "
                                                        "(or --tracker-weights DIR)")

    def make_window(self) -> np.ndarray:
        if self.config.convention == "opencv":
            return hanning_window(SCORE_SIZE, sqrt=True, dtype=np.float32)
        return hanning_window(SCORE_SIZE)

    def set_template(self, z: np.ndarray) -> None:
        self.zf = self.template_backbone.run(None, {"input": z})[0]

    def predict(self, x: np.ndarray):
        xf = self.backbone.run(None, {"input": x})[0]
        cls, loc = self.head.run(["output1", "output2"], {"input1": self.zf, "input2": xf})
        self.last_outputs = {"cls": cls[0], "loc": loc[0]}
        return softmax_foreground(cls[0].reshape(2, -1)), decode_point_distances(loc[0], self.points)


# NanoTrack v2's released ONNX pair, fetched by `toolkit weights fetch nanotrack` (both presets run on it)
_NANOTRACK_V2 = ("https://raw.githubusercontent.com/HonglinChu/SiamTrackers/248663fde6bf7c40190cf10ee396d5662919ecd3/"
                 "NanoTrack/models/nanotrackv2/")
_APACHE = 'NanoTrack/LICENSE in the repository: "Apache License"'
RELEASE_FILES = (
    Source(_NANOTRACK_V2 + BACKBONE, "530bdd0cd00f19afab79a863e71ba71e3312395a5dc9151af675082bdaaa2fc4", 1056849, _APACHE),
    Source(_NANOTRACK_V2 + HEAD, "0d8c0637be849f092cc7236cae02e55c8b9455ebe37ba50601d6115db4247cd9", 726198, _APACHE))

TRACKERS.declare("nanotrack", f"{__name__}:NanoTrack",  # described by its docstring
                 tags={"authors": Tag({"preset": "authors"}, "SiamTrackers' Python NanoTracker with configv2.yaml",
                                      source=RELEASE_FILES),
                       "opencv": Tag({"preset": "opencv"}, "OpenCV 5.1's cv2.TrackerNano: its constants and C++ "
                                                           "arithmetic (integer boxes)", source=RELEASE_FILES)},
                 availability=NanoTrack.availability)
