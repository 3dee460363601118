"""Stiff and extreme cases on the tiny sample, each with the outcome that docs/stability.md
documents for the 150-grain bench (bench/stability.py): runs and stays bounded, stops, or is
refused. Cases that change only bond or load keys reuse the session's tiny packing with its
stored config rewritten; the others pack 40 grains of their own. (Two grains and the refusal of
collinear centres by the bond stage are in test_load_stage.)"""

import re
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import Delaunay

from conftest import TINY, few_grains, invoke, with_config, write_config
from granfrac.io.bonds import read_bonds
from granfrac.io.load import LoadFile, read_load
from granfrac.io.pack import read_pack
from granfrac.report.summary import axial_stress, quasi_static_mismatch
from granfrac.stages.sample import box_size

# Kinetic energy per grain, a thousandth of the runaway guard's default: quasi-static tests
# of the tiny sample stay below 1e-6, the loading a thousand times faster near 1e-4.
BOUNDED_KINETIC_ENERGY = 1e-3


def assert_bounded(stored: LoadFile) -> None:
    """Every series finite, the kinetic energy per grain far below the runaway guard."""
    for name, values in stored.series.items():
        assert np.isfinite(values).all(), name
    per_grain = stored.series["kinetic_energy"].max() / stored.attrs["n_particles"]
    assert per_grain < BOUNDED_KINETIC_ENERGY


def load_case(packed_run: Path, run_dir: Path, changes: dict) -> LoadFile:
    """The tiny sample loaded with ``changes``: exit code 0 and bounded; its load.h5."""
    run = with_config(packed_run, run_dir, changes)
    result = invoke("load", run)
    assert result.exit_code == 0, result.output
    stored = read_load(run / "load.h5")
    assert_bounded(stored)
    return stored


def elastic_slope(stored: LoadFile, low: float = 2e-4, high: float = 1e-3) -> float:
    """Slope of a least-squares line through the stress–strain records with low <= ε <= high
    (the elastic start of the tiny sample: its first bonds break near ε = 3e-3)."""
    strain = stored.series["strain"]
    window = (strain >= low) & (strain <= high)
    return float(np.polyfit(strain[window], axial_stress(stored.series)[window], 1)[0])


def short(max_strain: float) -> dict:
    return {"loading": {"max_strain": max_strain}}


def test_stiff_implicit_bonds_stay_bounded_and_break_at_once(packed_run, tmp_path):
    """10⁴ times stiffer, same σr: h ω_max far past the explicit limit of 1; the bonds break at
    a strain 10⁴ times smaller, so within the first steps."""
    stored = load_case(packed_run, tmp_path / "run", {"cohesion": {"E": 1.0e4}, **short(2e-4)})
    assert stored.series["broken_fraction"][-1] > 0.5


def test_stiff_bonds_of_the_same_strength_ratio_give_the_same_elastic_slope(
        packed_run, loaded_run, tmp_path):
    """E and σr both 10⁴ times larger: in units of E the same slope, within 20 %. On stiff
    bonds the sweep converges slowly and its relative-change test stops it short: measured 7 to
    12 % low depending on the packing, even at solver.tol = 1e-5 (docs/accuracy.md)."""
    stored = load_case(packed_run, tmp_path / "run",
                       {"cohesion": {"E": 1.0e4, "sigma_r": 50.0}, "solver": {"tol": 1e-5},
                        **short(1e-3)})
    reference = elastic_slope(read_load(loaded_run / "load.h5"))
    assert elastic_slope(stored) / 1.0e4 == pytest.approx(reference, rel=0.2)


STIFF_EXPLICIT = {"cohesion": {"E": 1.0e4, "integration": "explicit"}}


def named_time_step(output: str) -> float:
    """The largest stable time step that the refusal of explicit bonds names."""
    return float(re.search(r"time\.dt <= ([0-9.e+-]+)", output).group(1))


def test_explicit_stiff_bonds_are_refused_with_the_time_step_they_need(packed_run, tmp_path):
    run = with_config(packed_run, tmp_path / "run", STIFF_EXPLICIT)
    result = invoke("load", run)
    assert result.exit_code == 2
    assert not (run / "load.h5").exists()
    assert named_time_step(result.output) < 0.1


def test_explicit_stiff_bonds_run_bounded_just_below_the_named_time_step(packed_run, tmp_path):
    """200 steps at 0.9 of the named step, the bonds unbreakable at this strain (σr scaled
    with E) so that no breakage relieves them."""
    run = with_config(packed_run, tmp_path / "run", STIFF_EXPLICIT)
    h = 0.9 * named_time_step(invoke("load", run).output)
    height = box_size(read_pack(packed_run / "pack.h5").walls)[1]
    travel = 200 * h * TINY["loading"]["velocity"]
    load_case(packed_run, run, {"cohesion": {**STIFF_EXPLICIT["cohesion"], "sigma_r": 50.0},
                                "time": {"dt": h}, **short(travel / height)})


def test_a_time_step_ten_times_larger_keeps_the_elastic_slope(packed_run, loaded_run,
                                                              tmp_path):
    stored = load_case(packed_run, tmp_path / "run", {"time": {"dt": 1.0}, **short(1e-3)})
    reference = elastic_slope(read_load(loaded_run / "load.h5"))
    assert elastic_slope(stored) == pytest.approx(reference, rel=0.02)


