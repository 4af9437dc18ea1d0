"""The Ray executor: a plan's jobs as Ray tasks, on a local Ray instance or a cluster (``toolkit run --executor ray``).

One job (the runs of one group on one sequence, planned by :func:`toolkit.run.plan.plan_run`) is one
Ray task. No shared file system is assumed: the driver reads each sequence's encoded frame files
once and puts the bytes into Ray's object store (the task decodes them with ``cv2.imdecode``, the
decoder behind ``cv2.imread``, so it sees the pixels the local runner sees), and it ships the same
way the weights the plug-ins load and any plug-in registered at run time. The task returns boxes
and per-frame timings; the driver writes every result file, atomically (:mod:`toolkit.run.driver`), so
the layout and the resume behaviour are the local executor's. A task whose worker process dies is retried
``max_retries`` times; a job that still fails is reported with its sequence and error while the
others finish. Nodes of a cluster need the toolkit installed (same version) — the repository is not
uploaded. A node keeps the weights it received in a folder private to its user (mode 0700) and uses a
copy there only when its content has the digest it was shipped with, so a file planted under the
predictable name is replaced, never loaded. Planning (run.json, the configuration check, the run
folders' locks) is the local executor's, so resuming and exclusion behave the same on Ray.
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
import sys
import tempfile
from collections import Counter, deque
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from toolkit.core import plugin_files
from toolkit.core.errors import ToolkitError, first_line
from toolkit.run.plan import Job, JobFailure, Plan
from toolkit.run.spec import FILE_PARAMS, RunSpec
from toolkit.run.stepper import SequenceResult, track_sequence_group
from toolkit.run.threads import THREAD_VARIABLES, set_thread_count

INSTALL_HINT = 'pip install ".[ray]"'


def import_ray():
    try:
        import ray
    except ImportError:
        raise ToolkitError(f"--executor ray needs Ray, which is not installed here: {INSTALL_HINT} "
                           f"(or pip install \"ray[default]>=2.9\")") from None
    return ray


def init_ray(address: Optional[str] = None, num_cpus: Optional[int] = None) -> bool:
    """Connect this process to Ray unless it already is; True when this call did (and must shut down).

    ``address``: ``"local"`` starts a new local instance of ``num_cpus`` CPUs (default: all of them);
    ``"auto"``, ``HOST:PORT`` or ``ray://HOST:PORT`` joins a running cluster; None is ``$RAY_ADDRESS``
    when set (as in a job started by ``ray job submit``), else ``"local"``.
    """
    ray = import_ray()
    if ray.is_initialized():
        return False
    address = address or os.environ.get("RAY_ADDRESS") or "local"
    options = dict(address=address, log_to_driver=True, logging_level="WARNING", configure_logging=True)
    if address == "local":  # explicit: a bare ray.init() would join a cluster `ray start` left on this machine
        # a new local instance turns token authentication on (Ray 2.5x) and says so on every run; the
        # default is right for a private instance, so only the notice goes
        import logging

        logging.getLogger("ray._private.authentication.authentication_token_setup").setLevel(logging.ERROR)
        options.update(num_cpus=num_cpus or os.cpu_count() or 1, include_dashboard=False)
    try:
        ray.init(**options)
    except (ConnectionError, RuntimeError, ValueError) as exc:
        where = "locally" if address == "local" else f"at {address}"
        raise ToolkitError(f"cannot start or join Ray {where}: {first_line(exc, limit=None)}") from None
    return True


# -- what travels to a task --------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class ShippedFiles:
    """A weights file or folder by content; a node writes it once, under its digest."""

    name: str
    is_dir: bool
    files: tuple  # ((file name, bytes), ...)
    digest: str
    sha256: tuple = ()  # per file, in the order of ``files``: what a node's copy must hash to

    @classmethod
    def pack(cls, path: str) -> "ShippedFiles":
        source = Path(path)
        if source.is_dir():  # NanoTrack's --tracker-weights is a folder holding its two ONNX files
            files = tuple((f.name, f.read_bytes()) for f in sorted(source.iterdir()) if f.is_file())
        else:
            files = ((source.name, source.read_bytes()),)
        digest = hashlib.sha256()
        hashes = tuple(hashlib.sha256(data).digest() for _, data in files)
        for (name, _), sha in zip(files, hashes):
            digest.update(name.encode() + b"\0" + sha)
        return cls(source.name, source.is_dir(), files, digest.hexdigest()[:20], tuple(h.hex() for h in hashes))

    def materialise(self) -> str:
        """Write the files below this node's private weights folder (once) and return the path to pass on.

        A copy already there is used only when its content hashes to what was shipped: its name is
        predictable (the digest), so size alone would trust a planted file; anything else is rewritten.
        """
        from toolkit.core.io import atomic_write_bytes, safe_component

        base = node_weights_dir() / self.digest
        folder = base / safe_component(self.name, "weights") if self.is_dir else base
        hashes = self.sha256 or tuple(hashlib.sha256(data).hexdigest() for _, data in self.files)
        for (name, data), expected in zip(self.files, hashes):
            target = folder / safe_component(name, "weights file")
            if not _has_digest(target, expected):
                atomic_write_bytes(target, data)
        return str(folder if self.is_dir else folder / safe_component(self.name, "weights"))


def node_weights_dir() -> Path:
    """``<tmp>/toolkit-ray-<uid>/weights``: this user's own, mode 0700, so no other user can plant files."""
    uid = os.getuid() if hasattr(os, "getuid") else 0
    base = Path(tempfile.gettempdir()) / f"toolkit-ray-{uid}"
    try:
        base.mkdir(mode=0o700, parents=True, exist_ok=True)
        info = os.lstat(base)
    except OSError as exc:
        raise ToolkitError(f"cannot create the node's weights folder: {exc.strerror or exc}", base) from None
    import stat

    if not stat.S_ISDIR(info.st_mode) or (hasattr(os, "getuid") and info.st_uid != uid):
        raise ToolkitError("the node's weights folder is not a folder owned by this user; remove it", base)
    if info.st_mode & 0o077:
        os.chmod(base, 0o700)  # one made by an older toolkit, or under another umask
    folder = base / "weights"
    folder.mkdir(mode=0o700, exist_ok=True)
    return folder


