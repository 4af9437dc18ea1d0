"""Shared fixtures: the read-only reference data in ``../shared`` and an isolated cache.

With ``REQUIRE_SHARED=1`` (CI) a test that needs ``../shared`` fails when it is missing instead of
being skipped.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"

if os.environ.get("PYTEST_XDIST_WORKER"):
    # Two workers on two cores: each one's torch (OpenMP) and numba pools on one thread, so four
    # threads do not spin against each other at every barrier (the goldens' own setting; a test that
    # needs more threads sets them). Set before any test module imports torch; subprocesses inherit it.
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    os.environ.setdefault("MKL_NUM_THREADS", "1")


#: The slowest modules, first. pytest-xdist's ``--dist loadfile`` keeps a module on one worker and
#: hands out modules in collection order (its default order, by number of tests, would start the
#: two-test, two-minute demo module last), so these start first and the small ones fill in around
#: them; the rest follow in their usual order. The order also suits the warm-up: the demo's worker
#: waits for LIME's compile (and is handed the third module at once, to run after the demo: a
#: LIME-free one), while the other worker runs the LIME-free modules that come next.
SLOW_FIRST = (
    "tests/toolkit/commands/test_demo.py",
    "tests/toolkit/commands/test_track.py",
    "tests/enhancers/test_enlightengan.py",
    "tests/datasets/test_synthdark.py",
    "tests/toolkit/run/test_ray.py",
    "tests/trackers/test_dimp.py",
)
#: Modules that never run LIME: in a whole-suite run they go ahead while LIME's kernels are still
#: compiling; every other test waits for that compile (tests/numba_warmup.py), so that nothing
#: compiles them a second time.
WITHOUT_LIME = frozenset({
    "tests/toolkit/commands/test_demo.py",
    "tests/toolkit/commands/test_track.py",
    "tests/enhancers/test_enlightengan.py",
    "tests/datasets/test_synthdark.py",
})
WARMUP_TIMEOUT = 1800  # seconds a test waits for a warm-up group before failing


def pytest_configure(config):
    if hasattr(config.option, "loadscopereorder"):  # pytest-xdist: keep the order SLOW_FIRST gives
        config.option.loadscopereorder = False
    if os.environ.get("PYTEST_XDIST_WORKER"):
        import numba

        numba.set_num_threads(1)  # the main thread's, where the tests run (see OMP_NUM_THREADS above)


def pytest_collection_modifyitems(session, config, items):
    rank = {path: i for i, path in enumerate(SLOW_FIRST)}
    items.sort(key=lambda item: rank.get(_module(item), len(SLOW_FIRST)))  # stable: the rest keep their order


def _module(item) -> str:
    return item.nodeid.split("::")[0]


@pytest.hookimpl(tryfirst=True)
def pytest_sessionstart(session):
    """A whole-suite run (not one file or test, not an xdist worker, not a nested pytest) first starts
    ``tests/numba_warmup.py``, its two groups side by side; the tests wait for them in
    :func:`pytest_runtest_setup`."""
    params = session.config.invocation_params
    if os.environ.get("PYTEST_XDIST_WORKER") or os.environ.get("TOOLKIT_TESTS_WARMUP"):
        return
    if any(Path(params.dir, arg.split("::")[0]).exists() for arg in params.args if not arg.startswith("-")):
        return
    import tempfile

    folder = tempfile.mkdtemp(prefix="toolkit-tests-warmup-")
    os.environ["TOOLKIT_TESTS_WARMUP"] = folder  # before pytest-xdist starts its workers: they inherit it
    script = str(Path(__file__).with_name("numba_warmup.py"))
    session.config._numba_warmup = (folder, [subprocess.Popen([sys.executable, script, "--done", folder, group])
                                             for group in ("lime", "others")])


_warmed: set[str] = set()


@pytest.hookimpl(tryfirst=True)
def pytest_runtest_setup(item):
    """Before a test (and its fixtures), wait for the warm-up groups it needs: every test for the
    small kernels, every module but WITHOUT_LIME's for LIME's."""
    folder = os.environ.get("TOOLKIT_TESTS_WARMUP")
    if not folder:
        return
    for group in ("others",) if _module(item) in WITHOUT_LIME else ("others", "lime"):
        if group in _warmed:
            continue
        done, deadline = Path(folder, f"{group}.done"), time.monotonic() + WARMUP_TIMEOUT
        while not done.exists() and time.monotonic() < deadline:
            time.sleep(0.2)
        if not done.exists() or done.read_text() != "ok":
            pytest.fail(f"tests/numba_warmup.py {group} failed or did not finish (its output is above)", pytrace=False)
        _warmed.add(group)


def pytest_sessionfinish(session, exitstatus):
    warmup = getattr(session.config, "_numba_warmup", None)
    if warmup is None:
        return
    folder, groups = warmup
    if any([group.wait() != 0 for group in groups]) and session.exitstatus == 0:  # a list: wait for both
        print("\ntests/numba_warmup.py failed (its output is above)", file=sys.stderr)
        session.exitstatus = 1
    shutil.rmtree(folder, ignore_errors=True)


def shared_path(*parts: str) -> Path:
    path = SHARED.joinpath(*parts)
    if not path.exists():
        message = f"reference data not found: {path}"
        if os.environ.get("REQUIRE_SHARED") == "1":
            pytest.fail(message + " (REQUIRE_SHARED=1)")
        pytest.skip(message)
    return path


def require_module(name: str, extra: str):
    """Import an optional extra's module, or skip the calling test module with the reason; with
    ``REQUIRE_EXTRAS=1`` (CI, where the Makefile installs every extra) a missing one fails instead."""
    import importlib

    try:
        return importlib.import_module(name)
    except ImportError as exc:
        message = f"{name} is not installed ({type(exc).__name__}); it comes with pip install -e \".[{extra}]\""
        if os.environ.get("REQUIRE_EXTRAS") == "1":
            pytest.fail(message + " (REQUIRE_EXTRAS=1)", pytrace=False)
        pytest.skip(message, allow_module_level=True)


@pytest.fixture
def uav123_mini() -> Path:
    return shared_path("data", "uav123_mini")


@pytest.fixture(scope="session")
def real_night() -> dict:
    """Brightness and noise of the real UAVDark135 person11 night frames: the camera model's targets."""
    import cv2

    from datasets.camera import frame_statistics

    frames = sorted(shared_path("data", "uavdark135_person11").glob("*.jpg"))
    stats = [frame_statistics(cv2.imread(str(p))) for p in frames[::4]]
    means = [s.mean for s in stats]
    return {"mean": sum(means) / len(means), "mean_min": min(means), "mean_max": max(means),
            "noise": sum(s.noise for s in stats) / len(stats)}


