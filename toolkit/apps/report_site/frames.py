"""The frames behind the numbers: the dataset and result files a report was scored from, IoU per
frame, the frames where the runs disagree most, and bounded-size JPEG thumbnails (night frames and
the enhanced view of each run's enhancer, the latter cached in ``toolkit.core.cache``).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import cv2
import numpy as np

from toolkit.core.cache import cache_dir
from toolkit.core.errors import ToolkitError
from toolkit.core.plugin_spec import PluginSpec
from toolkit.evaluation import kernels
from toolkit.evaluation.conventions import get_convention
from toolkit.core.io import atomic_write_bytes, read_boxes

THUMB_SIDE = 320  # longest side of the strip's pictures: thumbnails, never full frames
SCRUB_SIDE = 480  # the scrubber's pictures, a little larger: it shows one at a time
JPEG_QUALITY = 80
ENHANCED_CACHE_VERSION = 1  # bump when the enhanced thumbnails change, so stale ones are not reused


def load_report_dataset(report: dict, root_override: Optional[Path] = None):
    """The dataset a report was scored on, restricted to its sequences; None (with the reason) when
    it cannot be opened here. A registered name is loaded through the registry (generated datasets
    render on first use when the recorded root is gone); an unregistered one whose root has the
    ``data_seq/`` + ``anno/`` layout (``rendered_night``, ...) through that layout's loader. Whether
    its ground truth is the one scored is checked per sequence (:func:`scored_as_reported`)."""
    from toolkit.core.registry import DATASETS, create_dataset

    info = report.get("dataset", {})
    name, root = info.get("name"), root_override or (Path(info["root"]) if info.get("root") else None)
    names = sorted(next(iter(report["runs"].values())).get("per_sequence", {})) if report.get("runs") else []
    try:
        if name in DATASETS:
            if root is not None and root.is_dir():
                dataset = create_dataset(name, root=root)
            else:  # a generated dataset renders its frames afresh; one that needs a root says so
                dataset = create_dataset(name)
        elif root is not None and (root / "anno").is_dir():
            from datasets.uavdark import load_data_seq_layout

            dataset = load_data_seq_layout(name, root)
        else:
            return None, f"dataset {name} is not registered and its root {root} has no anno/"
        present = [n for n in names if n in {s.name for s in dataset.sequences}]
        if not present:  # select(None) would mean every sequence, none of them scored in this report
            return None, f"the dataset {name} found here holds none of the report's sequences"
        return dataset.select(present), None
    except ToolkitError as exc:
        return None, str(exc)


def run_boxes(folder: Path, sequence: str, frames: int) -> Optional[np.ndarray]:
    """A run's boxes on a sequence, padded with NaN (or cut) to ``frames`` rows; None without a result file."""
    path = folder / f"{sequence}.txt"
    if not path.is_file():
        return None
    boxes = read_boxes(path)
    out = np.full((frames, 4), np.nan)
    out[:min(frames, len(boxes))] = boxes[:frames]
    return out


def scored_as_reported(gt: np.ndarray, boxes_path: Path, reported_auc: float, convention: str) -> bool:
    """Whether ``gt`` and the result file give the report's success AUC again (to 1e-9), i.e. the
    ground truth found here is the one the report was scored against (not another render or seed)."""
    conv = get_convention(convention)
    gt, result, denominator, _ = conv.prepare(gt, read_boxes(boxes_path), boxes_path, True)
    success, _, _ = conv.curves(gt, result, denominator)
    return abs(float(np.mean(success)) - reported_auc) <= 1e-9


def frame_ious(gt: np.ndarray, boxes: np.ndarray, convention: str) -> np.ndarray:
    """IoU per frame under the report's convention (frame 0 overwritten where the convention does so)."""
    conv = get_convention(convention)
    boxes = np.array(boxes, dtype=np.float64, copy=True)
    if conv.overwrite_first_frame and len(boxes):
        boxes[0] = gt[0]
    return kernels.frame_overlaps(np.ascontiguousarray(gt, dtype=np.float64), np.ascontiguousarray(boxes), conv.code)


def disagreement_frames(overlaps: list[np.ndarray], count: int) -> list[int]:
    """The ``count`` frames where the runs' IoUs spread most (max − min), at least a few frames
    apart so that the strip does not show one moment several times; frame 0 (initialisation) never."""
    if not overlaps:
        return []
    matrix = np.nan_to_num(np.vstack(overlaps), nan=0.0)
    spread = matrix.max(axis=0) - matrix.min(axis=0)
    n = spread.shape[0]
    gap = max(1, n // (3 * max(count, 1)))
    chosen: list[int] = []
    for frame in np.argsort(-spread, kind="stable"):
        if frame == 0 or spread[frame] <= 0:
            continue
        if all(abs(int(frame) - c) >= gap for c in chosen):
            chosen.append(int(frame))
        if len(chosen) == count:
            break
    return sorted(chosen)


def scrub_frames(n: int, limit: int) -> list[int]:
    """At most ``limit`` evenly spaced frames of ``n``, first and last included."""
    if n <= limit:
        return list(range(n))
    return sorted({int(round(v)) for v in np.linspace(0, n - 1, limit)})


def thumbnail(image: np.ndarray, side: int = THUMB_SIDE) -> tuple[bytes, float]:
    """(JPEG bytes, scale) of ``image`` shrunk so that its longest side is at most ``side``."""
    scale = min(1.0, side / max(image.shape[:2]))
    if scale < 1.0:
        size = (max(1, round(image.shape[1] * scale)), max(1, round(image.shape[0] * scale)))
        image = cv2.resize(image, size, interpolation=cv2.INTER_AREA)
    ok, data = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
    if not ok:
        raise ToolkitError("could not encode a thumbnail")
    return data.tobytes(), scale


@dataclass
class EnhancedViews:
    """Enhanced thumbnails of one enhancer, computed once per frame and kept in the cache.

    The whole frame is enhanced, as ``toolkit track`` does for its display: in ``frame`` mode that is
    exactly what the tracker saw; in ``patch`` and ``roi`` mode the tracker saw the same enhancer on
    its crops, and the whole frame shows what the enhancer makes of the scene around them."""

    enhancer: PluginSpec
    _plugin: object = None

    def key(self, dataset_root: Path, sequence: str, frame: int, frame_path: Path) -> str:
        stat = frame_path.stat()
        text = json.dumps([ENHANCED_CACHE_VERSION, str(dataset_root), sequence, frame, str(frame_path), stat.st_size,
                           stat.st_mtime_ns, self.enhancer.name, self.enhancer.params, THUMB_SIDE, JPEG_QUALITY],
                          sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:32]

    def thumbnail(self, dataset_root: Path, sequence, frame: int) -> bytes:
        path = sequence.frame_paths[frame]
        cached = cache_dir("report_site", "enhanced", self.enhancer.name) / f"{self.key(dataset_root, sequence.name, frame, path)}.jpg"
        if cached.is_file():
            return cached.read_bytes()
        if self._plugin is None:
            self._plugin = self.enhancer.build()
        data, _ = thumbnail(self._plugin(sequence.load_frame(frame)))
        atomic_write_bytes(cached, data)
        return data
