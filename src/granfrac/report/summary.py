"""The numbers of a run, from its files: summary.json (DESIGN §5) and the stages that the maps show.

The axial stress of a record is the mean of the stresses on the top and bottom walls
(compression positive, force / initial sample width); the peak is its first largest value
(granfrac.curve).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from granfrac.cohesion.parameters import mean_coordination
from granfrac.config import config_from_yaml_text
from granfrac.curve import axial_stress, peak_index, quasi_static_mismatch, quasi_static_warning
from granfrac.report.fit import fit_young_modulus
from granfrac.report.labtests import test_summary

# The stages of the broken-interaction maps (the paper's Fig. 4b), each a window of the curve in
# which a snapshot must lie to show it, s = ε / ε_peak its strain as a share of the peak strain:
# (I) before the peak: the snapshot before the peak nearest to s = EARLY_SHARE;
# (II) just before the peak: the snapshot before the peak with s >= JUST_BEFORE_SHARE nearest
#     to s = LATE_SHARE;
# (III) at the peak: the snapshot nearest the peak within AT_PEAK_SHARE of its strain, with a
#     stress within AT_PEAK_SHARE of the peak stress (the stress may drop at once after it);
# (IV) after the peak: the last snapshot after the peak.
EARLY_SHARE = 0.5
JUST_BEFORE_SHARE = 0.75
LATE_SHARE = 0.9
AT_PEAK_SHARE = 0.02
STAGE_LABELS = ("I", "II", "III", "IV")
STAGE_NAMES = ("before the peak", "just before the peak", "at the peak", "after the peak")
STAGE_WINDOWS = ("before the peak", f"from {JUST_BEFORE_SHARE:g} ε_peak to the peak",
                 f"within {AT_PEAK_SHARE:.0%} of the peak", "after the peak")

# summary.json's ``contact_state`` keys and the bonds.h5 attributes they copy.
CONTACT_STATE_ATTRS = {"touching_share": "contact_touching_share",
                       "near_share": "contact_near_share",
                       "contact_points_per_grain": "contact_points_per_grain",
                       "rattler_share": "rattler_share"}


@dataclass(frozen=True)
class Stage:
    """A stage of the maps and the snapshot that shows it: its index in the load file and where
    it lies on the curve, ``share`` its strain / the peak strain. ``snapshot`` (and the
    numbers) are None when no snapshot lies in the stage's ``window``."""

    label: str
    name: str
    window: str
    snapshot: int | None = None
    strain: float | None = None
    stress: float | None = None
    share: float | None = None


def contact_state(bond_attrs: dict) -> dict:
    """summary.json's ``contact_state``: how the grains touched when the bonds were set, as
    bonds.h5 records it (cohesion.contact_state); null values for files written before it did."""
    return {key: _optional_float(bond_attrs.get(name)) for key, name in CONTACT_STATE_ATTRS.items()}


def _optional_float(value) -> float | None:
    """A stored number as a float, None for a file written before it was stored."""
    return None if value is None else float(value)


def run_warnings(load) -> list[str]:
    """The messages of summary.json's ``warnings``: a test loaded too fast to be quasi-static
    (granfrac.curve), with the speed to use."""
    velocity = config_from_yaml_text(load.config_yaml, source="load.h5").loading.velocity
    warning = quasi_static_warning(load.series, velocity)
    return [] if warning is None else [warning]


