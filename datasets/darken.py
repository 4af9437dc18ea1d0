"""``toolkit darken``: a night copy of any normal-light dataset through the project's camera model.

For each sequence: street-lamp pools at random places (fixed in the image for the whole sequence,
as the source's geometry is unknown), an auto-exposure target brightness drawn from ``exposure``
(mean grey level 0-255), and with ``iv`` an illumination change over the sequence (a factor of
2.5-4 up or down, a smooth step at a random time), which flags the sequence IV. Frames go through
:class:`datasets.camera.NightCamera` and are written as JPEG in the ``data_seq/<seq>/`` +
``anno/<seq>.txt`` layout with the same ground truth, plus ``attributes.json`` (the source's
attributes where it has them, FM/LR derived otherwise, IV as above) and ``darken.json`` with every
parameter. Deterministic for a given seed; each sequence is written atomically, so an interrupted
run resumes where it stopped.
"""

from __future__ import annotations

import zlib
from dataclasses import replace
from pathlib import Path

import numpy as np

from datasets.attributes import derived_attributes
from datasets.base import Dataset, Sequence
from datasets.camera import NightCamera
from toolkit.core.cache import build_once
from toolkit.core.errors import ToolkitError
from toolkit.core.io import atomic_write_json, atomic_write_text, format_boxes

DEFAULT_EXPOSURE = (7.0, 13.0)  # UAVDark135 person11: 7.0-12.3 per frame


def illumination_curve(rng: np.random.Generator, frames: int) -> np.ndarray:
    """A smooth step of the illumination by a factor 2.5-4, up or down, centred at a random time."""
    t = np.arange(frames) / max(frames - 1, 1)
    depth = np.log(rng.uniform(2.5, 4.0)) * (1 if rng.random() < 0.5 else -1)
    mid, width = rng.uniform(0.3, 0.7), rng.uniform(0.05, 0.2)
    return np.exp(depth / (1 + np.exp(-(t - mid) / width)))


def sequence_rng(seed: int, name: str) -> np.random.Generator:
    return np.random.default_rng([seed, zlib.crc32(name.encode())])


def darken_sequence(sequence: Sequence, out_dir: Path, seed: int, exposure=DEFAULT_EXPOSURE, iv: bool = False,
                    camera: NightCamera = NightCamera(), on_frame=None) -> dict:
    """Write the night frames of ``sequence`` into ``out_dir`` (atomically); return its parameters."""
    rng = sequence_rng(seed, sequence.name)
    target = float(rng.uniform(*exposure))
    cam = replace(camera, target_mean=target)
    curve = illumination_curve(rng, len(sequence)) if iv else np.ones(len(sequence))
    lamps = None
    scale = 1.0

    def build(tmp: Path) -> None:
        nonlocal lamps, scale
        for index, (path, frame) in enumerate(zip(sequence.frame_paths, sequence.frames())):
            if lamps is None:
                lamps = cam.lamp_map(frame.shape[:2], rng)
                scale = cam.auto_exposure(frame, lamps)
            night = cam.render(frame, rng, lamps, scale * float(curve[index]), encode=False)
            (tmp / f"{path.stem}.jpg").write_bytes(cam.encode(night).tobytes())
            if on_frame is not None:
                on_frame()

    build_once(out_dir, build)
    return {"target_mean": target, "iv": iv, "illumination_range": [float(curve.min()), float(curve.max())]}


def darken_dataset(dataset: Dataset, out: Path, seed: int = 0, exposure=DEFAULT_EXPOSURE, iv: bool = False,
                   progress: bool = True, camera: NightCamera = NightCamera()) -> Path:
    from tqdm import tqdm

    out = Path(out)
    if out.resolve() == dataset.root.resolve():
        raise ToolkitError("--out must differ from the dataset root (darken never overwrites its input)", out)
    low, high = exposure
    if not 0 < low <= high <= 255:
        raise ToolkitError(f"--exposure needs 0 < LO <= HI <= 255 (mean grey levels), got {low},{high}")
    (out / "anno").mkdir(parents=True, exist_ok=True)
    done = {}
    total = sum(len(s) for s in dataset)
    with tqdm(total=total, desc=f"darkening {dataset.name}", unit="frame", disable=None if progress else True) as bar:
        for seq in dataset:
            target = out / "data_seq" / seq.name
            skipped = target.is_dir()
            done[seq.name] = darken_sequence(seq, target, seed, exposure, iv, camera, on_frame=lambda: bar.update(1))
            if skipped:
                bar.update(len(seq))
            atomic_write_text(out / "anno" / f"{seq.name}.txt", format_boxes(seq.ground_truth))
    attributes = {}
    for seq in dataset:
        flags = {**derived_attributes(seq.ground_truth), **seq.attributes}
        flags["IV"] = bool(flags.get("IV", False) or iv)
        attributes[seq.name] = flags
    atomic_write_json(out / "attributes.json", attributes, indent=1, sort_keys=True)
    atomic_write_json(out / "darken.json",
                      {"source": {"name": dataset.name, "root": str(dataset.root)}, "seed": seed,
                       "exposure": list(exposure), "iv": iv, "camera": camera.as_dict(), "sequences": done}, indent=1)
    return out
