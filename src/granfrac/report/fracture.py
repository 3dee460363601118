"""The fracture part of a run's report, from its files (granfrac.fracture): fragments at every
snapshot of load.h5 (its ``broken`` flags and bonds.h5's pairs), breakage bursts from its
series.

Writes ``fragments.png`` (the last snapshot coloured by fragment; the cumulative fragment-size
distribution at a few snapshots), ``bursts.png`` (the event-size distribution on log–log axes
with its maximum-likelihood power law; the stress–strain curve with the event rate),
``fragments.csv`` (one row per snapshot) and ``bursts.csv`` (one row per event), and returns
summary.json's ``fragments`` and ``bursts``.
"""

from __future__ import annotations

import csv
import os
from pathlib import Path

import numpy as np
from matplotlib import colormaps
from matplotlib.collections import PolyCollection
from matplotlib.figure import Figure

from granfrac.curve import axial_stress
from granfrac.fracture import (Bursts, Fragments, bursts, bursts_from_table, fit_power_law,
                               fragments, power_law_ccdf)
from granfrac.report.figures import RED, save
from granfrac.report.outlines import grain_outlines, split_outlines

# Fragments drawn in their own colours, the largest first; the others (single grains mostly)
# are grey.
COLOURED_FRAGMENTS = 20
# Snapshots whose fragment-size distributions are drawn, spread over the test, the last one
# among them.
CURVES = 6
# Bins of the event rate along the strain axis.
RATE_BINS = 40


def fracture_report(bodies, bonds, load, out: Path) -> dict:
    """Figures and tables of fragments and bursts in ``out``; summary.json's two entries.
    ``bodies`` and ``bonds`` (a BondsFile) are those of the sample the test loaded
    (io.load.tested_sample)."""
    area = np.pi * bodies.radius_eq ** 2
    i, j = bonds.bonds.i, bonds.bonds.j
    by_snapshot = [fragments(area, i, j, ~np.asarray(s.broken, dtype=bool))
                   for s in load.snapshots]
    if load.bursts is not None:  # followed step by step by the load stage
        events, resolution = bursts_from_table(load.bursts), 1
    else:  # an older load.h5: the events of its records
        events = bursts(load.series)
        steps = np.asarray(load.series["step"])
        resolution = int(np.median(np.diff(steps))) if steps.size > 1 else None
    law = fit_power_law(events.size)
    _write_fragments_csv(load.snapshots, by_snapshot, out / "fragments.csv")
    _write_bursts_csv(events, out / "bursts.csv")
    plot_fragments(bodies, load.snapshots[-1], by_snapshot, load.snapshots,
                   out / "fragments.png")
    plot_bursts(load.series, events, law, out / "bursts.png", resolution)
    final = by_snapshot[-1]
    return {
        "fragments": {
            "n_fragments": final.n,
            "n_multi_grain": int(np.sum(final.n_grains > 1)),
            "largest_share": final.largest_share,
            "size_shares": (final.size / final.size.sum()).tolist(),
            "snapshots": [dict(step=int(s.step), strain=float(s.strain), n_fragments=f.n,
                               largest_share=f.largest_share)
                          for s, f in zip(load.snapshots, by_snapshot)],
        },
        "bursts": {
            "n_events": events.n,
            "resolution_steps": resolution,
            "largest_size": int(events.size.max()) if events.n else 0,
            "total_energy": float(events.energy.sum()),
            "size_power_law": law.summary(),
        },
    }


def _write_rows(path: Path, header: list[str], rows) -> None:
    """A CSV table, written atomically."""
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    with open(tmp, "w", newline="", encoding="utf-8") as stream:
        writer = csv.writer(stream)
        writer.writerow(header)
        writer.writerows(rows)
    os.replace(tmp, path)


def _write_fragments_csv(snapshots: list, by_snapshot: list[Fragments], path: Path) -> None:
    _write_rows(path, ["step", "strain", "n_fragments", "n_multi_grain", "largest_share"],
                [(s.step, f"{s.strain:.6e}", f.n, int(np.sum(f.n_grains > 1)),
                  f"{f.largest_share:.6f}") for s, f in zip(snapshots, by_snapshot)])


def _write_bursts_csv(events: Bursts, path: Path) -> None:
    _write_rows(path, ["start_step", "start_strain", "duration_steps", "n_broken",
                       "released_energy"],
                [(int(a), f"{b:.6e}", int(c), int(d), f"{e:.6e}") for a, b, c, d, e in
                 zip(events.start_step, events.start_strain, events.duration, events.size,
                     events.energy)])


