"""The driver: :func:`run` plans a run (:func:`toolkit.run.plan.plan_run`), hands its jobs to an
executor (:class:`toolkit.run.local.LocalExecutor`, or :class:`toolkit.run.ray.RayExecutor` on Ray),
writes every result file in this process as each job comes back, and sums up (:class:`RunSummary`).

Because this process writes every result, the layout and the resume behaviour do not depend on the
executor. A signal stops a run through :mod:`toolkit.core.signals` (the command sets it up): each
result is written whole or not at all, even when the signal lands during the write.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

from datasets.base import Dataset
from toolkit.core.errors import ToolkitError
from toolkit.core.signals import signals_held
from toolkit.run.layout import write_result
from toolkit.run.local import LocalExecutor
from toolkit.run.plan import Job, JobFailure, plan_run
from toolkit.run.spec import RunSpec
from toolkit.run.stepper import SequenceResult


@dataclass
class RunSummary:
    """Counts in (run, sequence) pairs; frames counted once per run, as the progress bar does."""

    executor: str
    done: int
    skipped: int
    failed: int
    frames: int
    seconds: float
    failures: list[JobFailure] = field(default_factory=list)

    def line(self) -> str:
        rate = f", {self.frames / self.seconds:,.1f} frames/s" if self.seconds > 0 and self.frames else ""
        return (f"{self.done} done, {self.skipped} skipped, {self.failed} failed (run × sequence); "
                f"{self.frames:,} frames in {self.seconds:.1f} s{rate} [{self.executor}]")


class RunFolders(dict):
    """{run name: result folder}, as :func:`run` always returned, plus the run's :class:`RunSummary`."""

    summary: Optional[RunSummary] = None


class JobsFailed(ToolkitError):
    """Some jobs failed after every retry; the others finished and their results are written."""

    def __init__(self, summary: RunSummary, folders: RunFolders):
        self.summary, self.folders = summary, folders
        shown = "; ".join(str(f) for f in summary.failures[:3])
        more = f"; and {len(summary.failures) - 3} more" if len(summary.failures) > 3 else ""
        super().__init__(f"{summary.failed} of {summary.done + summary.failed} job(s) failed: {shown}{more}")


def run(dataset: Dataset, specs: list[RunSpec], results: Path, workers: int = 1, force: bool = False,
        progress: bool = True, executor=None) -> RunFolders:
    """Run every spec on every sequence of ``dataset``; return {run name: result folder}.

    ``executor`` runs the jobs (default: :class:`LocalExecutor` with ``workers``; or
    :class:`toolkit.run.ray.RayExecutor`); whichever it is, this process writes every result file,
    so the layout and the resume behaviour do not depend on it. Raises :class:`JobsFailed` (after
    writing every result that did finish) when the executor reports failed jobs.
    """
    start = time.perf_counter()
    executor = executor if executor is not None else LocalExecutor(workers)
    plan = plan_run(dataset, specs, results, force=force, workers=getattr(executor, "workers", workers),
                    progress=progress, device=getattr(executor, "device", None))
    done = []

    def on_done(job: Job, outputs: list[SequenceResult]) -> None:
        with signals_held():  # a signal waits until this job's files are all written
            for spec, result in zip(job.specs, outputs):
                write_result(plan.folders[spec.run_name], job.sequence, result)
            done.append(job)

    try:
        failures = executor.execute(plan, on_done, progress)
    finally:
        plan.close()
    summary = RunSummary(executor.describe, done=sum(len(job.specs) for job in done), skipped=plan.skipped,
                         failed=sum(len(f.runs) for f in failures), frames=sum(job.frames for job in done),
                         seconds=time.perf_counter() - start, failures=list(failures))
    folders = RunFolders(plan.folders)
    folders.summary = summary
    if failures:
        raise JobsFailed(summary, folders)
    return folders
