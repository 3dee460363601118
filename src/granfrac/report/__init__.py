"""The report stage: figures and summary.json of a run, from its files only (DESIGN §4, §5).

``run(run_dir)`` reads ``pack.h5``, ``bonds.h5`` and ``load.h5`` and writes into
``run_dir/report/``: ``stress_strain.png`` (the paper's Fig. 4a), ``broken_maps.png``
(Fig. 4b), ``orientations.png`` (Fig. 3) and ``summary.json``. summary.json is written last, so
that its presence means the report is complete.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from granfrac.io.bonds import read_bonds
from granfrac.io.load import read_load
from granfrac.io.pack import read_pack
from granfrac.progress import Progress, null_progress
from granfrac.report import figures
from granfrac.report.fit import fit_young_modulus
from granfrac.report.outlines import grain_outlines, split_outlines
from granfrac.report.summary import axial_stress, select_stages, summarize, write_summary

REPORT_DIR = "report"


def run(run_dir: str | Path, progress: Progress = null_progress) -> Path:
    """Write the report of the run in ``run_dir``; returns the report folder."""
    run_dir = Path(run_dir)
    out = run_dir / REPORT_DIR
    out.mkdir(parents=True, exist_ok=True)
    pack = read_pack(run_dir / "pack.h5")
    bonds = read_bonds(run_dir / "bonds.h5")
    load = read_load(run_dir / "load.h5")
    progress("report", 1, 5)

    series = load.series
    strain = series["strain"]
    stages = select_stages(series, load.snapshots)
    figures.plot_stress_strain(strain, series["stress_top"], series["stress_bottom"],
                               series["broken_fraction"],
                               fit_young_modulus(strain, axial_stress(series)), stages,
                               out / "stress_strain.png")
    progress("report", 2, 5)

    pair_i, pair_j = bonds.bonds.i, bonds.bonds.j
    outlines, segments = [], []
    for stage in stages:
        snapshot = load.snapshots[stage.snapshot]
        outlines.append(split_outlines(*grain_outlines(pack.bodies, snapshot.center,
                                                       snapshot.angle)))
        broken = np.asarray(snapshot.broken, dtype=bool)
        segments.append(np.stack((snapshot.center[pair_i[broken]],
                                  snapshot.center[pair_j[broken]]), axis=1))
    figures.plot_broken_maps(outlines, segments, stages, bonds.bonds.n, out / "broken_maps.png")
    progress("report", 3, 5)

    k, contact_angle = first_contact_angles(load.snapshots, pack.bodies.n)
    source = (f"snapshot {k}, ε = {load.snapshots[k].strain:.2e}" if k is not None
              else "no snapshot has grain–grain contacts")
    figures.plot_orientations(bond_angles(pack.bodies.center, bonds.bonds), contact_angle,
                              source, out / "orientations.png")
    progress("report", 4, 5)

    write_summary(summarize(pack, bonds, load), out / "summary.json")
    progress("report", 5, 5)
    return out


def bond_angles(center: np.ndarray, bonds) -> np.ndarray:
    """(P,) orientation of each bonded pair's centre-to-centre line, one entry per pair.

    center : (N, 2) grain centres when the bonds were set (pack.h5). bonds : a BondSet.
    """
    _, first = np.unique(bonds.pair, return_index=True)
    d = center[bonds.j[first]] - center[bonds.i[first]]
    return np.arctan2(d[:, 1], d[:, 0])


def first_contact_angles(snapshots: list, n_grains: int) -> tuple[int | None, np.ndarray]:
    """Index of the first snapshot with grain–grain contacts, and their normals' orientations.

    Wall contacts (rows ≥ n_grains) are left out: their normals are the walls'. Returns
    ``(None, empty)`` when no snapshot has a grain–grain contact.
    """
    for k, snapshot in enumerate(snapshots):
        grains = (snapshot.contact_i < n_grains) & (snapshot.contact_j < n_grains)
        if grains.any():
            n = snapshot.contact_normal[grains]
            return k, np.arctan2(n[:, 1], n[:, 0])
    return None, np.zeros(0)
