"""The notice of Numba's compilations (granfrac.compiling): said once at the first, the
outermost compilations timed, nothing said when nothing compiles, no summary after an error,
nothing heard after the block."""

from __future__ import annotations

import itertools

import pytest
from numba import njit
from numba.core import event

from granfrac.compiling import NOTICE, compile_notice


def _new_kernels():
    """Two kernels that nothing has compiled yet, the outer calling the inner."""

    @njit
    def inner(x):
        return x * 2.0

    @njit
    def outer(x):
        return inner(x) + 1.0

    return outer, inner


def test_the_notice_comes_once_and_the_summary_counts_every_kernel():
    outer, _ = _new_kernels()
    said = []
    # One tick per reading: the outermost compilation reads the clock twice, the inner none.
    with compile_notice(said.append, clock=itertools.count().__next__):
        assert said == []
        assert outer(1.0) == 3.0
        assert said == [NOTICE]
    assert said == [NOTICE, "compiled 2 kernels in 1 s (cached for the next runs)"]


def test_kernels_already_compiled_say_nothing():
    outer, _ = _new_kernels()
    outer(1.0)
    said = []
    with compile_notice(said.append):
        outer(2.0)
    assert said == []


def test_no_summary_after_an_error():
    _, inner = _new_kernels()
    said = []
    with pytest.raises(ZeroDivisionError):
        with compile_notice(said.append):
            inner(1.0)
            raise ZeroDivisionError
    assert said == [NOTICE]


def test_nothing_is_heard_after_the_block():
    outer, _ = _new_kernels()
    said = []
    with compile_notice(said.append):
        pass
    outer(1.0)
    assert said == []


def test_the_seconds_so_far_count_the_compilation_under_way():
    """What the progress lines leave out of their rates: the compiling time on the clock,
    growing during a compilation and still after it."""
    now = [0.0]
    with compile_notice(lambda text: None, clock=lambda: now[0]) as compiling:
        now[0] = 1.0
        event.start_event("numba:compile")
        now[0] = 4.0
        assert compiling.seconds_so_far() == 3.0
        event.end_event("numba:compile")
        now[0] = 10.0
        assert compiling.seconds_so_far() == 3.0
