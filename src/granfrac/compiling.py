"""Say so while Numba compiles the kernels, which no progress line can show.

Numba compiles a kernel when it is first called with new argument types, unless its cache
(``cache=True``, every granfrac kernel) holds it for this source and machine. The first run after
an install or an update so spends one to three minutes compiling before its first progress
line, and later ones, of kernels that only a later phase calls, in the middle of a stage. Numba
sends a ``numba:compile`` event around each compilation, and none when it loads a kernel from
its cache: ``compile_notice`` listens for them during a command, says at the first one what the
wait is, and at the end how many kernels were compiled in how long; meanwhile it counts the
seconds spent compiling, which the progress lines leave out of their rates and ETAs.
"""

from __future__ import annotations

import time
from contextlib import contextmanager
from typing import Callable, Iterator

from numba.core import event

NOTICE = ("compiling the kernels for this machine: the first run after an install or an update "
          "waits one to three minutes for it, once (later runs load them from Numba's cache)")


class _CompileListener(event.Listener):
    """Counts the compilations and the seconds spent in the outermost ones (a kernel compiles
    the kernels it calls within its own compilation); says NOTICE at the first."""

    def __init__(self, say: Callable[[str], None], clock: Callable[[], float]) -> None:
        self._say, self._clock = say, clock
        self._depth = 0
        self._started = 0.0
        self.kernels = 0
        self.seconds = 0.0

    def on_start(self, _event) -> None:
        if self._depth == 0:
            if self.kernels == 0:
                self._say(NOTICE)
            self._started = self._clock()
        self._depth += 1

    def on_end(self, _event) -> None:
        self._depth -= 1
        self.kernels += 1
        if self._depth == 0:
            self.seconds += self._clock() - self._started

    def seconds_so_far(self) -> float:
        """The seconds spent compiling so far, the compilation under way included."""
        if self._depth == 0:
            return self.seconds
        return self.seconds + self._clock() - self._started


@contextmanager
def compile_notice(say: Callable[[str], None],
                   clock: Callable[[], float] = time.monotonic) -> Iterator[_CompileListener]:
    """Within the block, ``say`` NOTICE when Numba starts its first compilation, and after the
    block (if it ends without an error) how many kernels it compiled and in how many seconds.
    Nothing is said when every kernel came from the cache. Yields the listener, whose
    ``seconds_so_far()`` counts the compiling time on ``clock``."""
    listener = _CompileListener(say, clock)
    with event.install_listener("numba:compile", listener):
        yield listener
    if listener.kernels:
        kernels = f"{listener.kernels} kernel" + ("s" if listener.kernels > 1 else "")
        say(f"compiled {kernels} in {listener.seconds:.0f} s (cached for the next runs)")
