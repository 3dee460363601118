"""The numbers of a run, from its files: summary.json (DESIGN §5) and the stages that the maps show.

The axial stress of a record is the mean of the stresses on the top and bottom walls
(compression positive, force / initial sample width); the peak is its first largest value.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from granfrac.report.fit import LOW_SHARE, fit_young_modulus

# Where the broken-interaction maps are taken (paper's Fig. 4b), as fractions of the peak strain;
# the last stage is the last snapshot, after the peak.
STAGE_STRAIN_SHARES = (0.5, 0.9, 1.0)
STAGE_NAMES = ("before the peak", "just before the peak", "at the peak", "after the peak")
STAGE_LABELS = ("I", "II", "III", "IV")


@dataclass(frozen=True)
class Stage:
    """A snapshot shown on the maps: its index in the load file, and where it is on the curve."""

    label: str
    name: str
    snapshot: int
    strain: float
    stress: float


def axial_stress(series: dict[str, np.ndarray]) -> np.ndarray:
    """(R,) mean of the top and bottom wall stresses of each record."""
    return 0.5 * (np.asarray(series["stress_top"]) + np.asarray(series["stress_bottom"]))


def peak_index(stress: np.ndarray) -> int:
    """Index of the first record of largest stress."""
    return int(np.argmax(stress))


def quasi_static_mismatch(series: dict[str, np.ndarray]) -> float | None:
    """Largest |σ_top − σ_bottom| / σ over the records up to the peak where σ > 10% of the peak.

    The paper checks quasi-static loading by comparing the two walls' stresses (§3.2); below 10%
    of the peak the ratio is dominated by the first contacts and means little. None when no
    record qualifies (no positive stress).
    """
    stress = axial_stress(series)
    if stress.size == 0:
        return None
    i_peak = peak_index(stress)
    head = slice(0, i_peak + 1)
    sigma = stress[head]
    keep = sigma > LOW_SHARE * stress[i_peak]
    if stress[i_peak] <= 0 or not keep.any():
        return None
    gap = np.abs(np.asarray(series["stress_top"])[head] - np.asarray(series["stress_bottom"])[head])
    return float(np.max(gap[keep] / sigma[keep]))


def summarize(pack, bonds, load) -> dict:
    """Every key of summary.json (DESIGN §5) from a run's PackFile, BondsFile and LoadFile."""
    series = load.series
    strain = np.asarray(series["strain"])
    stress = axial_stress(series)
    broken = np.asarray(series["broken_fraction"])
    i_peak = peak_index(stress)
    fit = fit_young_modulus(strain, stress)
    return {
        "n_particles": int(pack.attrs["n_particles"]),
        "solid_fraction": float(pack.attrs["solid_fraction"]),
        "coordination": float(bonds.attrs["coordination"]),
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
    }


def write_summary(summary: dict, path: Path) -> Path:
    """Write ``summary`` as indented JSON (no NaN: undefined values are null), atomically:
    sweeps take an existing summary.json as the sign of a complete run."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    tmp.write_text(json.dumps(summary, indent=2, allow_nan=False) + "\n", encoding="utf-8")
    os.replace(tmp, path)
    return path


def select_stages(series: dict[str, np.ndarray], snapshots: list) -> list[Stage]:
    """The four snapshots of the maps: before, just before, at and after the peak.

    The last stage is the last snapshot. The first three are, in order, the snapshots nearest
    in strain to the shares STAGE_STRAIN_SHARES of the peak strain, each taken among the
    snapshots after the previous stage's and leaving one for each later stage, so that with
    four snapshots or more the stages are distinct and in time order; with fewer, stages share
    snapshots. The stress of a stage is read from the series at the snapshot's step.
    """
    strain = np.asarray(series["strain"])
    stress = axial_stress(series)
    step = np.asarray(series["step"])
    peak_strain = strain[peak_index(stress)]
    snap_strain = np.array([s.strain for s in snapshots])
    last = len(snapshots) - 1
    chosen, lower = [], 0
    for n, share in enumerate(STAGE_STRAIN_SHARES):
        upper = last - (len(STAGE_STRAIN_SHARES) - 1 - n)  # room for the later stages
        candidates = np.arange(lower, upper) if upper > lower else np.arange(last + 1)
        k = int(candidates[np.argmin(np.abs(snap_strain[candidates] - share * peak_strain))])
        chosen.append(k)
        lower = k + 1
    chosen.append(last)
    return [
        Stage(label, name, k, float(snapshots[k].strain),
              float(np.interp(snapshots[k].step, step, stress)))
        for label, name, k in zip(STAGE_LABELS, STAGE_NAMES, chosen)
    ]