@pytest.fixture(scope="session", autouse=True)
def _isolated_cache(tmp_path_factory):
    """Generated data goes to a per-session cache unless the caller chose one (keeps ~/.cache clean).

    Under pytest-xdist the workers share one cache beside their own temporary folders, so a synthdark
    render that one worker made serves the other (``build_once`` lets one build while the other
    waits)."""
    if "TOOLKIT_CACHE" not in os.environ:
        if os.environ.get("PYTEST_XDIST_WORKER"):
            shared = tmp_path_factory.getbasetemp().parent / "toolkit-cache"
            shared.mkdir(exist_ok=True)
            os.environ["TOOLKIT_CACHE"] = str(shared)
        else:
            os.environ["TOOLKIT_CACHE"] = str(tmp_path_factory.mktemp("toolkit-cache"))
    yield


def assert_killed_run_resumes(cmd: list[str], folder: Path, timeout: float) -> None:
    """Start ``toolkit run`` (``cmd``: ``python -m toolkit run …`` on the ``rendered`` dataset), SIGKILL it
    once a first sequence's result exists, then check that every result left is complete, that a
    rerun in this process finishes the rest without redoing those, and that no temporary is left."""
    import signal
    import subprocess
    import sys
    import time

    from toolkit.cli import main
    from toolkit.core.io import read_boxes
    from toolkit.core.registry import create_dataset

    assert cmd[:4] == [sys.executable, "-m", "toolkit", "run"]
    proc = subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + timeout
    while not list(folder.glob("render*[0-9].txt")) and time.time() < deadline and proc.poll() is None:
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    dataset = create_dataset("rendered")
    finished = [s for s in dataset if (folder / f"{s.name}.txt").exists()]
    assert 1 <= len(finished) < len(dataset), "the kill should land between sequences"
    for seq in finished:  # whatever exists is complete
        assert len(read_boxes(folder / f"{seq.name}.txt")) == len(seq)
    stamps = {s.name: (folder / f"{s.name}.txt").stat().st_mtime_ns for s in finished}
    assert main(cmd[3:]) == 0
    for seq in dataset:
        assert len(read_boxes(folder / f"{seq.name}.txt")) == len(seq)
    assert stamps == {s.name: (folder / f"{s.name}.txt").stat().st_mtime_ns for s in finished}  # skipped
    assert not list(folder.glob(".*.tmp"))