def plot_fragments(bodies, snapshot, by_snapshot: list[Fragments], snapshots: list,
                   path: Path) -> Path:
    """Left: the grains of ``snapshot`` coloured by fragment (its fragments are the last of
    ``by_snapshot``). Right: P(S >= s) of the fragments' area shares at CURVES snapshots."""
    fig = Figure(figsize=(12.0, 5.6), layout="compressed")
    ax_map, ax_cdf = fig.subplots(1, 2)
    final = by_snapshot[-1]
    vertices, offsets = grain_outlines(bodies, snapshot.center, snapshot.angle)
    colours = colormaps["tab20"](np.arange(COLOURED_FRAGMENTS) % 20)
    grey = np.array([0.82, 0.82, 0.82, 1.0])
    face = np.array([colours[k] if k < COLOURED_FRAGMENTS and final.n_grains[k] > 1 else grey
                     for k in final.label])
    ax_map.add_collection(PolyCollection(split_outlines(vertices, offsets), facecolors=face,
                                         edgecolors="0.5", linewidths=0.2))
    ax_map.autoscale_view()
    ax_map.set_aspect("equal")
    ax_map.set_axis_off()
    ax_map.set_title(f"Fragments at ε = {snapshot.strain:.2e}: {final.n} "
                     f"({int(np.sum(final.n_grains > 1))} of several grains); largest "
                     f"{final.largest_share:.1%} of the area\n(grey: single grains and "
                     f"fragments beyond the {COLOURED_FRAGMENTS} largest)", fontsize="medium")
    shown = np.unique(np.linspace(0, len(snapshots) - 1, CURVES).round().astype(int))
    shades = colormaps["viridis"](np.linspace(0.0, 0.9, shown.size))
    for k, shade in zip(shown, shades):
        f, s = by_snapshot[k], snapshots[k]
        share = np.sort(f.size / f.size.sum())
        ccdf = 1.0 - np.arange(share.size) / share.size
        ax_cdf.step(share, ccdf, where="post", color=shade, label=f"ε = {s.strain:.2e}: {f.n}")
    ax_cdf.set_xscale("log")
    ax_cdf.set_yscale("log")
    ax_cdf.set_xlabel("fragment area / sample area, s")
    ax_cdf.set_ylabel("share of fragments of size ≥ s")
    ax_cdf.set_title("Cumulative fragment-size distribution")
    ax_cdf.legend(fontsize="small", title="snapshot: fragments")
    return save(fig, path)


def plot_bursts(series: dict, events: Bursts, law, path: Path, resolution: int | None = 1) -> Path:
    """Left: P(S >= s) of the event sizes with the fitted power law. Right: the stress–strain
    curve and the event rate (events per unit strain) against strain. ``resolution``: the steps
    between the checks for breakage that grouped the events (1: step by step)."""
    fig = Figure(figsize=(12.0, 5.0), layout="compressed")
    ax_size, ax_curve = fig.subplots(1, 2)
    if events.n:
        size = np.sort(events.size)
        values = np.unique(size)
        ccdf = 1.0 - np.searchsorted(size, values, side="left") / size.size
        ax_size.loglog(values, ccdf, "o", color="k", ms=4, label=f"{events.n} events")
    if law.alpha is not None:
        s = np.unique(np.geomspace(law.s_min, events.size.max(), 50).astype(int))
        tail_share = law.n_tail / events.n
        ax_size.loglog(s, tail_share * power_law_ccdf(s, law.alpha, law.s_min), color=RED,
                       label=f"α = {law.alpha:.2f} ± {law.sigma:.2f} (s ≥ {law.s_min}, "
                             f"{law.n_tail} events)")
    ax_size.set_xlabel("interactions broken in the event, s")
    ax_size.set_ylabel("share of events of size ≥ s")
    grouped = "steps" if resolution == 1 else "records"
    ax_size.set_title(f"Breakage events (consecutive breaking {grouped})"
                      + ("" if law.alpha is not None else ": too few for a power-law fit"))
    if events.n:
        ax_size.legend(fontsize="small")
    strain = np.asarray(series["strain"])
    ax_curve.plot(strain, axial_stress(series), color="k", lw=1.0)
    ax_curve.set_xlabel("axial strain ε")
    ax_curve.set_ylabel("axial stress σ / E")
    ax_rate = ax_curve.twinx()
    if events.n and strain.max() > 0:
        edges = np.linspace(0.0, strain.max(), RATE_BINS + 1)
        counts, _ = np.histogram(events.start_strain, bins=edges)
        ax_rate.stairs(counts / np.diff(edges), edges, color=RED, fill=True, alpha=0.35)
    ax_rate.set_ylabel("events per unit strain", color=RED)
    ax_curve.set_title("Stress (black) and event rate (red) against strain")
    return save(fig, path)
