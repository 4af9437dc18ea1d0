"""``rendered``: a few short sequences drawn by the code itself — a textured target moving over a
textured aerial-like background, by day or darkened to night.

It makes the toolkit runnable with no data at all (the default dataset until the full synthetic
day/night benchmark lands) and gives the tests video whose ground truth is exact. Frames are
generated deterministically from the seed and cached in the ``data_seq/`` + ``anno/`` layout, then
read back by the same loader as UAVDark135.
"""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np

from datasets.uavdark import load_data_seq_layout
from toolkit.core.cache import build_once, cache_dir
from toolkit.core.io import atomic_write_text, format_boxes
from toolkit.core.registry import DATASETS

RENDER_VERSION = 2  # bump when the pictures change, so stale caches are not reused


def _texture(rng: np.random.Generator, height: int, width: int, scales=(4, 16, 48)) -> np.ndarray:
    """Multi-scale smoothed noise in [0, 1], 3 channels: fields, roofs and roads at several scales."""
    out = np.zeros((height, width, 3), np.float32)
    for scale in scales:
        small = rng.random((max(2, height // scale), max(2, width // scale), 3)).astype(np.float32)
        out += cv2.resize(small, (width, height), interpolation=cv2.INTER_CUBIC) / len(scales)
    return np.clip(out, 0, 1)


def render_moving_target(seed: int, frames: int, size=(320, 240), night: bool = False):
    """One sequence of a textured target moving over a textured ground: frames (list of uint8 BGR)
    and the exact ground truth (frames × 4)."""
    rng = np.random.default_rng(seed)
    width, height = size
    background = _texture(rng, height, width)
    background = 0.6 * background.mean(axis=2, keepdims=True) + 0.4 * background  # earthy, not confetti
    for _ in range(12):  # rectangles standing in for buildings and fields
        x0, y0 = rng.integers(0, width - 20), rng.integers(0, height - 20)
        w, h = rng.integers(10, 60), rng.integers(10, 60)
        background[y0:y0 + h, x0:x0 + w] = rng.random(3) * 0.6 + 0.2
    tw, th = int(rng.integers(28, 44)), int(rng.integers(22, 36))
    checker = (np.indices((th, tw)).sum(0) // 6 % 2)[..., None].astype(np.float32)
    target = np.clip(0.55 * checker * rng.random(3) + 0.45 * _texture(rng, th, tw, (3, 8)) + 0.1, 0, 1)

    phase, amp = rng.random(2) * 2 * np.pi, rng.uniform(0.25, 0.35, 2)
    t = np.arange(frames) / max(frames - 1, 1)
    # about 2 px per frame at most, as a 30 fps UAV video of a slow target
    cx = width / 2 + amp[0] * (width - tw) * np.sin(2 * np.pi * 0.3 * t + phase[0])
    cy = height / 2 + amp[1] * (height - th) * np.sin(2 * np.pi * 0.2 * t + phase[1])
    images, boxes = [], []
    for x, y in zip(cx - tw / 2, cy - th / 2):
        xi, yi = int(round(x)), int(round(y))
        frame = background.copy()
        frame[yi:yi + th, xi:xi + tw] = target
        if night:  # a crude camera at night: little light, gamma, sensor noise
            frame = 0.12 * frame ** 1.4 + rng.normal(0, 0.012, frame.shape).astype(np.float32)
        images.append((np.clip(frame, 0, 1) * 255).round().astype(np.uint8))
        boxes.append((xi, yi, tw, th))
    return images, np.asarray(boxes, np.float64)


def load_rendered(root: str | Path | None = None, sequences: int = 3, frames: int = 60,
                  night: bool = False, seed: int = 0):
    """A few sequences rendered by the code itself (moving textured target); needs no data."""
    key = f"v{RENDER_VERSION}_s{seed}_n{sequences}_f{frames}_{'night' if night else 'day'}"
    target = Path(root) if root is not None else cache_dir("rendered") / key

    def build(tmp: Path) -> None:
        for i in range(sequences):
            name = f"render{i + 1:02d}"
            images, boxes = render_moving_target(seed * 1000 + i, frames, night=night)
            (tmp / "data_seq" / name).mkdir(parents=True)
            for k, image in enumerate(images, start=1):
                cv2.imwrite(str(tmp / "data_seq" / name / f"{k:06d}.jpg"), image, [cv2.IMWRITE_JPEG_QUALITY, 95])
            atomic_write_text(tmp / "anno" / f"{name}.txt", format_boxes(boxes))
        atomic_write_text(tmp / "meta.json", json.dumps({"seed": seed, "night": night, "version": RENDER_VERSION}))

    if not (target / "anno").is_dir():
        build_once(target, build)
    return load_data_seq_layout("rendered_night" if night else "rendered", target)


DATASETS.declare("rendered", f"{__name__}:load_rendered")  # described by its docstring
