"""Stop a long stage cleanly on SIGINT or SIGTERM: finish the step, checkpoint, then exit.

Inside ``stop_requests()`` (in the main thread) SIGINT (Ctrl-C) and SIGTERM (what a batch
scheduler sends at its time limit) set a flag instead of stopping the process. The stage's step
loop reads the flag once per step: it finishes that step, writes its checkpoint (atomically,
io.hdf5.atomic_write) and raises ``Interrupted``, whose exit code is 128 + the signal number
(130, 143), as a shell reports a process stopped by that signal. A second signal while the
checkpoint is being written is only counted: the write goes on to its end.

A signal that comes when no step loop is left to read it (during the stage's last write, say)
is raised again as the context ends: ``KeyboardInterrupt`` for SIGINT, ``Terminated`` for
SIGTERM, which the command line reports with the same exit codes.

Python delivers signals to its main thread only. A stage run in another thread (a Dask
worker's task) reads the process's request, which ``catch_in_process`` sets up from the main
thread (the sweep does so in every worker); without it the flag is never set there.
"""

from __future__ import annotations

import os
import signal
import socket
import threading
from contextlib import contextmanager
from typing import Iterator

SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised like the KeyboardInterrupt of SIGINT where no stage loop catches it."""

    signum = signal.SIGTERM


class StopRequest:
    """The signal that asked the stage to stop (``signum``, None until one comes) and how many
    came."""

    def __init__(self) -> None:
        self.signum: int | None = None
        self.count = 0

    def __bool__(self) -> bool:
        return self.signum is not None

    def _receive(self, signum: int, frame) -> None:
        if self.signum is None:
            self.signum = signum
        self.count += 1


def _raise_terminated(signum: int, frame) -> None:
    raise Terminated


@contextmanager
def terminate_as_interrupt() -> Iterator[None]:
    """For the time of the block, SIGTERM raises ``Terminated`` as SIGINT raises
    KeyboardInterrupt, so that the files being written are cleaned up (io.hdf5.atomic_write)
    and the command line reports it, outside the step loops that checkpoint."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


class Stopped(Exception):
    """A step loop read a stop request and stopped between two steps (``check``); the stage
    that runs it turns this into ``Interrupted`` once it has saved what it can."""

    def __init__(self, phase: str, step: int) -> None:
        self.phase, self.step = phase, step
        super().__init__(f"stopped in {phase} after step {step}")


# The requests of the stop_requests blocks being run, innermost last: signals are the process's,
# so the loops deep inside a stage read them here rather than through every call between.
_active: list[StopRequest] = []
# The request that catch_in_process set up, for the stages run in other threads.
_in_process: list[StopRequest] = []


def check(phase: str, step: int) -> None:
    """Raise ``Stopped`` if a signal asked the innermost ``stop_requests`` block (or, off the
    main thread, the process) to stop."""
    if threading.current_thread() is not threading.main_thread():
        if _in_process and _in_process[0]:
            raise Stopped(phase, step)
    elif _active and _active[-1]:
        raise Stopped(phase, step)


def catch_in_process() -> None:
    """From the main thread: SIGINT and SIGTERM set, for the rest of the process's life, the
    request that the stages run in its other threads read (a Dask worker's tasks); the process
    itself goes on until it is stopped otherwise (SIGKILL, its nanny). Off the main thread
    (workers in the process that runs the sweep) it does nothing: the signals are the main
    thread's there."""
    if threading.current_thread() is not threading.main_thread():
        return
    if not _in_process:
        _in_process.append(StopRequest())
        for signum in SIGNALS:
            signal.signal(signum, _in_process[0]._receive)


@contextmanager
def stop_requests() -> Iterator[StopRequest]:
    """Catch SIGINT and SIGTERM as a ``StopRequest`` for the time of the block; the previous
    handlers are put back after it. A stage acts on a request by raising (``Interrupted``);
    a request left when the block ends normally is raised again then (module docstring)."""
    if threading.current_thread() is not threading.main_thread():
        yield _in_process[0] if _in_process else StopRequest()
        return
    request = StopRequest()
    previous = {signum: signal.signal(signum, request._receive) for signum in SIGNALS}
    _active.append(request)
    try:
        yield request
    finally:
        _active.remove(request)
        for signum, handler in previous.items():
            signal.signal(signum, handler)
    if request:
        raise Terminated if request.signum == signal.SIGTERM else KeyboardInterrupt


def process_attrs() -> dict[str, object]:
    """``pid`` and ``host`` of this process, recorded in a checkpoint so that ``granfrac
    status`` can tell a run still going from one stopped without a word (SIGKILL, a crash)."""
    return dict(pid=os.getpid(), host=socket.gethostname())


def request_stop(signum: int) -> None:
    """Set the process's request as ``signum`` would (a sweep asks its workers so)."""
    if _in_process:
        _in_process[0]._receive(signum, None)
