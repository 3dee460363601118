"""Persistent contacts (contact.persist) against the narrow phase run at every step."""

import numpy as np

from conftest import invoke
from granfrac.io.load import read_load


def test_persistent_contacts_give_the_series_of_the_every_step_narrow_phase(loaded_run,
                                                                           tmp_path):
    """The tiny sample loaded with ``contact.refresh_distance = 0`` (a narrow phase at every
    step) against the default (kept contacts, refreshed every 1e-4 d of motion, off by
    second-order terms in between), both with full sweeps (``solver.local_level = 0``) and
    solved to 1e-6. With local sweeps in both, each solve reaches the stop test by a path that
    depends on the sweep before: the solver's noise, not the kept contacts' error, which this
    test bounds. The solver's tolerance leaves noise of its own: the elastic branches differed
    by 1.4e-4 of the peak stress at the default 1e-4, by 9.1e-5 at 1e-5 and by 4.7e-6 at 1e-6
    (measured).

    On the elastic branch, before the first breakage, the wall stresses agree within 1e-5 of
    the peak stress. The same interactions then break at the same records for most of the way
    to the peak (measured: all the way at 1e-6); a burst of breakage is a fast event that
    amplifies any difference (measured at 1e-4 on an earlier packing: 4% of the peak at one
    record of a burst on the bottom wall), so after the first burst only the peak is compared.
    """
    runs = {}
    for name, changes in (("kept", []), ("every_step", ["contact.refresh_distance=0"])):
        runs[name] = tmp_path / name
        options = [item for change in ["solver.local_level=0", "solver.tol=1e-6", *changes]
                   for item in ("--set", change)]
        result = invoke("load", loaded_run, "--out", runs[name], *options)
        assert result.exit_code == 0, result.output
    kept = read_load(runs["kept"] / "load.h5").series
    full = read_load(runs["every_step"] / "load.h5").series
    n = min(len(kept["strain"]), len(full["strain"]))
    np.testing.assert_array_equal(kept["strain"][:n], full["strain"][:n])
    peak = int(np.argmax(full["stress_top"]))
    scale = full["stress_top"][peak]
    elastic = int(np.argmax(full["n_broken"] > 0))
    assert elastic > 100
    for name in ("stress_top", "stress_bottom"):
        difference = np.abs(kept[name][:elastic] - full[name][:elastic]).max() / scale
        assert difference < 1e-5, (name, difference)
    same_breakage = np.flatnonzero(kept["n_broken"][:n] != full["n_broken"][:n])
    assert same_breakage.size == 0 or same_breakage[0] > 0.5 * peak
    assert abs(kept["stress_top"].max() / scale - 1.0) < 0.03
