"""Typed errors of granfrac, each with the exit code of DESIGN §1.

Library code raises them and never prints or exits; the command line alone turns them into one
or a few lines on stderr and the process exit code (1: simulation failure, 2: bad input).
"""

from __future__ import annotations


class GranfracError(Exception):
    """Base of every error that the command line reports without a traceback."""

    exit_code = 1


class ConfigError(GranfracError):
    """A config file, a ``--set`` override or a stored config is refused."""

    exit_code = 2


class InputFileError(GranfracError):
    """An input file is missing, of the wrong stage, of a newer format, truncated or corrupt."""

    exit_code = 2


class GeometryError(GranfracError):
    """A geometry is refused (too few grains, a degenerate polygon, an empty network...)."""

    exit_code = 2


class CheckpointError(GranfracError):
    """A resume checkpoint is missing or does not match the run it should continue."""

    exit_code = 2


class SimulationError(GranfracError):
    """The simulation failed: divergence, non-convergence beyond limits, stop never reached.

    ``step`` is the step at which it failed (None if not tied to one step) and ``cause`` a short
    machine-readable reason such as ``"nan"``, ``"overlap"`` or ``"max_steps"``; ``reason`` is
    the message without the step.
    """

    exit_code = 1

    def __init__(self, message: str, *, step: int | None = None, cause: str = "") -> None:
        self.step = step
        self.cause = cause
        self.reason = message
        super().__init__(message if step is None else f"step {step}: {message}")


class Interrupted(GranfracError):
    """A stage stopped on SIGINT or SIGTERM after writing what lets it continue
    (stages.interrupt); exit code 128 + the signal number: 130 for SIGINT, 143 for SIGTERM."""

    def __init__(self, message: str, signum: int) -> None:
        self.signum = signum
        self.exit_code = 128 + int(signum)
        super().__init__(message)
