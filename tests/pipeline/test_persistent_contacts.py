"""Persistent contacts (contact.persist) against the narrow phase run at every step."""

import numpy as np

from conftest import invoke
from granfrac.io.load import read_load


def test_persistent_contacts_give_the_series_of_the_every_step_narrow_phase(loaded_run,
                                                                           tmp_path):
    """The tiny sample loaded again with ``contact.refresh_distance = 0`` (a narrow phase at
    every step) follows the default run's stress–strain series up to the peak within the
    solver's accuracy: the kept contacts move with their bodies and are refreshed every
    1e-4 d of motion, so their gaps are off by second-order terms only."""
    every_step = tmp_path / "every_step"
    result = invoke("load", loaded_run, "--out", every_step, "--set",
                    "contact.refresh_distance=0")
    assert result.exit_code == 0, result.output
    kept = read_load(loaded_run / "load.h5").series
    full = read_load(every_step / "load.h5").series
    peak = int(np.argmax(full["stress_top"]))
    n = min(len(kept["stress_top"]), len(full["stress_top"]), peak + 1)
    np.testing.assert_array_equal(kept["strain"][:n], full["strain"][:n])
    scale = full["stress_top"][peak]
    for name in ("stress_top", "stress_bottom"):
        difference = np.abs(kept[name][:n] - full[name][:n]).max() / scale
        assert difference < 1e-3, (name, difference)
    assert abs(kept["stress_top"].max() / scale - 1.0) < 1e-2
