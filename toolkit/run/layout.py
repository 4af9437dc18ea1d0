"""Run folders on disk: ``RESULTS/<dataset>/<run>/<seq>.txt`` (pysot's ``x,y,w,h`` rows) and
``<seq>_time.txt`` (enhancer and tracker seconds per frame), each written atomically, so an
interrupted run resumes where it stopped; ``run.json``, the record of the configuration a folder
belongs to; the lock that keeps a second process out while one writes.

Resuming under another configuration is refused (``force`` discards the old results). Every name
that becomes a path (dataset, run, sequence) must be a single path component, so every write stays
under the results folder.
"""

from __future__ import annotations

import json
import platform
import re
from pathlib import Path
from typing import Optional

import numpy as np

from datasets.base import Dataset, Sequence
from toolkit import __version__
from toolkit.core.errors import ToolkitError
from toolkit.core.io import atomic_write_text, format_boxes, read_boxes, read_json, safe_component
from toolkit.core.locks import ExclusiveLock
from toolkit.run.config import config_digest, describe_differences
from toolkit.run.spec import RunSpec
from toolkit.run.stepper import SequenceResult


def run_dir(results: Path, dataset: Dataset, spec: RunSpec) -> Path:
    """``RESULTS/<dataset>/<run>``; a name that is not one path component is an error."""
    if spec.name is None:  # the default run name is made of the plug-in names
        for plugin in spec.plugins:
            safe_component(plugin.name, plugin.kind)
    return Path(results) / safe_component(dataset.name, "dataset") / safe_component(spec.run_name, "run")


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
    safe_component(sequence.name, "sequence")
    columns = [result.enhancer_seconds[:, None], result.tracker_seconds[:, None]]
    if result.stage_seconds is not None:  # a chain: each stage's share of the enhancer seconds after them
        columns.append(result.stage_seconds)
    times = "".join(",".join(map(repr, row)) + "\n" for row in np.hstack(columns).tolist())
    atomic_write_text(folder / f"{sequence.name}_time.txt", times)
    atomic_write_text(folder / f"{sequence.name}.txt", format_boxes(result.boxes))  # the completion marker


def write_run_metadata(folder: Path, dataset: Dataset, spec: RunSpec, mode: str,
                       config: Optional[dict] = None) -> None:
    tracker, enhancer = (plugin.record() for plugin in spec.plugins)
    meta = {"tracker": tracker["tracker"], "enhancer": enhancer["enhancer"], "mode": mode,
            "tracker_params": tracker["tracker_params"], "enhancer_params": enhancer["enhancer_params"],
            "roi_scale": spec.roi_scale if mode == "roi" else None,
            "roi_feather": spec.roi_feather if mode == "roi" else None,
            "dataset": dataset.name, "root": str(dataset.root), "toolkit_version": __version__,
            "python": platform.python_version()}
    if config is not None:
        meta.update(config_digest=config_digest(config), config=config)
    atomic_write_text(folder / "run.json", json.dumps(meta, indent=2, default=str, allow_nan=False) + "\n")


#: the temporaries :func:`toolkit.core.io.atomic_write_bytes` leaves when killed while writing a result
#: file or run.json (mkstemp adds 8 characters); a ``.tmp`` file of another name is not ours to delete
_OWN_TEMPORARY = re.compile(r"\.(?:.+\.txt|run\.json)\.[A-Za-z0-9_]{8}\.tmp")


def remove_stale_temporaries(folder: Path) -> None:
    """Called with the folder's lock held, so no other run is writing these right now."""
    for tmp in folder.glob(".*.tmp"):
        if _OWN_TEMPORARY.fullmatch(tmp.name) and tmp.is_file() and not tmp.is_symlink():
            tmp.unlink(missing_ok=True)


def _result_files(folder: Path) -> list[Path]:
    return [f for f in folder.glob("*.txt") if f.is_file() or f.is_symlink()]


def claim_run_folder(folder: Path, config: dict, force: bool) -> None:
    """Make ``folder`` (locked by this process) belong to ``config``.

    Results of another configuration, or results without a record of theirs, are refused, since
    resuming would mix them with new ones under a run.json they do not match; with ``force`` they are
    discarded and the run starts over.
    """
    results = _result_files(folder)
    if not results:
        return
    old = None
    try:
        meta = read_json(folder / "run.json", "run.json")
        if isinstance(meta, dict) and meta.get("config_digest") and isinstance(meta.get("config"), dict):
            old = meta
    except ToolkitError:  # missing or unreadable: results with no record of theirs
        pass
    if old is not None and old["config_digest"] == config_digest(config):
        return
    if not force:
        why = (f"results of another configuration ({describe_differences(old['config'], config)})"
               if old is not None else
               "results with no record of the configuration that made them (no run.json, or one written by an "
               "older toolkit)")
        raise ToolkitError(f"run folder holds {why}: use --force to discard them and start over, or "
                           f"--results/--name for another folder", folder)
    for file in results:
        file.unlink(missing_ok=True)


class RunLock(ExclusiveLock):
    """The lock on ``<run folder>/.lock``, held while this process writes there: a second run into
    the folder is refused in one line (:class:`~toolkit.core.locks.ExclusiveLock`)."""

    def __init__(self, folder: Path):
        self.folder = folder
        super().__init__(folder / ".lock", "another toolkit process is writing to this run folder (it holds .lock); "
                                           "wait for it to finish, or use --results/--name for another folder", folder)
