"""Wall-time accounting of engine kernels for the bench scripts (not a benchmark itself)."""

from __future__ import annotations

import time


class Timer:
    """Wraps a kernel and adds up its wall time."""

    def __init__(self, function):
        self.function, self.total = function, 0.0

    def __call__(self, *args):
        start = time.perf_counter()
        out = self.function(*args)
        self.total += time.perf_counter() - start
        return out


class timed_kernels:
    """Within the block, the named functions of ``module`` are Timers (``self.timers``)."""

    def __init__(self, module, names):
        self.module, self.timers = module, {name: Timer(getattr(module, name)) for name in names}

    def __enter__(self):
        for name, timer in self.timers.items():
            setattr(self.module, name, timer)
        return self.timers

    def __exit__(self, *exc):
        for name, timer in self.timers.items():
            setattr(self.module, name, timer.function)