def summarize(pack, bonds, load) -> dict:
    """Every key of summary.json (DESIGN §5) from a run's PackFile, BondsFile and LoadFile,
    and ``test``, the numbers of its laboratory test (report.labtests). For a specimen cut
    from the packing (a Brazilian disc) ``n_particles`` and ``coordination`` are the
    specimen's (load.h5)."""
    series = load.series
    strain = np.asarray(series["strain"])
    stress = axial_stress(series)
    broken = np.asarray(series["broken_fraction"])
    i_peak = peak_index(stress)
    fit = fit_young_modulus(strain, stress)
    return {
        "n_particles": int(load.attrs["n_particles"]),
        "solid_fraction": float(pack.attrs["solid_fraction"]),
        "coordination": _coordination(bonds, load),
        "young_modulus": fit.slope,
        "peak_stress": float(stress[i_peak]),
        "peak_strain": float(strain[i_peak]),
        "broken_fraction_at_peak": float(broken[i_peak]),
        "broken_fraction_final": float(broken[-1]),
        "steps": int(load.attrs["steps"]),
        "wall_time_s": float(load.attrs["wall_time_s"]),
        "quasi_static_mismatch": quasi_static_mismatch(series),
        "solver": {
            "mean_iterations": float(load.attrs["mean_iterations"]),
            "max_residual": float(load.attrs["max_residual"]),
            "non_converged_steps": int(load.attrs["non_converged_steps"]),
        },
        "young_modulus_fit": fit.summary(),
        "contact_state": contact_state(bonds.attrs),
        "affine_modulus": _optional_float(bonds.attrs.get("affine_modulus")),
        "warnings": run_warnings(load),
        "test": test_summary(series, load.attrs),
    }


def _coordination(bonds, load) -> float:
    """Mean bonds per grain of the sample tested: bonds.h5's, or the specimen's of load.h5."""
    specimen = load.specimen
    if specimen is None or specimen.bonds is None:
        return float(bonds.attrs["coordination"])
    return mean_coordination(specimen.bonds, specimen.bodies.n)


def write_summary(summary: dict, path: Path) -> Path:
    """Write ``summary`` as indented JSON (no NaN: undefined values are null), atomically:
    sweeps take an existing summary.json as the sign of a complete run."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    tmp.write_text(json.dumps(summary, indent=2, allow_nan=False) + "\n", encoding="utf-8")
    os.replace(tmp, path)
    return path


def select_stages(series: dict[str, np.ndarray], snapshots: list) -> list[Stage]:
    """The four stages of the maps, each shown by the snapshot the rule above picks, or by none.

    The stages pick in the order III, II, I, IV, each among the snapshots that the stages before
    it left, so that none is shown by a snapshot outside its window and no two share one. The
    strain of a snapshot is its own; its stress is read from the series at its step.
    """
    step = np.asarray(series["step"])
    stress = axial_stress(series)
    i_peak = peak_index(stress)
    peak_step, peak_strain, peak_stress = step[i_peak], series["strain"][i_peak], stress[i_peak]
    snap_step = np.array([s.step for s in snapshots])
    snap_strain = np.array([s.strain for s in snapshots])
    snap_stress = np.interp(snap_step, step, stress)
    with np.errstate(divide="ignore", invalid="ignore"):
        share = snap_strain / peak_strain  # inf or NaN for a peak at ε = 0: none is before it
    before, after = snap_step < peak_step, snap_step > peak_step
    at = ((np.abs(share - 1.0) <= AT_PEAK_SHARE)
          & (snap_stress >= (1.0 - AT_PEAK_SHARE) * peak_stress))
    rules = {  # label: (candidates, score: the highest wins), in the order they pick
        "III": (at, -np.abs(snap_step - peak_step)),
        "II": (before & (share >= JUST_BEFORE_SHARE), -np.abs(share - LATE_SHARE)),
        "I": (before, -np.abs(share - EARLY_SHARE)),
        "IV": (after, snap_step),
    }
    free = np.ones(len(snapshots), dtype=bool)
    chosen = {}
    for label, (candidates, score) in rules.items():
        chosen[label] = k = _best(candidates & free, score)
        if k is not None:
            free[k] = False
    stages = []
    for label, name, window in zip(STAGE_LABELS, STAGE_NAMES, STAGE_WINDOWS):
        k = chosen[label]
        stages.append(Stage(label, name, window) if k is None else
                      Stage(label, name, window, k, float(snap_strain[k]),
                            float(snap_stress[k]), float(share[k])))
    return stages


def _best(candidates: np.ndarray, score: np.ndarray) -> int | None:
    """Index of the candidate of highest score (the first of equals); None without one."""
    if not candidates.any():
        return None
    return int(np.flatnonzero(candidates)[np.argmax(score[candidates])])