def _has_digest(path: Path, expected: str) -> bool:
    if path.is_symlink() or not path.is_file():
        return False
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest() == expected


class ShippedSequence:
    """What :func:`toolkit.run.stepper.track_sequence_group` needs of a sequence, from encoded frame bytes."""

    def __init__(self, name: str, ground_truth: np.ndarray, encoded: list[bytes], frame_names: list[str]):
        self.name, self.ground_truth = name, ground_truth
        self.encoded, self.frame_names = encoded, frame_names

    def __len__(self) -> int:
        return len(self.ground_truth)

    def frames(self):
        from datasets.base import SameSize, decode_image  # the local runner's checks and messages

        same_size = SameSize(f"sequence {self.name}")
        for data, path in zip(self.encoded, self.frame_names):
            yield same_size(decode_image(data, path), path)


@dataclasses.dataclass(frozen=True)
class TaskError:
    """A user error inside a task (a bad frame, a bad parameter): reported, never retried."""

    message: str


def _user_plugins(specs: list[RunSpec]) -> list[tuple[str, str, Callable]]:
    """Plug-ins registered in this process at run time (by a script, or a ``--plugins`` file): a worker
    cannot discover them, so they travel, a plug-in file's code by value (its module is not importable
    on the nodes)."""
    from ray import cloudpickle

    for module in plugin_files.loaded_modules():
        cloudpickle.register_pickle_by_value(module)
    found = []
    for spec in specs:
        for plugin in spec.plugins:
            entry = plugin.entry
            shipped = entry.source == "user" or entry.source.startswith(plugin_files.SOURCE_PREFIX)
            if shipped and (plugin.kind, plugin.name, entry.factory) not in found:
                found.append((plugin.kind, plugin.name, entry.factory))
    return found


