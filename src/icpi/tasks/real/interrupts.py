"""Signals around a call to a real system: a policy executed is recorded before icpi stops.

A real robot executes a policy at most once, so what a signal interrupts matters:

* while an executor is running (`interruptible`), a signal stops it at once: the executor's
  process group is stopped (`icpi.tasks.real.executor`) and the exception says so;
* between the moment an execution's intent is journalled and the moment its outcome is
  (`deferred_interrupts`: milliseconds of writing, and the tracking of a returned video), a
  signal is noted and raised when the section ends, so an answer that came back is never lost
  to a signal that arrived after it.

SIGINT (Ctrl-C), SIGTERM and SIGHUP are handled alike: each raises :class:`Interrupted`, a
``KeyboardInterrupt`` (everything that stops a run on Ctrl-C stops it on all three), whose
`exit_code` is 128 + the signal number (130, 143, 129). `handle_signals` installs this for
the life of a command (``icpi benchmark``, ``improve``, ``dataset collect``). SIGKILL cannot
be handled: the executor's guard then notices that icpi is gone (`icpi.tasks.real.guard`).

Handlers can only be installed in the main thread; elsewhere these context managers do
nothing (a real system's episodes always run in the main thread: one robot, one at a time).
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager

#: the signals that stop a run (SIGHUP does not exist on Windows)
SIGNALS: tuple[signal.Signals, ...] = tuple(
    s for s in (signal.SIGINT, signal.SIGTERM, getattr(signal, "SIGHUP", None)) if s is not None
)


class Interrupted(KeyboardInterrupt):
    """The run was stopped by SIGINT, SIGTERM or SIGHUP (a ``KeyboardInterrupt``).

    `call_state` says what became of an executor call in flight: None when none was, "not
    started" when the signal came before the executor started, "unknown" once it had
    started (it was stopped; whether the robot moved is not known), "executed" when its
    answer had come back (it is recorded)."""

    def __init__(self, signum: int) -> None:
        self.signum = int(signum)
        self.call_state: str | None = None
        super().__init__(self.name)

    def __reduce__(self) -> tuple:
        return (type(self), (self.signum,))

    @property
    def name(self) -> str:
        try:
            return signal.Signals(self.signum).name
        except ValueError:  # pragma: no cover - not one of ours
            return f"signal {self.signum}"

    @property
    def exit_code(self) -> int:
        """The exit status of a process killed by this signal, by shell convention."""
        return 128 + self.signum


class _State:
    """Module state, touched only in the main thread (where handlers run)."""

    deferring = 0  # depth of deferred_interrupts sections
    open = 0  # depth of interruptible sections inside them
    pending: int | None = None


_state = _State()


def _handler(signum: int, frame: object) -> None:
    if _state.deferring and not _state.open:
        if _state.pending is None:
            _state.pending = signum
        return
    raise Interrupted(signum)


def _in_main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


@contextmanager
def _handlers() -> Iterator[None]:
    previous = {s: signal.getsignal(s) for s in SIGNALS}
    for s in SIGNALS:
        signal.signal(s, _handler)
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler if handler is not None else signal.SIG_DFL)


@contextmanager
def handle_signals() -> Iterator[None]:
    """SIGINT, SIGTERM and SIGHUP raise :class:`Interrupted` while inside (main thread)."""
    if not _in_main_thread():
        yield
        return
    with _handlers():
        yield


@contextmanager
def deferred_interrupts() -> Iterator[None]:
    """Inside, a signal is noted instead of raised (except within `interruptible`); the
    first one noted is raised as :class:`Interrupted` when the outermost section ends."""
    if not _in_main_thread():
        yield
        return
    outermost = _state.deferring == 0
    context = _handlers() if outermost else _nothing()
    signum = None
    with context:
        _state.deferring += 1
        try:
            yield
        finally:
            _state.deferring -= 1
            if outermost:  # an exception leaving the section stops the run anyway
                signum, _state.pending = _state.pending, None
    if signum is not None:
        raise Interrupted(signum)


@contextmanager
def interruptible() -> Iterator[None]:
    """Inside a deferred section, signals raise at once again; one noted before entering is
    raised on entry (so nothing starts after a signal). Outside one, nothing changes."""
    if not _in_main_thread() or not _state.deferring:
        yield
        return
    if _state.pending is not None:
        signum, _state.pending = _state.pending, None
        raise Interrupted(signum)
    _state.open += 1
    try:
        yield
    finally:
        _state.open -= 1


@contextmanager
def _nothing() -> Iterator[None]:
    yield


def pending() -> int | None:
    """The signal noted in the current deferred section, if any (for tests and messages)."""
    return _state.pending
