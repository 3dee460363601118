"""The figures of a run's report (the paper's Figs. 3 and 4) and of a sweep (Figs. 5 and 6).

Each function takes arrays read from files and writes one PNG with matplotlib's Agg canvas.
Figures are built on ``matplotlib.figure.Figure`` directly, without pyplot's global state, so
that they can be drawn from worker threads and never open a window.
"""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

import numpy as np
from matplotlib.collections import LineCollection, PolyCollection
from matplotlib.figure import Figure

from granfrac.curve import axial_stress
from granfrac.report.fit import ModulusFit
from granfrac.report.summary import Stage

DPI = 120
ROSE_BINS = 36
OUTLINED_GRAINS = 2000  # up to this many grains, the maps draw their outlines

BLUE, GREEN, RED, GREY = "tab:blue", "tab:green", "tab:red", "0.82"


def save(fig: Figure, path: Path) -> Path:
    """Write ``fig`` as a PNG of exactly its figure size × DPI pixels."""
    path = Path(path)
    fig.savefig(path, dpi=DPI)
    return path


# The title of the stress–strain figure of each kind of test (summary.json's test.kind).
CURVE_TITLES = {
    "uniaxial": "Uniaxial compression: stress–strain curve (I–IV: maps of broken interactions)",
    "biaxial": "Biaxial compression: axial stress σ1 against axial strain (I–IV: maps)",
    "brazilian": "Brazilian test: splitting stress 2F/(πD) against displacement / D "
                 "(I–IV: maps)",
}


def plot_stress_strain(
    series: dict[str, np.ndarray], fit: ModulusFit, stages: list[Stage], contact_state: dict,
    path: Path, title: str = CURVE_TITLES["uniaxial"],
) -> Path:
    """Axial stress against strain with the share of broken interactions (paper's Fig. 4a).

    series : the records of load.h5; ``strain``, ``stress_top``, ``stress_bottom`` (in units of
    the paste's E) and ``broken_fraction`` are drawn. The E_M line is drawn over the strains it
    was fitted on; the stages of the maps that a snapshot shows are marked on the curve.
    contact_state : summary.json's, told under the title when bonds.h5 has it.
    """
    strain, broken_fraction = series["strain"], series["broken_fraction"]
    stress_top, stress_bottom = series["stress_top"], series["stress_bottom"]
    stress = axial_stress(series)
    fig = Figure(figsize=(8.0, 5.5), layout="constrained")
    ax = fig.add_subplot()
    ax.plot(strain, stress_top, color="tab:purple", lw=0.8, alpha=0.6, label="top wall")
    ax.plot(strain, stress_bottom, color="tab:orange", lw=0.8, alpha=0.6, label="bottom wall")
    ax.plot(strain, stress, color=BLUE, lw=1.8, label="mean of the two walls")
    if fit.slope is not None:
        x = np.array([fit.strain_min, fit.strain_max])
        ax.plot(x, fit.slope * x + fit.intercept, color="black", ls="--", lw=2.2,
                label=f"linear fit, $E_M/E$ = {fit.slope:.3g} ($R^2$ = {fit.r2:.3f})")
    for stage in (stage for stage in stages if stage.snapshot is not None):
        ax.plot(stage.strain, stage.stress, "o", color=RED, ms=6, zorder=5)
        ax.annotate(stage.label, (stage.strain, stage.stress), textcoords="offset points",
                    xytext=(-6, 8), ha="right", color=RED, fontweight="bold")
    share = with_broken_share(ax, "axial strain ε", "axial stress σ / E", strain,
                              broken_fraction)
    handles = ax.get_legend_handles_labels()[0] + share.get_legend_handles_labels()[0]
    ax.legend(handles=handles, loc="upper left", fontsize="small", framealpha=0.9)
    caption = contact_state_line(contact_state)
    if caption is None:
        ax.set_title(title)
    else:
        ax.set_title(f"{title}\n{caption}", fontsize="medium")
    return save(fig, path)


