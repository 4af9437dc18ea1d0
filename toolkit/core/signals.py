"""Stopping on a signal at a safe point: SIGINT (Ctrl-C), SIGTERM and SIGHUP become :class:`Interrupted`,
raised where the work can unwind cleanly, never inside a plug-in's native code.

Inside :func:`stop_on_signals` a signal raises at once, except within :func:`signals_held` (the
per-frame loops of ``run``, ``enhance`` and ``track``, and the writing of a job's results), where
it is held and raised at the next :func:`safe_point` (a frame or image boundary) or when the block
ends. Why not raise at once
everywhere: a Python handler that raises while a numba kernel holds the call (LIME's solver) runs
inside numba's own callback into Python, and the exception comes out as a ``SystemError``
("returned a result with an exception set") -- an ``Exception`` that a plug-in's ``except
Exception`` may catch, from a library left in an unknown state. Held to a boundary, the stop comes
from plain Python code, costs one global read per frame, and lands at most one frame late.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from typing import Iterator, Optional

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)

_held: Optional[int] = None  # a signal caught inside signals_held, not raised yet
_holding = 0  # how many signals_held blocks the main thread is in
_note = ""  # what the stop_on_signals in force says was kept


class Interrupted(KeyboardInterrupt):
    """The work was stopped by signal ``signum``; ``note`` says what was kept (for the CLI's one line).
    A KeyboardInterrupt, so ``except Exception`` in a plug-in never swallows it."""

    def __init__(self, signum: int, note: str = ""):
        self.signum, self.note = signum, note
        self.signame = signal.Signals(signum).name
        super().__init__(self.signame)

    @property
    def exit_code(self) -> int:
        return 128 + self.signum  # the shell's convention: 130 for SIGINT, 143 for SIGTERM


def _in_main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


@contextlib.contextmanager
def stop_on_signals(note: str = "", signums=STOP_SIGNALS) -> Iterator[None]:
    """Turn ``signums`` into :class:`Interrupted` (carrying ``note``) in the main thread, so the work
    unwinds: a file being written is removed whole (atomic writes), locks are released, workers
    stopped. Only the first signal stops; later ones, during that cleanup, are ignored. Does nothing
    outside the main thread (signal handlers can only be set there)."""
    global _held, _note
    if not _in_main_thread():
        yield
        return
    caught = []
    _note = note

    def handler(signum, frame):
        global _held
        if caught:
            return
        caught.append(signum)
        if _holding:
            _held = signum
            return
        raise Interrupted(signum, note)

    previous = {s: signal.signal(s, handler) for s in signums}
    try:
        yield
        safe_point()  # a signal still held (its block's end was not reached normally) stops the command
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
        _held, _note = None, ""


@contextlib.contextmanager
def signals_held() -> Iterator[None]:
    """Within this block a stopping signal is held until the next :func:`safe_point`, or the block's
    end. Only in the main thread (where handlers run); nests."""
    global _holding
    if not _in_main_thread():
        yield
        return
    _holding += 1
    try:
        yield
    finally:
        _holding -= 1
    safe_point()


def safe_point() -> None:
    """Raise the held signal, if there is one: call it where stopping leaves nothing half-done."""
    global _held
    if _held is not None and _in_main_thread():
        signum, _held = _held, None
        raise Interrupted(signum, _note)