def test_unbreakable_bonds_stop_at_the_maximum_strain(packed_run, tmp_path):
    stored = load_case(packed_run, tmp_path / "run",
                       {"cohesion": {"sigma_r": 1.0e3}, **short(1e-3)})
    assert stored.attrs["stop_reason"] == "max_strain"
    assert stored.series["strain"][-1] >= 1e-3
    assert stored.series["n_broken"][-1] == 0


def test_instant_breakage_stops_on_the_stress_drop(packed_run, tmp_path):
    """σr = 1e-7: interactions break from the first steps and the stress drop stops the test
    at once (about half broken by then: 48–60 % on the packings tried)."""
    stored = load_case(packed_run, tmp_path / "run", {"cohesion": {"sigma_r": 1.0e-7}})
    assert stored.attrs["stop_reason"] == "stress_drop"
    assert stored.series["broken_fraction"][-1] > 0.3
    assert stored.series["strain"][-1] < 1e-3


def test_sparse_network_runs_softer(packed_run, loaded_run, tmp_path):
    stored = load_case(packed_run, tmp_path / "run", {"cohesion": {"z_target": 3.0},
                                                      **short(1e-3)})
    coordination = read_bonds(tmp_path / "run" / "bonds.h5").attrs["coordination"]
    assert coordination == pytest.approx(3.0, abs=0.02)
    assert elastic_slope(stored) < 0.5 * elastic_slope(read_load(loaded_run / "load.h5"))


@pytest.mark.parametrize("mu", [0.0, 1.0])
def test_frictionless_and_high_friction_grains_run(packed_run, tmp_path, mu):
    stored = load_case(packed_run, tmp_path / "run", {"contact": {"mu_pp": mu},
                                                      **short(1e-3)})
    assert stored.attrs["non_converged_steps"] == 0


def test_loading_a_thousand_times_faster_is_dynamic(packed_run, loaded_run, tmp_path, caplog):
    """The paper's speed × 1000: the run stays bounded, but the two walls disagree by more
    than half the stress (the quasi-static mismatch says so, and the stage warns) and the
    apparent strength is more than twice the quasi-static one."""
    stored = load_case(packed_run, tmp_path / "run",
                       {"loading": {"velocity": 2.0e-2, "record_every": 1}})
    assert quasi_static_mismatch(stored.series) > 0.5
    assert any("not quasi-static at loading.velocity = 0.02" in record.getMessage()
               for record in caplog.records if record.levelname == "WARNING")
    quasi_static_peak = axial_stress(read_load(loaded_run / "load.h5").series).max()
    assert axial_stress(stored.series).max() > 2 * quasi_static_peak


def is_loose(pack) -> bool:
    """φ at the loose target 0.6 (the base case's is 0.7). The box adjustments after smoothing
    bring 40 grains within 0.011 of it, not always within their 1e-3 (seeds 1–7, packed with
    full and with local sweeps: 0.5893–0.6028; three adjustments are the most, stages.pack)."""
    return abs(pack.attrs["solid_fraction"] - 0.6) < 0.015


def is_polydisperse(pack) -> bool:
    """Diameters uniform in [0.1, 1.9] d: the largest grain five times the smallest, at least."""
    return pack.bodies.radius_eq.max() > 5 * pack.bodies.radius_eq.min()


def has_slivers(pack) -> bool:
    """Some clipped grain lighter than a third of the mean grain (mean mass 1)."""
    return pack.attrs["n_clipped"] > 0 and pack.bodies.mass.min() < 1 / 3


@pytest.mark.parametrize("changes, check", [
    ({"compaction": {"target_solid_fraction": 0.6}}, is_loose),
    ({"particles": {"size_ratio": 0.9}}, is_polydisperse),
    ({"smoothing": {"depth": 0.6, "min_area_fraction": 0.05}}, has_slivers),
], ids=["loose", "size_ratio_0.9", "slivers"])
def test_extreme_packings_pack_and_load(tmp_path, changes, check):
    data = {"particles": {"n": 40}, "compaction": {"target_solid_fraction": 0.7},
            "loading": {**TINY["loading"], "max_strain": 1e-3}}
    for group, values in changes.items():
        data[group] = {**data.get(group, {}), **values}
    config = write_config(tmp_path / "case.yaml", data)
    run = tmp_path / "run"
    assert invoke("pack", config, "--out", run).exit_code == 0
    assert check(read_pack(run / "pack.h5"))
    result = invoke("load", run)
    assert result.exit_code == 0, result.output
    assert_bounded(read_load(run / "load.h5"))


def test_three_grains_bond_into_one_triangle_and_load(packed_run, tmp_path):
    centre = read_pack(packed_run / "pack.h5").bodies.center
    tri = Delaunay(centre)
    keep = tri.simplices[int(tri.find_simplex(centre.mean(axis=0)))]
    run = few_grains(packed_run, tmp_path / "three", keep, fit_walls=True)
    with_config(run, run, {"loading": {"velocity": 1.0e-3}})  # 3 grains: a short sample
    result = invoke("load", run)
    assert result.exit_code == 0, result.output
    assert read_bonds(run / "bonds.h5").attrs["n_pairs"] == 3
    stored = read_load(run / "load.h5")
    assert_bounded(stored)
    assert axial_stress(stored.series).max() > 0


def test_load_refuses_collinear_centres_before_writing_anything(packed_run, tmp_path):
    centers = np.column_stack([np.arange(4.0), np.zeros(4)])
    run = few_grains(packed_run, tmp_path / "line", [0, 1, 2, 3], centers)
    result = invoke("load", run)
    assert result.exit_code == 2
    assert "collinear" in result.output
    assert not (run / "bonds.h5").exists() and not (run / "load.h5").exists()