def with_broken_share(ax, xlabel: str, ylabel: str, x: np.ndarray, broken_fraction) -> object:
    """Label and frame a curve's axes from 0, and draw the share of broken interactions against
    the same ``x`` on a right axis, which it returns."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_xlim(left=0.0)
    ax.set_ylim(bottom=0.0)
    ax.grid(alpha=0.3)
    share = ax.twinx()
    share.plot(x, 100.0 * np.asarray(broken_fraction), color=GREEN, ls="--", lw=1.6,
               label="broken interactions (right axis)")
    share.set_ylabel("broken cohesive interactions (%)", color=GREEN)
    share.tick_params(axis="y", colors=GREEN)
    share.set_ylim(bottom=0.0)
    return share


def contact_state_line(contact_state: dict) -> str | None:
    """One line on the contacts when the bonds were set, e.g. "at bonding: 22% of bonded pairs
    touching, 41% within 1e-3 d, 3.1 contact points per grain, 4% rattlers"; None when bonds.h5
    did not record them. contact_state : summary.json's."""
    parts = [
        ("{:.0%} of bonded pairs touching", contact_state["touching_share"]),
        ("{:.0%} within 1e-3 d", contact_state["near_share"]),
        ("{:.2g} contact points per grain", contact_state["contact_points_per_grain"]),
        ("{:.0%} rattlers", contact_state["rattler_share"]),
    ]
    shown = [text.format(value) for text, value in parts if value is not None]
    return "at bonding: " + ", ".join(shown) if shown else None


class StageMap(NamedTuple):
    """What the map of one stage draws.

    outlines : one (m, 2) world polygon per grain. segments : (k, 2, 2) segments joining the
    centres of the broken interactions' grains. walls : (w, 2, 2) segments of the walls that
    load the sample.
    """

    outlines: list[np.ndarray]
    segments: np.ndarray
    walls: np.ndarray


def plot_broken_maps(
    maps: list[StageMap | None],
    stages: list[Stage],
    peak: tuple[float, float],
    n_interactions: int,
    path: Path,
) -> Path:
    """The sample at each stage with its broken interactions in red (paper's Fig. 4b).

    maps : per stage, its map, or None when no snapshot shows it: the panel says so.
    peak : (strain, stress) of the peak, to compare the stages with.
    n_interactions : total number of cohesive interactions, for the share.
    """
    fig = Figure(figsize=(15.0, 5.6), layout="compressed")
    axes = fig.subplots(1, len(stages))
    for ax, stage_map, stage in zip(np.atleast_1d(axes), maps, stages):
        ax.set_axis_off()
        if stage_map is None:
            ax.set_title(f"({stage.label}) {stage.name}\nno snapshot {stage.window}\n"
                         "(a smaller loading.snapshot_every takes more)", fontsize="medium")
            continue
        # Outlines help to tell grains apart in small samples; in large ones they are all ink.
        edges = 0.3 if len(stage_map.outlines) <= OUTLINED_GRAINS else 0.0
        ax.add_collection(PolyCollection(stage_map.outlines, facecolors=GREY, edgecolors="0.6",
                                         linewidths=edges))
        ax.add_collection(LineCollection(stage_map.walls, colors="0.2", linewidths=3.0))
        ax.add_collection(LineCollection(stage_map.segments, colors=RED, linewidths=1.2))
        ax.autoscale_view()
        ax.set_aspect("equal")
        n_broken = len(stage_map.segments)
        share = n_broken / n_interactions if n_interactions else 0.0
        ax.set_title(f"({stage.label}) {stage.name}\nε = {stage.strain:.2e} "
                     f"= {stage.share:.2f} ε_peak, σ/E = {stage.stress:.2e}\n"
                     f"broken: {n_broken} ({share:.1%})", fontsize="medium")
    fig.suptitle("Broken cohesive interactions (red) at stages of the compression "
                 f"(peak: ε_peak = {peak[0]:.2e}, σ/E = {peak[1]:.2e}); dark bars: loading walls",
                 fontsize="large")
    return save(fig, path)


