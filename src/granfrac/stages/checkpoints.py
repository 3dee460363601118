"""When a long stage writes its checkpoint by time: ``loading.checkpoint_minutes`` after the
last one (or the start), beside the every-``checkpoint_every``-steps rule, so that a stop
without warning (SIGKILL, a crash, the machine going down) loses at most those minutes whatever
the speed of a step. The clock is injected for tests."""

from __future__ import annotations

import time
from typing import Callable


class CheckpointClock:
    """``due()`` once ``minutes`` have passed since the start or the last ``written()``."""

    def __init__(self, minutes: float, clock: Callable[[], float] = time.monotonic) -> None:
        self._interval = 60.0 * minutes
        self._clock = clock
        self._last = clock()

    def due(self) -> bool:
        return self._clock() - self._last >= self._interval

    def written(self) -> None:
        self._last = self._clock()
