"""Progress of long stages: the callback stages call, and the renderers the command line owns.

A stage reports with ``progress(phase, done, total, **fields)``: ``phase`` names what runs
(``"deposit"``, ``"compaction"``, ``"load"``), ``done`` and ``total`` measure it in any unit
(steps, strain; ``total`` None when unknown) and ``fields`` are a few short numbers to show
(``phi=0.81, iters=42``). A stage prints nothing itself.
"""

from __future__ import annotations

import time
from typing import Callable, Protocol, TextIO


class Progress(Protocol):
    """The signature of a progress callback."""

    def __call__(self, phase: str, done: float, total: float | None, **fields: float) -> None: ...


def null_progress(phase: str, done: float, total: float | None, **fields: float) -> None:
    """A progress callback that shows nothing (library use, tests)."""


def make_reporter(stream: TextIO, *, interval: float = 5.0,
                  clock: Callable[[], float] = time.monotonic) -> "Reporter":
    """A progress callback that writes to ``stream``; call its ``close()`` at the end.

    On a terminal: a live bar per phase with ETA and the fields. Elsewhere (CI, logs): a plain
    line at most every ``interval`` seconds, plus the last state of each phase.
    """
    if getattr(stream, "isatty", lambda: False)():
        return _BarReporter(stream)
    return _LineReporter(stream, interval, clock)


class Reporter:
    """A progress callback with a ``close()``; also a context manager that closes itself."""

    def __call__(self, phase: str, done: float, total: float | None, **fields: float) -> None:
        raise NotImplementedError

    def close(self) -> None:
        raise NotImplementedError

    def __enter__(self) -> "Reporter":
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()


class _LineReporter(Reporter):
    """Plain lines, throttled: ``[load] 1200/5000 24% elapsed 0:01:02 eta 0:03:12 strain=...``."""

    def __init__(self, stream: TextIO, interval: float, clock: Callable[[], float]) -> None:
        self._stream, self._interval, self._clock = stream, interval, clock
        self._phase: str | None = None
        self._phase_start = 0.0
        self._last_line: float | None = None
        self._pending: str | None = None  # the latest state, if not yet written

    def __call__(self, phase: str, done: float, total: float | None, **fields: float) -> None:
        now = self._clock()
        if phase != self._phase:
            self._write_pending()
            self._phase, self._phase_start = phase, now
        self._pending = self._line(phase, done, total, now - self._phase_start, fields)
        if self._last_line is None or now - self._last_line >= self._interval:
            self._write_pending()
            self._last_line = now

    def close(self) -> None:
        self._write_pending()

    def _write_pending(self) -> None:
        if self._pending is not None:
            self._stream.write(self._pending + "\n")
            self._stream.flush()
            self._pending = None

    @staticmethod
    def _line(phase: str, done: float, total: float | None, elapsed: float,
              fields: dict[str, float]) -> str:
        parts = [f"[{phase}]"]
        if total:
            parts += [f"{_number(done)}/{_number(total)}", f"{100 * done / total:.0f}%"]
        else:
            parts.append(_number(done))
        parts.append(f"elapsed {_duration(elapsed)}")
        if total and done > 0 and elapsed > 0:
            parts.append(f"eta {_duration(elapsed * (total - done) / done)}")
        if fields:
            parts.append(_fields_text(fields))
        return " ".join(parts)


class _BarReporter(Reporter):
    """A rich progress bar per phase, with percentage, elapsed time, ETA and the fields."""

    def __init__(self, stream: TextIO) -> None:
        from rich.console import Console
        from rich.progress import (BarColumn, Progress, TaskProgressColumn, TextColumn,
                                   TimeElapsedColumn, TimeRemainingColumn)

        self._bar = Progress(TextColumn("{task.description}"), BarColumn(), TaskProgressColumn(),
                             TimeElapsedColumn(), TextColumn("eta"), TimeRemainingColumn(),
                             TextColumn("{task.fields[info]}"), console=Console(file=stream))
        self._tasks: dict[str, int] = {}
        self._bar.start()

    def __call__(self, phase: str, done: float, total: float | None, **fields: float) -> None:
        if phase not in self._tasks:
            self._tasks[phase] = self._bar.add_task(phase, total=total, info="")
        self._bar.update(self._tasks[phase], completed=done, total=total,
                         info=_fields_text(fields))

    def close(self) -> None:
        self._bar.stop()


def _fields_text(fields: dict[str, float]) -> str:
    return " ".join(f"{name}={_number(value)}" for name, value in fields.items())


def _number(value: float) -> str:
    if isinstance(value, int) or float(value).is_integer() and abs(value) < 1e9:
        return str(int(value))
    return f"{value:.4g}"


def _duration(seconds: float) -> str:
    seconds = int(round(seconds))
    return f"{seconds // 3600}:{seconds // 60 % 60:02d}:{seconds % 60:02d}"