def plot_orientations(
    bond_angle: np.ndarray, contact_angle: np.ndarray, contact_source: str, path: Path
) -> Path:
    """Rose diagrams of bond and contact normal orientations (paper's Fig. 3).

    bond_angle, contact_angle : (n,) orientations θ of the normals in radians; a normal and its
    opposite are the same orientation, so θ is taken modulo π, binned in ROSE_BINS bins on
    [0, π) and mirrored onto [π, 2π). The dashed circle is the isotropic share 1/ROSE_BINS.
    contact_source : which snapshot the contacts come from, for the title.
    """
    fig = Figure(figsize=(11.0, 6.4), layout="constrained")
    fig.get_layout_engine().set(h_pad=0.2, w_pad=0.3)
    panels = (("(a) cohesive interactions (bonds.h5)", bond_angle),
              (f"(b) contacts carrying force ({contact_source})", contact_angle))
    width = np.pi / ROSE_BINS
    ring = np.linspace(0.0, 2.0 * np.pi, 200)
    for k, (title, angle) in enumerate(panels):
        ax = fig.add_subplot(1, 2, k + 1, projection="polar")
        share = rose_shares(angle)
        left = np.arange(ROSE_BINS) * width
        for offset in (0.0, np.pi):
            ax.bar(left + offset, share, width=width, align="edge", color=BLUE, alpha=0.75,
                   edgecolor="white", linewidth=0.5)
        ax.plot(ring, np.full_like(ring, 1.0 / ROSE_BINS), color="black", ls="--", lw=1.0)
        ax.set_title(f"{title}\nn = {np.size(angle)}; share per {180 / ROSE_BINS:.0f}° bin, "
                     "dashed: isotropic", fontsize="medium", pad=16)
        ax.set_rlabel_position(22.5)
        ax.tick_params(axis="y", labelsize="x-small", labelcolor="0.35")
    fig.suptitle("Orientation distributions of the normal unit vector n")
    return save(fig, path)


def rose_shares(angle: np.ndarray) -> np.ndarray:
    """(ROSE_BINS,) share of the orientations in each bin of [0, π); zeros when there are none."""
    theta = np.mod(np.asarray(angle, dtype=np.float64), np.pi)
    counts, _ = np.histogram(theta, bins=ROSE_BINS, range=(0.0, np.pi))
    total = counts.sum()
    return counts / total if total else counts.astype(np.float64)


def plot_force_displacement(series: dict[str, np.ndarray], test: dict, path: Path) -> Path:
    """The platen force F (per unit thickness, in E d) against the platen displacement (in d)
    of a Brazilian test, with the peak and BTS = 2 F_peak / (π D).

    series : load.h5's (``force``, ``strain`` = displacement / D, ``broken_fraction``).
    test : summary.json's ``test`` (diameter, peak_force, tensile_strength).
    """
    displacement = np.asarray(series["strain"]) * test["diameter"]
    fig = Figure(figsize=(8.0, 5.5), layout="constrained")
    ax = fig.add_subplot()
    ax.plot(displacement, series["force"], color=BLUE, lw=1.6, label="platen force (mean)")
    ax.plot(test["peak_displacement"], test["peak_force"], "o", color=RED, ms=7,
            label=f"peak: F = {test['peak_force']:.3g}, BTS = 2F/(πD) = "
                  f"{test['tensile_strength']:.3g} E")
    share = with_broken_share(ax, "platen displacement / d",
                              "platen force F / (E d) per unit thickness", displacement,
                              series["broken_fraction"])
    handles = ax.get_legend_handles_labels()[0] + share.get_legend_handles_labels()[0]
    ax.legend(handles=handles, loc="upper left", fontsize="small")
    ax.set_title(f"Brazilian test: disc of D = {test['diameter']:.3g} d, {test['n_grains']} "
                 f"grains, flats of 2α = {np.degrees(test['flat_angle']):.0f}°")
    return save(fig, path)