def _register(plugins: list[tuple[str, str, Callable]]) -> None:
    from toolkit.core.registry import ENHANCERS, TRACKERS

    for kind, name, factory in plugins:
        registry = TRACKERS if kind == "tracker" else ENHANCERS
        if name in registry and registry.get(name).factory is factory:
            continue  # unpickling by reference imported its module, which registered it
        registry.unregister(name)  # a reused worker may hold an older copy
        registry.register(name, factory, source="user")


# -- the task ----------------------------------------------------------------------------------------
def run_task(specs: list[RunSpec], name: str, ground_truth: np.ndarray, encoded: list[bytes],
             frame_names: list[str], files: list[dict], plugins: list, threads: int, use_cuda: bool):
    """One job inside a Ray worker: the boxes and timings of ``specs`` on one sequence.

    ``encoded`` arrives resolved from the object store; ``files`` holds, per spec, the object refs of
    the weights to write locally, keyed by (plug-in kind, parameter).
    """
    import ray

    # runtime_env set the variables before torch or numba could load; OpenCV's pool is set here
    set_thread_count(threads)
    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(threads)
    try:
        _register(plugins)
        local_specs = []
        for spec, refs in zip(specs, files):
            local = {}
            for plugin in spec.plugins:
                params = {key: ray.get(ref).materialise() for (kind, key), ref in refs.items() if kind == plugin.kind}
                if use_cuda and "device" not in plugin.params and plugin.accepts("device"):
                    params["device"] = "cuda"  # the task holds GPUs: learned plug-ins with a device parameter use them
                local[plugin.kind] = plugin.with_params(**params)
            local_specs.append(dataclasses.replace(spec, **local))
        return track_sequence_group(local_specs, ShippedSequence(name, ground_truth, encoded, frame_names))
    except ToolkitError as exc:
        return TaskError(str(exc))


def describe_failure(exc: BaseException, retries: int) -> str:
    """One line for a task that did not come back."""
    from ray import exceptions

    died = tuple(getattr(exceptions, n) for n in ("WorkerCrashedError", "OutOfMemoryError", "NodeDiedError",
                                                  "LocalRayletDiedError") if hasattr(exceptions, n))
    if isinstance(exc, died):
        return (f"worker process died ({type(exc).__name__}), {retries} "
                f"retr{'y' if retries == 1 else 'ies'} exhausted")
    if isinstance(exc, exceptions.RayTaskError) and getattr(exc, "cause", None) is not None:
        exc = exc.cause
    return first_line(exc, with_type=True, limit=None)


