"""What a run folder's boxes depend on: :func:`run_config` (plug-ins, their parameters, the content of
their weights, mode, window, dataset) as JSON, and its :func:`config_digest`, recorded in run.json.

Files are recorded by content (:func:`content_digest`), not by where they lie; the toolkit's version
is left out, so an upgrade does not invalidate every result. :func:`describe_differences` says in a
few words why a folder's recorded configuration is not this run's.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Optional

from datasets.base import Dataset
from toolkit.core.plugin_spec import PluginSpec
from toolkit.core.sources import sha256_of
from toolkit.run.spec import FILE_PARAMS, RunSpec


def content_digest(path: str | os.PathLike) -> str:
    """sha256 of a file, or of a folder's files (names and contents, sorted; NanoTrack's two models)."""
    path = Path(path)
    if not path.is_dir():
        return sha256_of(path)
    digest = hashlib.sha256()
    for file in sorted(f for f in path.iterdir() if f.is_file()):
        digest.update(file.name.encode() + b"\0" + bytes.fromhex(sha256_of(file)))
    return digest.hexdigest()


def run_config(dataset: Dataset, spec: RunSpec, mode: str, weights: dict[str, str],
               device: Optional[str] = None, digests: Optional[dict] = None) -> dict:
    """Everything that determines the boxes of a run, as JSON: files by content, not by where they lie.

    ``weights``: the file or folder each plug-in loaded (explicit or its default); ``device``: the one
    an executor gives plug-ins that take a ``device`` parameter and were given none (Ray with GPUs).
    The toolkit's version is left out on purpose: an upgrade does not invalidate every result.
    ``digests``: path → digest already computed in this planning (a grid shares its weights files).
    """
    digests = {} if digests is None else digests

    def digest_of(path) -> str:
        if isinstance(path, list):  # a chain's learned stages, in order
            return hashlib.sha256(",".join(digest_of(p) for p in path).encode()).hexdigest()
        if str(path) not in digests:
            digests[str(path)] = content_digest(path)
        return digests[str(path)]

    config = {}
    for plugin in spec.plugins:
        kind, params = plugin.kind, plugin.params
        recorded = {}
        for key, value in sorted(params.items()):
            if key == "weights":
                continue  # recorded by content below
            if key in FILE_PARAMS and value is not None and Path(value).exists():
                value = {"sha256": digest_of(value)}
            recorded[key] = value
        if device is not None and "device" not in params and plugin.accepts("device"):
            recorded["device"] = device
        config.update(PluginSpec(kind, plugin.name, recorded).record())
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


def describe_differences(old: dict, new: dict) -> str:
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
