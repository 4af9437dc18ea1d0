"""Planning a run: check every spec, lock and claim the run folders, write run.json, prepare the
frames, and list the jobs still to do (:func:`plan_run` → :class:`Plan`).

A :class:`Job` is the runs of one group still to do on one sequence: one worker process or one Ray
task. Frame-mode runs of the same enhancer and parameters share a pass (:func:`group_specs`); every
other run goes alone. An executor runs a plan's jobs and reports the ones that failed
(:class:`JobFailure`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

from datasets.base import Dataset, Sequence
from toolkit.core.errors import ToolkitError
from toolkit.core.io import safe_component
from toolkit.run.config import run_config
from toolkit.run.layout import (RunLock, claim_run_folder, is_finished, remove_stale_temporaries, run_dir,
                                write_run_metadata)
from toolkit.run.spec import RunSpec, built_enhancer, checked_tracker, resolve_mode


@dataclass
class Job:
    """One unit of work: the runs of one group still to do on one sequence (one process or Ray task)."""

    sequence: Sequence
    specs: list[RunSpec]

    @property
    def frames(self) -> int:
        """Frames tracked, counted once per run (a shared frame-mode pass counts once for each tracker)."""
        return len(self.sequence) * len(self.specs)


@dataclass
class JobFailure:
    sequence: str
    runs: list[str]
    error: str

    def __str__(self) -> str:
        return f"{self.sequence} ({', '.join(self.runs)}): {self.error}"


@dataclass
class Plan:
    """What a run will do: result folders (with run.json written), the jobs left, what was already done."""

    dataset: Dataset
    specs: list[RunSpec]
    modes: dict[str, str]  # run name → integration mode
    folders: dict[str, Path]
    groups: list[tuple[list[RunSpec], list[Job]]]  # runs sharing a pass, and their jobs in dataset order
    skipped: int  # (run, sequence) pairs finished by an earlier run
    #: run name → {"tracker"/"enhancer": the weights file or folder the plug-in loaded}, explicit or
    #: found by default; an executor without a shared file system ships these to its workers
    weights: dict[str, dict[str, str]]
    #: the run folders' locks, held from planning until :meth:`close` (``run`` calls it at the end)
    locks: list[RunLock] = field(default_factory=list)

    def close(self) -> None:
        for lock in self.locks:
            lock.release()
        self.locks = []

    @property
    def jobs(self) -> list[Job]:
        return [job for _, jobs in self.groups for job in jobs]

    @property
    def frames(self) -> int:
        return sum(job.frames for job in self.jobs)

    def describe_done(self) -> str:
        return f" ({self.skipped} done)" if self.skipped else ""


def plan_run(dataset: Dataset, specs: list[RunSpec], results: Path, force: bool = False, workers: int = 1,
             progress: bool = True, device: Optional[str] = None) -> Plan:
    """Check every spec, lock and claim the run folders, write run.json, prepare the frames, and list the
    jobs still to do. The returned plan holds the folders' locks until its :meth:`Plan.close`.

    ``force``: re-run finished sequences, and discard results of another configuration (else an error).
    ``device``: what the executor gives plug-ins with a ``device`` parameter left unset (see run_config).
    """
    names = [s.run_name for s in specs]
    if len(set(names)) != len(names):
        raise ToolkitError(f"two runs would write to the same folder: {names}")
    for sequence in dataset:
        safe_component(sequence.name, "sequence")
    targets = {spec.run_name: run_dir(results, dataset, spec) for spec in specs}
    modes, weights = {}, {}
    for spec in specs:  # fail fast, before any work, on unknown names, bad parameters or an impossible mode
        modes[spec.run_name] = resolve_mode(spec)
        # and on weights that do not load: both are built here, once (a run in this process, --workers
        # 1, steps with the enhancer and tracks its first sequence with the tracker)
        built = {"tracker": checked_tracker(spec.tracker.validated()),
                 "enhancer": built_enhancer(spec.enhancer.validated())}
        found = {plugin.kind: plugin.loaded_weights(built[plugin.kind]) for plugin in spec.plugins}
        weights[spec.run_name] = {kind: path for kind, path in found.items() if path}
    locks, digests = [], {}
    try:
        for spec in specs:  # before rendering, so a refused folder is refused at once
            folder = targets[spec.run_name]
            folder.mkdir(parents=True, exist_ok=True)
            locks.append(RunLock(folder))
            config = run_config(dataset, spec, modes[spec.run_name], weights[spec.run_name], device, digests)
            claim_run_folder(folder, config, force)
            remove_stale_temporaries(folder)
            write_run_metadata(folder, dataset, spec, modes[spec.run_name], config)
        dataset.prepare(workers=workers, progress=progress)
        folders, groups, skipped = {}, [], 0
        for group in group_specs(specs, [modes[s.run_name] for s in specs]):
            for spec in group:
                folders[spec.run_name] = targets[spec.run_name]
            jobs = []
            for sequence in dataset:
                pending = [spec for spec in group if force or not is_finished(folders[spec.run_name], sequence)]
                skipped += len(group) - len(pending)
                if pending:
                    jobs.append(Job(sequence, pending))
            groups.append((group, jobs))
    except BaseException:
        for lock in locks:
            lock.release()
        raise
    return Plan(dataset, list(specs), modes, folders, groups, skipped, weights, locks)


def group_specs(specs: list[RunSpec], modes: list[str]) -> list[list[RunSpec]]:
    """Frame-mode runs of the same enhancer and parameters share a pass; every other run goes alone."""
    groups: dict = {}
    for i, (spec, mode) in enumerate(zip(specs, modes)):
        key = ("frame", spec.enhancer) if mode == "frame" else ("alone", i)
        groups.setdefault(key, []).append(spec)
    return list(groups.values())