# -- the executor ------------------------------------------------------------------------------------
class RayExecutor:
    """Every job as a Ray task of ``cpus_per_job`` CPUs (and ``gpus_per_job`` GPUs), results on the driver.

    ``address`` is as for :func:`init_ray`; a local instance (``num_cpus`` CPUs) lives for the run only.
    When this process is already connected (``ray.init`` called before), that instance is used as is.
    At most ``in_flight`` tasks (default: twice the tasks the cluster runs at once) are submitted
    ahead, and a sequence's frames stay in the object store only while a job of it is pending.
    """

    name = "ray"

    def __init__(self, address: Optional[str] = None, num_cpus: Optional[int] = None, cpus_per_job: float = 1,
                 gpus_per_job: float = 0, max_retries: int = 3, in_flight: Optional[int] = None):
        if cpus_per_job <= 0:
            raise ToolkitError(f"--cpus-per-job must be positive, got {cpus_per_job:g}")
        if gpus_per_job < 0:
            raise ToolkitError(f"--gpus-per-job must be 0 or more, got {gpus_per_job:g}")
        if max_retries < 0:
            raise ToolkitError(f"--max-retries must be 0 or more, got {max_retries}")
        if num_cpus is not None and num_cpus < 1:
            raise ToolkitError("--workers must be at least 1")
        self.address, self.num_cpus = address, num_cpus
        self.cpus_per_job, self.gpus_per_job, self.max_retries = cpus_per_job, gpus_per_job, max_retries
        self.in_flight = in_flight
        self.cluster_cpus: Optional[float] = None
        import_ray()  # a missing Ray is an error before any planning or rendering

    @property
    def device(self) -> Optional[str]:
        """What a task gives plug-ins that take a ``device`` and were given none (recorded in run.json)."""
        return "cuda" if self.gpus_per_job > 0 else None

    @property
    def workers(self) -> int:
        """Processes for the driver's own preparation (rendering synthdark before any task)."""
        return self.num_cpus or os.cpu_count() or 1

    @property
    def describe(self) -> str:
        cpus = f"{self.cluster_cpus:g} CPUs" if self.cluster_cpus is not None else "CPUs unknown"
        gpus = f", {self.gpus_per_job:g} GPU" if self.gpus_per_job else ""
        return f"ray, {cpus}, {self.cpus_per_job:g} per job{gpus}"

    def execute(self, plan: Plan, on_done: Callable[[Job, list[SequenceResult]], None],
                progress: bool = True) -> list[JobFailure]:
        ray = import_ray()
        started = init_ray(self.address, self.num_cpus)
        try:
            return self._execute(ray, plan, on_done, progress)
        finally:
            if started:
                ray.shutdown()

    def _check_resources(self, ray) -> None:
        resources = ray.cluster_resources()
        self.cluster_cpus = float(resources.get("CPU", 0))
        gpus = float(resources.get("GPU", 0))
        # a task asking for more than any cluster has would wait forever instead of failing
        if self.cpus_per_job > self.cluster_cpus:
            raise ToolkitError(f"--cpus-per-job {self.cpus_per_job:g} is more than the {self.cluster_cpus:g} "
                               f"CPUs of the Ray cluster")
        if self.gpus_per_job > gpus:
            raise ToolkitError(f"--gpus-per-job {self.gpus_per_job:g} asks for GPUs the Ray cluster has not "
                               f"({gpus:g} GPUs)")

    def _execute(self, ray, plan: Plan, on_done, progress: bool) -> list[JobFailure]:
        from tqdm import tqdm

        self._check_resources(ray)
        desc = f"{len(plan.specs)} run(s), {self.describe}{plan.describe_done()}"
        with tqdm(total=plan.frames, desc=desc, unit="frame", disable=None if progress else True, leave=True) as bar:
            return _Dispatch(ray, self, plan, on_done, bar).run()

    def remote_task(self, ray, threads: int):
        """:func:`run_task` as a Ray remote function with this executor's resources, retries and threads."""
        return ray.remote(run_task).options(
            num_cpus=self.cpus_per_job, num_gpus=self.gpus_per_job, max_retries=self.max_retries,
            retry_exceptions=False,  # only a dead worker is retried; an exception would only repeat
            runtime_env={"env_vars": {variable: str(threads) for variable in THREAD_VARIABLES}})


def job_order(jobs: list[Job]) -> deque:
    """Jobs of one sequence next to each other, so its frames leave the object store early; the longest
    sequences first, so the last tasks to finish are short ones."""
    by_sequence: dict[str, list[Job]] = {}
    for job in jobs:
        by_sequence.setdefault(job.sequence.name, []).append(job)
    return deque(job for jobs in sorted(by_sequence.values(), key=lambda jobs: -sum(j.frames for j in jobs))
                 for job in jobs)


