"""The report stage: figures and summary.json of a run, from its files only (DESIGN §4, §5).

``run(run_dir)`` reads ``pack.h5``, ``bonds.h5`` and ``load.h5`` and writes into
``run_dir/report/``: ``stress_strain.png`` (the paper's Fig. 4a), ``broken_maps.png``
(Fig. 4b), ``orientations.png`` (Fig. 3), for a Brazilian test ``force_displacement.png``,
the fragments and bursts of report.fracture, and ``summary.json``. A test on a specimen cut
from the packing (load.h5's ``specimen``) is drawn with the specimen's grains and bonds.
summary.json is written last, so
that its presence means the report is complete. Its warnings (a test loaded too fast to be
quasi-static) also go to the ``granfrac`` logger, which the command line prints.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from granfrac.curve import axial_stress, peak_index
from granfrac.errors import InputFileError
from granfrac.io.bonds import read_bonds
from granfrac.io.load import read_load, tested_sample
from granfrac.io.pack import read_pack
from granfrac.progress import Progress, null_progress
from granfrac.report import figures
from granfrac.report.fit import fit_young_modulus
from granfrac.report.fracture import fracture_report
from granfrac.report.outlines import grain_outlines, split_outlines
from granfrac.report.summary import select_stages, summarize, write_summary

REPORT_DIR = "report"

logger = logging.getLogger(__name__)


def run(run_dir: str | Path, progress: Progress = null_progress) -> Path:
    """Write the report of the run in ``run_dir``; returns the report folder."""
    run_dir = Path(run_dir)
    out = run_dir / REPORT_DIR
    out.mkdir(parents=True, exist_ok=True)
    pack = read_pack(run_dir / "pack.h5")
    bonds = read_bonds(run_dir / "bonds.h5")
    load = read_load(run_dir / "load.h5")
    if not load.snapshots:
        raise InputFileError(f"{run_dir / 'load.h5'}: holds no snapshot to map")
    summary = summarize(pack, bonds, load)
    for warning in summary["warnings"]:
        logger.warning(warning)
    bodies, bonds = tested_sample(pack, bonds, load)
    stages = select_stages(load.series, load.snapshots)
    kind = summary["test"]["kind"]
    _draw_curve(load.series, stages, summary["contact_state"], kind, out / "stress_strain.png")
    if kind == "brazilian":
        figures.plot_force_displacement(load.series, summary["test"],
                                        out / "force_displacement.png")
    progress("report", 1, 5)
    _draw_maps(bodies, bonds, load, stages, out / "broken_maps.png")
    progress("report", 2, 5)
    _draw_orientations(bodies, bonds.bonds, load.snapshots, out / "orientations.png")
    progress("report", 3, 5)
    summary.update(fracture_report(bodies, bonds, load, out))
    progress("report", 4, 5)
    write_summary(summary, out / "summary.json")
    progress("report", 5, 5)
    return out


def _draw_curve(series: dict, stages: list, contact_state: dict, kind: str,
                path: Path) -> None:
    fit = fit_young_modulus(series["strain"], axial_stress(series))
    figures.plot_stress_strain(series, fit, stages, contact_state, path,
                               title=figures.CURVE_TITLES[kind])


def _draw_maps(bodies, bonds, load, stages: list, path: Path) -> None:
    maps = [None if stage.snapshot is None
            else stage_map(bodies, bonds, load.snapshots[stage.snapshot]) for stage in stages]
    stress = axial_stress(load.series)
    i_peak = peak_index(stress)
    figures.plot_broken_maps(maps, stages,
                             (float(load.series["strain"][i_peak]), float(stress[i_peak])),
                             bonds.bonds.n, path)


def stage_map(bodies, bonds, snapshot) -> figures.StageMap:
    """The grains, broken interactions and loading walls of a snapshot, as the maps draw them.

    bodies : the grains' shapes (pack.h5). bonds : the BondsFile.
    """
    vertices, offsets = grain_outlines(bodies, snapshot.center, snapshot.angle)
    broken = np.asarray(snapshot.broken, dtype=bool)
    segments = np.stack((snapshot.center[bonds.bonds.i[broken]],
                         snapshot.center[bonds.bonds.j[broken]]), axis=1)
    active = np.asarray(bonds.walls.active, dtype=bool)
    walls = wall_segments(snapshot.wall_point[active], bonds.walls.normal[active], vertices)
    return figures.StageMap(split_outlines(vertices, offsets), segments, walls)


def _draw_orientations(bodies, bonds, snapshots: list, path: Path) -> None:
    k, contact_angle = first_contact_angles(snapshots, bodies.n)
    source = (f"snapshot {k}, ε = {snapshots[k].strain:.2e}" if k is not None
              else "no snapshot has force-carrying grain–grain contacts")
    figures.plot_orientations(bond_angles(bodies.center, bonds), contact_angle, source, path)


def wall_segments(point: np.ndarray, normal: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """(W, 2, 2) the part of each wall line that faces the grains.

    point, normal : (W, 2) a point of each wall and its unit normal. vertices : (M, 2) the
    grains' outline vertices; each wall is drawn over their extent along it.
    """
    tangent = np.column_stack((-normal[:, 1], normal[:, 0]))
    along = vertices @ tangent.T  # (M, W)
    base = np.sum(point * tangent, axis=1)
    start = point + (along.min(axis=0) - base)[:, None] * tangent
    end = point + (along.max(axis=0) - base)[:, None] * tangent
    return np.stack((start, end), axis=1)


def bond_angles(center: np.ndarray, bonds) -> np.ndarray:
    """(P,) orientation of each bonded pair's centre-to-centre line, one entry per pair.

    center : (N, 2) grain centres when the bonds were set (pack.h5). bonds : a BondSet.
    """
    _, first = np.unique(bonds.pair, return_index=True)
    d = center[bonds.j[first]] - center[bonds.i[first]]
    return np.arctan2(d[:, 1], d[:, 0])


def first_contact_angles(snapshots: list, n_grains: int) -> tuple[int | None, np.ndarray]:
    """Index of the first snapshot with force-carrying grain–grain contacts, and their normals'
    orientations.

    Only contacts with a positive normal impulse count (the engine also lists contacts that are
    merely within the alert distance); wall contacts (rows ≥ n_grains) are left out, their
    normals are the walls'. Returns ``(None, empty)`` when no snapshot has such a contact.
    """
    for k, snapshot in enumerate(snapshots):
        keep = ((snapshot.contact_i < n_grains) & (snapshot.contact_j < n_grains)
                & (snapshot.contact_rn > 0))
        if keep.any():
            n = snapshot.contact_normal[keep]
            return k, np.arctan2(n[:, 1], n[:, 0])
    return None, np.zeros(0)
