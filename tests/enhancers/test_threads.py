"""Thread counts change an enhancer's time, never its pixels, and a call on shared cores uses no
more threads than there are idle cores (:mod:`toolkit.core.cores`)."""

from __future__ import annotations

import cv2
import numba
import numpy as np
import pytest
import torch

from tests.conftest import shared_path
from toolkit.core import cores
from toolkit.core.registry import create_enhancer


@pytest.fixture(scope="module")
def night_crop():
    # 181×333: above the 320 px tracking bound, so the learned enhancers' upsampling kernels run too
    return np.ascontiguousarray(cv2.imread(str(shared_path("data", "uavdark135_person11", "00001.jpg")))[400:581, 700:1033])


@pytest.mark.parametrize("name", ["lime", "darklighter", "zerodce"])
def test_output_is_the_same_on_one_and_two_threads(name, night_crop, monkeypatch):
    monkeypatch.setattr(cores, "idle_cores", lambda enough=0: None)  # no adaptation: the counts asked
    enhancer = create_enhancer(name)
    saved = torch.get_num_threads(), numba.get_num_threads()
    try:
        outputs = []
        for threads in (1, 2):
            torch.set_num_threads(threads)
            numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
            outputs.append(enhancer(night_crop))
    finally:
        torch.set_num_threads(saved[0])
        numba.set_num_threads(saved[1])
    assert outputs[0].shape == night_crop.shape and (outputs[0] != night_crop).any()
    np.testing.assert_array_equal(outputs[0], outputs[1])


@pytest.mark.parametrize("running, own, cpus, expected", [
    (1, 1, 2, 2),    # quiet: only the caller runs
    (2, 1, 2, 1),    # one busy process beside the caller
    (3, 1, 2, 1),    # two busy processes: still one thread, never zero
    (3, 3, 2, 2),    # the three running are this process's own threads
    (30, 1, 64, 2),  # a container reading its 64-core host's count keeps its threads
])
def test_a_call_uses_no_more_threads_than_idle_cores(running, own, cpus, expected, monkeypatch):
    monkeypatch.setattr(cores, "_recent_busy", cores.deque(maxlen=3))
    monkeypatch.setattr(cores, "_running_tasks", lambda: running)
    monkeypatch.setattr(cores, "_own_running_threads", lambda: own)
    monkeypatch.setattr(cores.os, "cpu_count", lambda: cpus)
    saved = torch.get_num_threads(), numba.get_num_threads()
    torch.set_num_threads(2)
    numba.set_num_threads(min(2, numba.config.NUMBA_NUM_THREADS))
    try:
        seen = []
        enhancer = create_enhancer("identity")
        monkeypatch.setattr(enhancer, "enhance", lambda bgr: seen.append((torch.get_num_threads(),
                                                                         numba.get_num_threads())) or bgr)
        enhancer(np.zeros((8, 8, 3), np.uint8))
        assert seen == [(expected, min(expected, numba.config.NUMBA_NUM_THREADS))]
        assert torch.get_num_threads() == 2  # restored after the call
    finally:
        torch.set_num_threads(saved[0])
        numba.set_num_threads(saved[1])


def test_a_task_runnable_for_an_instant_does_not_take_threads(monkeypatch):
    samples = iter([1, 1, 2, 2, 2])  # quiet, quiet, then another task runnable for three calls
    monkeypatch.setattr(cores, "_recent_busy", cores.deque(maxlen=3))
    monkeypatch.setattr(cores, "_running_tasks", lambda: next(samples))
    monkeypatch.setattr(cores, "_own_running_threads", lambda: 1)
    monkeypatch.setattr(cores.os, "cpu_count", lambda: 2)
    assert [cores.idle_cores(enough=2) for _ in range(5)] == [2, 2, 2, 2, 1]


def test_the_counts_are_read_from_this_machine():
    idle = cores.idle_cores()
    assert idle is None or 0 <= idle <= (__import__("os").cpu_count() or 1)
    assert cores._own_running_threads() >= 1  # the caller itself is running


def test_shared_cores_lines_time_each_count_quiet_and_beside_busy_processes():
    from toolkit.core.timing import busy_processes, contention_lines

    with busy_processes(2):
        children = [p for p in __import__("os").listdir("/proc") if p.isdigit()
                    and open(f"/proc/{p}/stat").read().split()[3] == str(__import__("os").getpid())]
        assert len(children) >= 2
    seen = []
    lines = contention_lines(lambda: seen.append(("adapted", torch.get_num_threads())),
                             lambda: seen.append(("forced", torch.get_num_threads())), calls=2)
    assert [line.split()[0] for line in lines] == ["quiet", "1", "2"]
    assert {("forced", 1), ("forced", 2)} <= set(seen) and all(n in (1, 2) for _, n in seen)
    assert "adapted ÷ 1 thread" in lines[1] and "adapted ÷ 1 thread" not in lines[0]