class _Dispatch:
    """One plan's jobs through Ray: submits tasks while fewer than ``window`` are out, collects each
    one that comes back, and keeps the state they share.

    A sequence's encoded frames go to the object store once, at the first submission of a job of it,
    and leave it after its last job settles; each weights file goes there once. A job that cannot be
    submitted (its frames unreadable), a task that returns a :class:`TaskError`, and a task whose
    worker died after every retry are failures; every other task's outputs go to ``on_done``.
    """

    def __init__(self, ray, executor: RayExecutor, plan: Plan, on_done: Callable[[Job, list[SequenceResult]], None],
                 bar):
        self.ray, self.plan, self.on_done, self.bar = ray, plan, on_done, bar
        self.threads = max(1, int(executor.cpus_per_job))
        self.use_cuda = executor.gpus_per_job > 0
        self.max_retries = executor.max_retries
        self.task = executor.remote_task(ray, self.threads)
        slots = max(1, int(executor.cluster_cpus // executor.cpus_per_job))
        self.window = executor.in_flight or 2 * slots
        self.queue = job_order(plan.jobs)
        self.remaining = Counter(job.sequence.name for job in self.queue)  # sequence name → jobs not settled
        self.frames: dict[str, tuple] = {}  # sequence name → (object ref of its encoded frames, frame paths)
        self.shipped: dict[str, object] = {}  # weights path → object ref of its ShippedFiles
        self.plugins = _user_plugins(plan.specs)
        self.pending: dict = {}  # object ref → job
        self.failures: list[JobFailure] = []

    def run(self) -> list[JobFailure]:
        try:
            while self.queue or self.pending:
                self.fill()
                if self.pending:
                    self.collect()
        except BaseException:  # interrupted: stop the work still out, keep what was written
            for ref in self.pending:
                self.ray.cancel(ref, force=True)
            raise
        return self.failures

    def fill(self) -> None:
        """Submit queued jobs until ``window`` tasks are out; a job that cannot be submitted fails here."""
        while self.queue and len(self.pending) < self.window:
            job = self.queue.popleft()
            try:
                self.pending[self.submit(job)] = job
            except ToolkitError as exc:
                self.fail(job, str(exc))
                self.settle(job)

    def collect(self) -> None:
        """Wait for one task and take what it returned (outputs, a user error, or a dead worker)."""
        ready, _ = self.ray.wait(list(self.pending), num_returns=1)
        for ref in ready:
            job = self.pending.pop(ref)
            try:
                outputs = self.ray.get(ref)
            except self.ray.exceptions.RayError as exc:
                if os.environ.get("TOOLKIT_DEBUG"):
                    print(exc, file=sys.stderr)
                self.fail(job, describe_failure(exc, self.max_retries))
            else:
                if isinstance(outputs, TaskError):
                    self.fail(job, outputs.message)
                else:
                    self.on_done(job, outputs)
            self.settle(job)

    def submit(self, job: Job):
        """Start ``job``'s task; its sequence's frames go to the object store first if they are not there."""
        ref, names = self.frames_of(job.sequence)
        return self.task.remote(job.specs, job.sequence.name, np.asarray(job.sequence.ground_truth), ref, names,
                                [self.files_of(spec) for spec in job.specs], self.plugins, self.threads,
                                self.use_cuda)

    def frames_of(self, sequence) -> tuple:
        """(object ref of the sequence's encoded frame files, their paths), read and put there once."""
        if sequence.name not in self.frames:
            paths = sequence.frame_paths  # a missing folder or a count mismatch: ToolkitError
            try:
                encoded = [path.read_bytes() for path in paths]
            except OSError as exc:
                raise ToolkitError(f"cannot read frame: {exc.strerror or exc}", exc.filename) from None
            self.frames[sequence.name] = (self.ray.put(encoded), [str(p) for p in paths])
        return self.frames[sequence.name]

    def files_of(self, spec: RunSpec) -> dict:
        """The object refs of the weights ``spec``'s plug-ins load, keyed by (plug-in kind, parameter)."""
        wanted = {}
        for plugin in spec.plugins:
            for key in FILE_PARAMS:
                path = plugin.params.get(key)
                if path is None and key == "weights" and plugin.accepts("weights"):
                    path = self.plan.weights.get(spec.run_name, {}).get(plugin.kind)  # found by default on the driver
                if path is not None:
                    if str(path) not in self.shipped:
                        self.shipped[str(path)] = self.ray.put(ShippedFiles.pack(str(path)))
                    wanted[(plugin.kind, key)] = self.shipped[str(path)]
        return wanted

    def fail(self, job: Job, error: str) -> None:
        self.failures.append(JobFailure(job.sequence.name, [s.run_name for s in job.specs], error))
        self.bar.set_postfix(failed=len(self.failures))

    def settle(self, job: Job) -> None:
        """``job`` is done with, well or not: count its frames, and free its sequence's frames after its last job."""
        self.remaining[job.sequence.name] -= 1
        if self.remaining[job.sequence.name] == 0:
            self.frames.pop(job.sequence.name, None)  # the last reference: Ray frees the frame bytes
        self.bar.update(job.frames)
