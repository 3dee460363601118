"""One seed for the whole run, one independent random stream per stage and purpose.

Streams are derived with numpy's ``SeedSequence`` from the seed and CRC-32 checksums of the
stage and purpose names, so they are the same in every process and every run (Python's
``hash()`` of a string changes from one process to the next and is never used).
"""

from __future__ import annotations

import zlib

import numpy as np


def stage_rng(seed: int, stage: str, purpose: str) -> np.random.Generator:
    """The generator of ``purpose`` (e.g. ``"diameters"``) within ``stage`` (e.g. ``"pack"``).

    Different (stage, purpose) pairs give independent streams; the same triple always gives the
    same stream.
    """
    if seed < 0:
        raise ValueError(f"seed must be >= 0, got {seed}")
    spawn_key = tuple(zlib.crc32(name.encode("utf-8")) for name in (stage, purpose))
    return np.random.default_rng(np.random.SeedSequence(entropy=seed, spawn_key=spawn_key))
