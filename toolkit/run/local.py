"""The local executor: a plan's jobs on this machine, in this process (``workers`` = 1) or in a pool
of spawned worker processes, one sequence per process and one thread per worker.

Each job builds its own trackers; a process builds each enhancer once for all its jobs (enhancers keep
no state from one image to the next), so results do not depend on ``--workers``. A worker dies with the process that started it (even when that one is killed by
SIGKILL) and ignores Ctrl-C, which the parent handles by stopping the pool.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import sys
import threading
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from typing import Callable, Optional

from datasets.base import Sequence
from toolkit.core import plugin_files
from toolkit.core.errors import ToolkitError
from toolkit.run.plan import Job, JobFailure, Plan
from toolkit.run.spec import RunSpec
from toolkit.run.stepper import SequenceResult, track_sequence_group
from toolkit.run.threads import set_thread_count


class LocalExecutor:
    """This machine: the jobs in this process (``workers`` = 1) or a pool of spawned processes.

    The first failure stops the run with its error, as the runner always did.
    """

    name = "local"

    def __init__(self, workers: int = 1):
        if workers < 1:
            raise ToolkitError("--workers must be at least 1")
        self.workers = workers

    @property
    def describe(self) -> str:
        return f"local, {self.workers} worker(s)"

    def execute(self, plan: Plan, on_done: Callable[[Job, list[SequenceResult]], None],
                progress: bool = True) -> list[JobFailure]:
        from tqdm import tqdm

        disable = None if progress else True
        if self.workers <= 1:  # one bar over every frame of the grid, its ETA the whole run's
            with tqdm(total=plan.frames, desc=f"{len(plan.specs)} run(s), 1 worker{plan.describe_done()}",
                      unit="frame", disable=disable, leave=True) as bar:
                for group, jobs in plan.groups:
                    bar.set_postfix_str(" + ".join(s.run_name for s in group), refresh=False)
                    for job in jobs:
                        outputs = track_sequence_group(job.specs, job.sequence,
                                                       on_frame=lambda k=len(job.specs): bar.update(k))
                        on_done(job, outputs)
            return []
        # one pool for every run: workers start once, and short runs fill the gaps of long ones
        jobs = sorted(plan.jobs, key=lambda job: -job.frames)
        with tqdm(total=plan.frames, desc=f"{len(plan.specs)} run(s), {self.workers} workers{plan.describe_done()}",
                  unit="frame", disable=disable, leave=True) as bar:
            _run_parallel(jobs, self.workers, on_done, bar)
        return []


def _run_parallel(jobs: list[Job], workers: int, on_done, bar) -> None:
    # spawn, not fork: torch and OpenCV thread pools do not survive a fork reliably
    context = multiprocessing.get_context("spawn")
    pool = ProcessPoolExecutor(max_workers=min(workers, len(jobs) or 1), mp_context=context,
                               initializer=_init_worker, initargs=(os.getpid(), plugin_files.loaded()))
    finished = False
    try:
        pending_jobs = {pool.submit(_job, job.specs, job.sequence): job for job in jobs}
        while pending_jobs:
            done, _ = wait(pending_jobs, return_when=FIRST_COMPLETED)
            for future in done:
                job = pending_jobs.pop(future)
                _, outputs = future.result()
                on_done(job, outputs)
                bar.update(job.frames)
        finished = True
    finally:
        if finished:
            pool.shutdown(wait=True)
        else:  # interrupted or failed: the jobs still running are dropped, not waited for
            _stop_workers(pool)


def _stop_workers(pool: ProcessPoolExecutor, grace: float = 2.0) -> None:
    processes = list((getattr(pool, "_processes", None) or {}).values())  # no public handle before 3.14
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        if process.is_alive():
            process.terminate()
    deadline = time.monotonic() + grace
    for process in processes:
        process.join(max(0.0, deadline - time.monotonic()))
        if process.is_alive():
            process.kill()
            process.join(1.0)


def _job(specs: list[RunSpec], sequence: Sequence) -> tuple[str, list[SequenceResult]]:
    return sequence.name, track_sequence_group(specs, sequence)


def _init_worker(parent: Optional[int] = None, plugins: tuple[str, ...] = ()) -> None:
    """One sequence per process: threads would only fight over the cores (torch reads these at import).

    With ``parent`` (the runner's pid) the worker dies with it: killed (even by SIGKILL) or gone, it
    leaves no orphan computing on. Ctrl-C reaches the whole process group; the parent alone handles it
    and stops the workers, so they ignore SIGINT. ``plugins``: the plug-in files the parent loaded
    (``--plugins``), imported before any job names their plug-ins or unpickles their classes.
    """
    set_thread_count(1)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if parent is not None:
        _die_with_parent(parent)
    plugin_files.load(plugins)


PR_SET_PDEATHSIG = 1  # <linux/prctl.h>
PARENT_POLL_SECONDS = 0.5


def _die_with_parent(parent: int) -> None:
    """Linux: the kernel sends SIGKILL when the parent dies (prctl PR_SET_PDEATHSIG); elsewhere, and as a
    fallback, a thread polls the parent pid."""
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent:  # died before prctl took effect
        os._exit(1)
    threading.Thread(target=_watch_parent, args=(parent,), name="toolkit-parent-watch", daemon=True).start()


def _watch_parent(parent: int) -> None:
    while os.getppid() == parent:
        time.sleep(PARENT_POLL_SECONDS)
    os._exit(1)