def plot_calibration(calibration: dict, curves: dict[str, tuple], path: Path) -> Path:
    """The calibration of ``granfrac calibrate``: (a) each test's curve, (b) the Mohr circles
    at failure, the fitted Mohr–Coulomb envelope and the numbers of calibration.json.

    calibration : calibration.json's content. curves : {test: (strain, stress)}, the stress
    being the axial stress (uniaxial), the deviator (biaxial) or 2F/(πD) (Brazilian).
    """
    fig = Figure(figsize=(13.0, 5.6), layout="constrained")
    ax, mohr = fig.subplots(1, 2)
    tests = [*curves, *(c["test"] for c in calibration["circles"] if c["test"] not in curves)]
    colour = {name: f"C{n}" for n, name in enumerate(tests)}  # one per test, in both panels
    for name, (strain, stress) in curves.items():
        ax.plot(strain, stress, color=colour[name], lw=1.2, label=name)
    ax.set_xlabel("axial strain ε (Brazilian: displacement / D)")
    ax.set_ylabel("σ / E (uniaxial σ1, biaxial σ1 − σ3, Brazilian 2F/(πD))")
    ax.set_xlim(left=0.0)
    ax.set_ylim(bottom=0.0)
    ax.grid(alpha=0.3)
    if curves:
        ax.legend(fontsize="small")
    ax.set_title("(a) the tests")

    phi = np.linspace(0.0, np.pi, 100)
    top = 0.0
    for circle in calibration["circles"]:
        centre = 0.5 * (circle["sigma_1"] + circle["sigma_3"])
        radius = 0.5 * (circle["sigma_1"] - circle["sigma_3"])
        mohr.plot(centre + radius * np.cos(phi), radius * np.sin(phi), color=colour[circle["test"]],
                  label=f"{circle['test']}: σ3 = {circle['sigma_3']:.3g}")
        top = max(top, circle["sigma_1"])
    envelope = calibration["mohr_coulomb"]
    lines = [f"UCS = {_number(calibration['ucs'])} E", f"BTS = {_number(calibration['bts'])} E",
             f"UCS/BTS = {_number(calibration['ucs_over_bts'])}",
             f"E_M = {_number(calibration['young_modulus'])} E",
             f"ν = {_number(calibration['poisson_ratio'])}"]
    if envelope and "cohesion" in envelope:
        sigma = np.linspace(-envelope["cohesion"] / np.tan(envelope["friction_angle"]), top, 2)
        mohr.plot(sigma, envelope["cohesion"] + sigma * np.tan(envelope["friction_angle"]),
                  color="black", ls="--", label="Mohr–Coulomb envelope")
        r2 = "–" if envelope["r2"] is None else f"{envelope['r2']:.3f}"
        lines += [f"c = {envelope['cohesion']:.3g} E",
                  f"φ_f = {envelope['friction_angle_deg']:.1f}°", f"R² = {r2}"]
    if calibration["bts"] is not None:
        mohr.axvline(-calibration["bts"], color=RED, ls=":", label="−BTS (tension)")
    mohr.text(0.02, 0.97, "\n".join(lines), transform=mohr.transAxes, va="top", fontsize="small",
              bbox=dict(facecolor="white", alpha=0.9, edgecolor="0.7"))
    mohr.set_aspect("equal", adjustable="datalim")
    mohr.set_xlabel("normal stress σ / E (compression positive)")
    mohr.set_ylabel("shear stress τ / E")
    mohr.grid(alpha=0.3)
    mohr.legend(fontsize="x-small", loc="lower right")
    mohr.set_title("(b) Mohr circles at failure and the envelope")
    return save(fig, path)


def _number(value) -> str:
    return "–" if value is None else f"{value:.3g}"


# Axis names of the keys that sweeps usually vary; any other key is shown as written.
KEY_NAMES = {
    "compaction.target_solid_fraction": "solid fraction φ",
    "cohesion.z_target": "target coordination z",
    "cohesion.sigma_r": "tensile strength σr / E",
    "cohesion.R_over_r": "R / r",
    "loading.velocity": "loading velocity Vc",
}


def key_name(key: str) -> str:
    """Axis or legend name of a config key."""
    return KEY_NAMES.get(key, key)


