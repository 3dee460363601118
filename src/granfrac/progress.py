"""Progress of long stages: the callback stages call, and the renderers the command line owns.

A stage reports with ``progress(phase, done, total, until=None, **fields)``: ``phase`` names
what runs (``"deposit"``, ``"compaction"``, ``"load"``), ``done`` and ``total`` measure it in any
unit (steps, strain; ``total`` None when unknown) and ``fields`` are a few short numbers to show
(``phi=0.81, iters=42``). ``until`` names ``total`` when it is a bound that the phase may stop
well before (the load's ``max_strain``): the ETA is then shown as what it is, an upper bound,
``eta <= 1:02:03 (to max_strain)``. A ``steps`` field (the step count) adds the steps per
second since the phase began. A stage prints nothing itself. Rates and ETAs leave out the
time that ``paused`` counts (the command line's: Numba compiling, granfrac.compiling), which
says nothing of how fast the phase goes; the elapsed time is the wall's.
"""

from __future__ import annotations

import time
from typing import Callable, Protocol, TextIO


class Progress(Protocol):
    """The signature of a progress callback."""

    def __call__(self, phase: str, done: float, total: float | None, until: str | None = None,
                 **fields: float) -> None: ...


def null_progress(phase: str, done: float, total: float | None, until: str | None = None,
                  **fields: float) -> None:
    """A progress callback that shows nothing (library use, tests)."""


def make_reporter(stream: TextIO, *, interval: float = 5.0,
                  clock: Callable[[], float] = time.monotonic,
                  paused: Callable[[], float] = lambda: 0.0) -> "Reporter":
    """A progress callback that writes to ``stream``; call its ``close()`` at the end.

    On a terminal: a live bar per phase with ETA and the fields. Elsewhere (CI, logs): a plain
    line at most every ``interval`` seconds, plus the last state of each phase. ``paused()``:
    the seconds so far, on ``clock``, to leave out of the rates and ETAs.
    """
    if getattr(stream, "isatty", lambda: False)():
        return _BarReporter(stream, clock, paused)
    return _LineReporter(stream, interval, clock, paused)


class Reporter:
    """A progress callback with a ``close()``; also a context manager that closes itself."""

    def __call__(self, phase: str, done: float, total: float | None, until: str | None = None,
                 **fields: float) -> None:
        raise NotImplementedError

    def close(self) -> None:
        raise NotImplementedError

    def __enter__(self) -> "Reporter":
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()


class _PhaseRate:
    """How fast a phase goes since it began (or resumed): its ``done`` and its steps per
    second, from the first report of the phase, over its time but the paused seconds."""

    def __init__(self, now: float, paused: float, done: float, steps: float | None) -> None:
        self.start, self.paused0, self.done0, self.steps0 = now, paused, done, steps

    def _running(self, now: float, paused: float) -> float:
        return now - self.start - (paused - self.paused0)

    def eta(self, now: float, paused: float, done: float, total: float | None) -> float | None:
        """Seconds to ``total`` at the mean rate so far, or None if it cannot be told."""
        running, gained = self._running(now, paused), done - self.done0
        if not total or running <= 0 or gained <= 0:
            return None
        return running * (total - done) / gained

    def steps_per_second(self, now: float, paused: float, steps: float | None) -> float | None:
        running = self._running(now, paused)
        if steps is None or self.steps0 is None or running <= 0:
            return None
        return (steps - self.steps0) / running


def _eta_text(seconds: float | None, until: str | None) -> str:
    """``eta 0:01:02``, or ``eta <= 0:01:02 (to max_strain)`` for a bound; "" if unknown."""
    if seconds is None:
        return ""
    if until:
        return f"eta <= {_duration(seconds)} (to {until})"
    return f"eta {_duration(seconds)}"


def _rate_text(rate: float | None) -> str:
    if rate is None:
        return ""
    return f"{rate:.0f} steps/s" if rate >= 10 else f"{rate:.2g} steps/s"


class _LineReporter(Reporter):
    """Plain lines, throttled: ``[load] 0.0012/0.05 2% elapsed 0:01:02 eta <= 0:49:12 (to
    max_strain) 320 steps/s strain=...``."""

    def __init__(self, stream: TextIO, interval: float, clock: Callable[[], float],
                 paused: Callable[[], float]) -> None:
        self._stream, self._interval, self._clock, self._paused = stream, interval, clock, paused
        self._phase: str | None = None
        self._rate = _PhaseRate(0.0, 0.0, 0.0, None)
        self._last_line: float | None = None
        self._pending: str | None = None  # the latest state, if not yet written

    def __call__(self, phase: str, done: float, total: float | None, until: str | None = None,
                 **fields: float) -> None:
        now, paused = self._clock(), self._paused()
        if phase != self._phase:
            self._write_pending()
            self._phase, self._rate = phase, _PhaseRate(now, paused, done, fields.get("steps"))
        self._pending = self._line(phase, done, total, until, now, paused, fields)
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

    def _line(self, phase: str, done: float, total: float | None, until: str | None,
              now: float, paused: float, fields: dict[str, float]) -> str:
        parts = [f"[{phase}]"]
        if total:
            parts += [f"{_number(done)}/{_number(total)}", f"{100 * done / total:.0f}%"]
        else:
            parts.append(_number(done))
        parts.append(f"elapsed {_duration(now - self._rate.start)}")
        parts.append(_eta_text(self._rate.eta(now, paused, done, total), until))
        parts.append(_rate_text(self._rate.steps_per_second(now, paused, fields.get("steps"))))
        if fields:
            parts.append(_fields_text(fields))
        return " ".join(part for part in parts if part)


class _BarReporter(Reporter):
    """A rich progress bar per phase, with percentage, elapsed time, ETA (``eta <=`` and the
    bound's name when ``total`` is a bound), steps per second and the fields."""

    def __init__(self, stream: TextIO, clock: Callable[[], float],
                 paused: Callable[[], float]) -> None:
        from rich.console import Console
        from rich.progress import (BarColumn, Progress, TaskProgressColumn, TextColumn,
                                   TimeElapsedColumn, TimeRemainingColumn)

        self._bar = Progress(TextColumn("{task.description}"), BarColumn(), TaskProgressColumn(),
                             TimeElapsedColumn(), TextColumn("{task.fields[eta]}"),
                             TimeRemainingColumn(), TextColumn("{task.fields[info]}"),
                             console=Console(file=stream))
        self._clock, self._paused = clock, paused
        self._tasks: dict[str, tuple[int, _PhaseRate]] = {}
        self._bar.start()

    def __call__(self, phase: str, done: float, total: float | None, until: str | None = None,
                 **fields: float) -> None:
        now, paused = self._clock(), self._paused()
        if phase not in self._tasks:
            self._tasks[phase] = (self._bar.add_task(phase, total=total, eta="", info=""),
                                  _PhaseRate(now, paused, done, fields.get("steps")))
        task, rate = self._tasks[phase]
        info = [f"(to {until})" if until else "",
                _rate_text(rate.steps_per_second(now, paused, fields.get("steps"))),
                _fields_text(fields)]
        self._bar.update(task, completed=done, total=total, eta="eta <=" if until else "eta",
                         info=" ".join(part for part in info if part))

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
