"""Persistent contacts (contact.persist) against the narrow phase run at every step, and the
distant contacts left out of the rows (contact.distant) against every contact swept."""

import numpy as np

import granfrac.nscd.engine as engine_module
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


def test_distant_contacts_left_out_give_the_series_of_every_contact_swept(loaded_run, tmp_path,
                                                                          monkeypatch):
    """The tiny sample's load (distant contacts left out of the rows, contact.distant) against
    the same load with every contact swept (``DISTANT_GAP`` infinite). The mechanics are the
    same bits up to the peak and beyond: a distant point never takes an impulse, and a step
    is solved again with every contact only where grains fly off (measured: 3 steps, all
    after record 680 of 690). The energies are summed by slices of the rows, which differ, so
    they agree to rounding (measured: 4e-12 of the closure)."""
    monkeypatch.setattr(engine_module, "DISTANT_GAP", np.inf)
    result = invoke("load", loaded_run, "--out", tmp_path / "swept")
    assert result.exit_code == 0, result.output
    left_out = read_load(loaded_run / "load.h5").series
    swept = read_load(tmp_path / "swept" / "load.h5").series
    peak = int(np.argmax(swept["stress_top"]))
    after = peak + (len(swept["strain"]) - peak) // 2
    for name in ("strain", "stress_top", "stress_bottom", "n_broken", "n_contacts",
                 "iterations"):
        np.testing.assert_array_equal(left_out[name][:after], swept[name][:after], err_msg=name)
    for name in ("work_walls", "elastic_energy", "dissipated_friction", "energy_closure"):
        np.testing.assert_allclose(left_out[name][:after], swept[name][:after], rtol=1e-9,
                                   atol=1e-11, err_msg=name)
