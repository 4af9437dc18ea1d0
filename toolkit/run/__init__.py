"""The run engine: one-pass evaluation (OPE) of every tracker × enhancer combination on every sequence.

The tracker is initialised on frame 0 with the ground-truth box and tracks every later frame; the
enhancer reaches it by one of three integration modes (``patch``, ``roi``, ``frame``). Results are
written as ``RESULTS/<dataset>/<run>/<seq>.txt`` and ``<seq>_time.txt``, each atomically, so an
interrupted run resumes where it stopped; a run folder belongs to one configuration (``run.json``).

:func:`run` = :func:`plan_run` (checks, run.json, the jobs left after resuming) + an executor that
runs the jobs (:class:`LocalExecutor`, or :class:`RayExecutor` on Ray) + this process writing every
result file as each job comes back. One module per job, each importing only the ones listed below it:

- ``driver``: :func:`run`, its summary and failures
- ``local`` | ``ray``: the executors (this machine's worker processes; Ray tasks)
- ``plan``: :func:`plan_run`, :class:`Plan`, :class:`Job`, the runs that share a pass
- ``threads``: the thread counts of a process that runs jobs
- ``layout``: run folders on disk (result files, run.json, claiming, the lock)
- ``config``: what a run folder's boxes depend on, and its digest
- ``stepper``: the per-frame work (:class:`GroupStepper`, :func:`track_sequence_group`, the roi window)
- ``spec``: :class:`RunSpec` (two :class:`PluginSpec` values and the mode), the integration mode, building the plug-ins
"""

from __future__ import annotations

from toolkit.run.config import config_digest, content_digest, run_config
from toolkit.run.driver import JobsFailed, RunFolders, RunSummary, run
from toolkit.run.layout import RunLock, is_finished, run_dir, write_result
from toolkit.run.local import LocalExecutor
from toolkit.run.plan import Job, JobFailure, Plan, group_specs, plan_run
from toolkit.run.ray import RayExecutor
from toolkit.core.plugin_spec import PluginSpec
from toolkit.run.spec import FILE_PARAMS, MODES, ROI_SCALE, RunSpec, build_plugins, resolve_mode
from toolkit.run.stepper import (GroupStepper, SequenceResult, StepResult, feather_blend, roi_window,
                                 track_sequence, track_sequence_group)

__all__ = [
    "FILE_PARAMS", "MODES", "ROI_SCALE", "GroupStepper", "Job", "JobFailure", "JobsFailed",
    "LocalExecutor", "Plan", "PluginSpec", "RayExecutor", "RunFolders", "RunLock", "RunSpec", "RunSummary", "SequenceResult",
    "StepResult", "build_plugins", "config_digest", "content_digest", "feather_blend", "group_specs",
    "is_finished", "plan_run", "resolve_mode", "roi_window", "run", "run_config", "run_dir",
    "track_sequence", "track_sequence_group", "write_result",
]
