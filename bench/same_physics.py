"""Compare loads of one packing: where their series part, and what one run can be asked.

The first run folder is the reference; each other is compared with it record by record. For
each run: the first record whose mechanics (strain, stresses, broken share, iterations) differs
from the reference's in any bit; the stress before the first interaction broke and at the last
record before the reference's peak, relative to the reference's; E_M on the reference's fit
window of strain (the material's modulus, which a change of rounding leaves to five digits),
and the report's E_M, σ_peak, ε_peak, broken share at the peak, steps and largest energy
closure with their changes. A change of rounding alone moves the paper sample's σ_peak by about
±2% and ε_peak by up to 10% (docs/accuracy.md, "A change of rounding alone"): compare those
with the spread of perturbed runs (bench/rounding.py), not with one run.

    .venv/bin/python bench/same_physics.py runs/paper_b29h runs/paper_b30 runs/fma30 runs/ulp30
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from granfrac.curve import axial_stress, peak_index
from granfrac.io.load import read_load
from granfrac.report.fit import fit_window, fit_young_modulus

MECHANICS = ("strain", "stress_top", "stress_bottom", "broken_fraction", "iterations")


def first_difference(series: dict, reference: dict) -> int | None:
    """Index of the first record whose mechanics differ in any bit (None: none in common)."""
    n = min(len(series["step"]), len(reference["step"]))
    same = np.ones(n, dtype=bool)
    for name in MECHANICS:
        same &= series[name][:n] == reference[name][:n]
    differs = np.flatnonzero(~same)
    return int(differs[0]) if differs.size else None


def figures(series: dict, window: tuple[float, float]) -> dict:
    strain, stress = series["strain"], axial_stress(series)
    peak = peak_index(stress)
    inside = (strain >= window[0]) & (strain <= window[1])
    return dict(E_window=float(np.polyfit(strain[inside], stress[inside], 1)[0]),
                E_report=fit_young_modulus(strain, stress).slope,
                sigma_peak=float(stress[peak]), eps_peak=float(strain[peak]),
                broken_at_peak=float(series["broken_fraction"][peak]),
                records=len(strain), closure=float(np.abs(series["energy_closure"]).max()))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", type=Path, nargs="+", help="run folders; the first is the "
                        "reference")
    args = parser.parse_args()
    series = [read_load(run / "load.h5").series for run in args.runs]
    reference = series[0]
    ref_strain, ref_stress = reference["strain"], axial_stress(reference)
    mask = fit_window(ref_stress)
    window = (float(ref_strain[mask].min()), float(ref_strain[mask].max()))
    first_break = int(np.argmax(reference["n_broken"] > 0))
    before_peak = peak_index(ref_stress) - 1
    ref_figures = figures(reference, window)
    print(f"reference {args.runs[0]}: fit window ε {window[0]:.4e} to {window[1]:.4e}, first "
          f"broken at step {reference['step'][first_break]:.0f}")
    for run, s in zip(args.runs, series):
        f = figures(s, window)
        parts = first_difference(s, reference)
        if parts is not None:
            line = [str(run), f"parts at step {s['step'][parts]:.0f}"]
        elif f["records"] == ref_figures["records"]:
            line = [str(run), "the same mechanics to the end"]
        else:
            line = [str(run), "the same mechanics while both run"]
        stress = axial_stress(s)
        for name, k in (("before breakage", first_break - 1), ("before the peak", before_peak)):
            if 0 <= k < len(stress):
                line.append(f"σ {name} {stress[k] / ref_stress[k] - 1:+.1e}")
        for key, label in (("E_window", "E_M on the window"), ("E_report", "E_M"),
                           ("sigma_peak", "σ_peak"), ("eps_peak", "ε_peak")):
            change = f[key] / ref_figures[key] - 1.0
            line.append(f"{label} {f[key]:.6g} ({100 * change:+.3f}%)")
        line.append(f"broken at the peak {100 * f['broken_at_peak']:.2f}%")
        line.append(f"{f['records']} records, closure {f['closure']:.2e}")
        print("  " + ", ".join(line))


if __name__ == "__main__":
    main()