def plot_modulus_sweep(keys: list[str], moduli: dict[tuple, list], path: Path) -> Path:
    """E_M against the first varied key, spread over seeds (the paper's Fig. 5).

    keys : the one or two varied keys. moduli : for each tuple of varied values, the E_M / E of
    each seed (None where undefined). Each seed is a point, each value its mean ± sample
    standard deviation; with two keys, one series per value of the second key.
    """
    fig = Figure(figsize=(7.5, 5.0), layout="constrained")
    ax = fig.add_subplot()
    firsts = list(dict.fromkeys(values[0] for values in moduli))
    position = _positions(firsts)
    plotted = False
    for n, rest in enumerate(dict.fromkeys(values[1:] for values in moduli)):
        colour = f"C{n}"
        xs, means, stds = [], [], []
        for first in firsts:
            found = [m for m in moduli.get((first, *rest), []) if m is not None]
            if not found:
                continue
            x = position[first]
            ax.plot(np.full(len(found), x), found, "o", color=colour, alpha=0.4, ms=5,
                    label="each seed" if not xs and n == 0 else None)
            xs.append(x)
            means.append(np.mean(found))
            stds.append(np.std(found, ddof=1) if len(found) > 1 else 0.0)
        if xs:
            name = f"{key_name(keys[1])} = {_shown(rest[0])}, " if rest else ""
            ax.errorbar(xs, means, yerr=stds, color=colour, marker="s", ms=7, capsize=5,
                        lw=1.5, label=f"{name}mean ± std over seeds")
            plotted = True
    if not plotted:
        ax.text(0.5, 0.5, "no run has a defined E_M", transform=ax.transAxes, ha="center")
    if not all(_is_number(v) for v in firsts):
        ax.set_xticks(list(position.values()), [_shown(v) for v in position])
    ax.set_xlabel(key_name(keys[0]))
    ax.set_ylabel("macroscopic Young's modulus $E_M$ / E")
    ax.grid(alpha=0.3)
    if plotted:
        ax.legend(fontsize="small")
    ax.set_title(f"Macroscopic Young's modulus against {key_name(keys[0])}")
    return save(fig, path)


def plot_sweep_curves(keys: list[str], curves: dict[tuple, list], path: Path) -> Path:
    """Stress–strain curves of a sweep, one colour per tuple of varied values (paper's Fig. 6).

    curves : for each tuple of varied values, one (strain, stress) pair of (R,) arrays per seed,
    drawn as thin lines.
    """
    fig = Figure(figsize=(8.0, 5.5), layout="constrained")
    ax = fig.add_subplot()
    for n, (values, runs) in enumerate(curves.items()):
        label = ", ".join(f"{key_name(k)} = {_shown(v)}" for k, v in zip(keys, values))
        for s, (strain, stress) in enumerate(runs):
            ax.plot(strain, stress, color=f"C{n}", lw=1.0, alpha=0.8,
                    label=f"{label} ({len(runs)} seed{'s' if len(runs) > 1 else ''})"
                    if s == 0 else None)
    ax.set_xlabel("axial strain ε")
    ax.set_ylabel("axial stress σ / E")
    ax.set_xlim(left=0.0)
    ax.set_ylim(bottom=0.0)
    ax.grid(alpha=0.3)
    if any(curves.values()):
        ax.legend(fontsize="small")
    else:
        ax.text(0.5, 0.5, "no finished run", transform=ax.transAxes, ha="center")
    ax.set_title("Stress–strain curves of the sweep (thin lines: seeds)")
    return save(fig, path)


def _shown(value) -> str:
    """A varied value in a legend: ``6`` rather than ``6.0``."""
    return f"{value:g}" if isinstance(value, float) else str(value)


def _is_number(value) -> bool:
    return isinstance(value, (int, float, np.number)) and not isinstance(value, bool)


def _positions(values: list) -> dict:
    """x of each value: the value itself when all are numbers, else its rank."""
    if all(_is_number(v) for v in values):
        return {v: float(v) for v in values}
    return {v: float(k) for k, v in enumerate(values)}
