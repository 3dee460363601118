"""The fidelity studies of docs/fidelity.md: E_M against sample size, solid fraction and z.

    python bench/fidelity.py size   # N = 400, 1000, 2500, 5000 at φ = 0.84 and 0.72, 2 seeds
    python bench/fidelity.py fig5   # φ = 0.60 ... 0.84 at N = 2500, 2 seeds (the paper's Fig. 5)
    python bench/fidelity.py fig6   # z = 6, 5, 4, 3 on one packing per seed (the paper's Fig. 6)
    python bench/fidelity.py numerics  # dt / 2, tol / 10 and the paper's speed at 1000 grains
    python bench/fidelity.py all    # all three, Figs. 5 and 6 before the rest of the size table
    python bench/fidelity.py rest   # what docs/fidelity.md ran after `size` (Fig. 5 short runs)
    python bench/fidelity.py seeds --runs runs/seeds  # twelve 1000-grain seeds at φ = 0.84
    python bench/fidelity.py compare --runs runs/seeds --against runs/seeds_before
                                    # their mean ± spread, and Welch's and Levene's tests
    python bench/fidelity.py table  # the table of every run done so far, as markdown, and the
                                    # figures docs/fidelity_fig5.png, docs/fidelity_fig6.png

Every run is `granfrac pack configs/paper.yaml --set ...`, then `granfrac load` and
`granfrac report`, in runs/fidelity/<case>; the z runs branch from their packing with
`granfrac bond RUN --out NEW --set cohesion.z_target=z`. A run whose summary.json exists is
not run again, so an interrupted study continues where it stopped. Runs go two at a time, each
on one thread, the longest first. Loading at 5e-5 (2.5x the paper's 2e-5, as configs/demo.yaml)
with solver.tol = 5e-5: the E_M of a 400-grain sample changes by less than 5% between the two
speeds (docs/accuracy.md); the quasi-static warning of each run says where that fails.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
RUNS = ROOT / "runs" / "fidelity"
LOADING = ["loading.velocity=5e-5", "solver.tol=5e-5", "loading.max_strain=0.012"]
SEEDS = (1, 2)


def case_dir(n: int, phi: float, seed: int, z: float | None = None,
             load_sets: tuple[str, ...] = ()) -> Path:
    name = f"N{n}_phi{phi:.2f}_s{seed}" + ("" if z is None else f"_z{z:g}")
    name += "".join(f"_{key.split('.')[-1]}{value}" for key, value in
                    (setting.split("=") for setting in load_sets))
    return RUNS / name


def granfrac(*args: str) -> None:
    env = dict(os.environ, NUMBA_NUM_THREADS="1")
    subprocess.run([sys.executable, "-m", "granfrac", *args], check=True, env=env,
                   stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


def run_case(n: int, phi: float, seed: int, z: float | None = None,
             load_sets: tuple[str, ...] = ()) -> Path:
    """Pack (or reuse the packing of z = None), bond, load and report one case; ``load_sets``
    branch the load from the case's bonds with other loading or solver settings."""
    folder = case_dir(n, phi, seed, z, load_sets)
    if (folder / "report" / "summary.json").exists():
        return folder
    start = time.time()
    pack_dir = case_dir(n, phi, seed)
    if not (pack_dir / "pack.h5").exists():
        granfrac("pack", "configs/paper.yaml", "--out", str(pack_dir),
                 *sum((["--set", s] for s in [f"particles.n={n}", f"seed={seed}",
                                              f"compaction.target_solid_fraction={phi}",
                                              *LOADING]), []))
    if z is not None and not (folder / "bonds.h5").exists():
        granfrac("bond", str(pack_dir), "--out", str(folder), "--set", f"cohesion.z_target={z}")
    if load_sets and not finished(folder):
        base = case_dir(n, phi, seed, z)
        if not (base / "bonds.h5").exists():
            granfrac("bond", str(base))
        granfrac("load", str(base), "--out", str(folder),
                 *sum((["--set", setting] for setting in load_sets), []))
    elif not finished(folder):
        granfrac("load", str(folder))
    granfrac("report", str(folder))
    print(f"{folder.name}: {time.time() - start:.0f} s", flush=True)
    return folder


def finished(folder: Path) -> bool:
    """Whether the run's load.h5 ran to its stop criterion."""
    import h5py

    path = folder / "load.h5"
    if not path.exists():
        return False
    with h5py.File(path, "r") as f:
        return f.attrs.get("status") == "finished"


def cases(study: str) -> list[tuple]:
    if study == "rest":
        # After the size table without its 5000-grain φ 0.72 pair: Fig. 5's other fractions
        # (E_M only: they stop at ε = 2.5e-3), Fig. 6 and the numerics, seed 1 first.
        short = ("loading.max_strain=0.0025",)
        fig5 = [(2500, phi, s, None, short) for s in SEEDS for phi in (0.60, 0.66, 0.78)]
        fig6 = cases("fig6")
        numerics = cases("numerics")
        return (fig5 + fig6[::2] + numerics[:2] + fig6[1::2] + numerics[2:]
                + [c for c in cases("size") if c[0] == 5000 and c[1] == 0.72])
    if study == "all":
        # Figs. 5 and 6 and the size table, the ones most needed first.
        size = cases("size")
        first = [c for c in size if c[0] == 5000 and c[1] == 0.84]
        fig5 = [c for c in cases("fig5") if c not in size]
        late = [c for c in size if c[0] == 5000 and c[1] == 0.72]
        rest = [c for c in size if c not in first and c not in late]
        return first + [c for c in rest if c[0] == 2500] + fig5 + cases("fig6") + [
            c for c in rest if c[0] != 2500] + cases("numerics") + late
    if study == "seeds":
        return [(1000, 0.84, s, None) for s in range(1, 13)]
    if study == "size":
        return [(n, phi, s, None) for n in (5000, 2500, 1000, 400) for phi in (0.84, 0.72)
                for s in SEEDS]
    if study == "fig5":
        return [(2500, phi, s, None) for phi in (0.60, 0.66, 0.72, 0.78, 0.84) for s in SEEDS]
    if study == "fig6":
        return [(2500, 0.84, s, z) for z in (5.0, 4.0, 3.0) for s in SEEDS]
    if study == "numerics":
        # One packing per φ at 1000 grains: half the step, a tenth of the tolerance, the
        # paper's loading speed.
        return [(1000, phi, 1, None, sets) for phi in (0.84, 0.72)
                for sets in (("time.dt=0.05",), ("solver.tol=5e-6",),
                             ("loading.velocity=2e-5", "solver.tol=2e-5"))]
    raise SystemExit(f"unknown study {study!r}")


def affine_of(folder: Path) -> float:
    """The network's affine modulus (cohesion.affine), from the run's files."""
    from granfrac.cohesion.affine import affine_modulus
    from granfrac.io.bonds import read_bonds
    from granfrac.io.pack import read_pack
    from granfrac.stages.sample import box_size

    pack, bonds = read_pack(folder / "pack.h5"), read_bonds(folder / "bonds.h5").bonds
    width, height = box_size(pack.walls)
    return affine_modulus(bonds.i, bonds.j, bonds.kn, bonds.kt, pack.bodies.center,
                          width * height)


def summary_row(folder: Path) -> dict | None:
    path = folder / "report" / "summary.json"
    if not path.exists():
        return None
    s = json.loads(path.read_text())
    state = s.get("contact_state") or {}
    return dict(case=folder.name, n=s["n_particles"], phi=s["solid_fraction"],
                z=s["coordination"], E_M=s["young_modulus"], E_aff=affine_of(folder),
                peak_stress=s["peak_stress"],
                peak_strain=s["peak_strain"], touching=state.get("touching_share"),
                near=state.get("near_share"), steps=s["steps"], wall_time_s=s["wall_time_s"],
                mismatch=s["quasi_static_mismatch"])


def table() -> str:
    rows = [r for r in map(summary_row, sorted(RUNS.glob("*"))) if r]
    head = ("| case | N | φ | z | E_M/E | E_M/E_aff | σ_peak/E | ε_peak | touching | ≤1e-3 d | "
            "steps | wall s | top/bottom |")
    lines = [head, "|" + "---|" * 13]
    for r in rows:
        lines.append(f"| {r['case']} | {r['n']} | {r['phi']:.3f} | {r['z']:.2f} | "
                     f"{r['E_M']:.3f} | {r['E_M'] / r['E_aff']:.2f} | {r['peak_stress']:.3e} | "
                     f"{r['peak_strain']:.3e} | "
                     f"{_share(r['touching'])} | {_share(r['near'])} | {r['steps']} | "
                     f"{r['wall_time_s']:.0f} | {r['mismatch']:.3f} |")
    return "\n".join(lines)


def figures(out: Path) -> None:
    """docs/fidelity_fig5.png (E_M against φ at 2500 grains, with the network's affine
    estimate) and docs/fidelity_fig6.png (stress–strain for z = 6, 5, 4, 3 on one packing)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from granfrac.curve import axial_stress
    from granfrac.io.load import read_load

    folders = sorted(RUNS.glob("N2500_phi*_s?")) + sorted(RUNS.glob("N2500_phi*_s?_max_strain*"))
    rows = sorted((r for r in map(summary_row, folders) if r), key=lambda r: r["phi"])
    fig, ax = plt.subplots(figsize=(5.5, 4))
    for seed, marker in zip(SEEDS, "os"):
        mine = [r for r in rows if f"_s{seed}_" in r["case"] + "_"]
        ax.plot([r["phi"] for r in mine], [r["E_M"] for r in mine], marker, ls="-",
                label=f"E_M, seed {seed}")
        ax.plot([r["phi"] for r in mine], [r["E_aff"] for r in mine], marker, ls=":",
                mfc="none", color="grey", label=f"affine network estimate, seed {seed}")
    ax.set(xlabel="solid fraction φ", ylabel="E_M / E", title="2500 pentagons (paper's Fig. 5)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "fidelity_fig5.png", dpi=120)

    fig, ax = plt.subplots(figsize=(5.5, 4))
    for seed, style in zip(SEEDS, ("-", "--")):
        for z, color in zip((None, 5.0, 4.0, 3.0), ("C0", "C1", "C2", "C3")):
            folder = case_dir(2500, 0.84, seed, z)
            if not finished(folder):
                continue
            load = read_load(folder / "load.h5")
            label = f"z = {'6' if z is None else f'{z:g}'}" if seed == SEEDS[0] else None
            ax.plot(load.series["strain"], axial_stress(load.series), style, color=color,
                    lw=1, label=label)
    ax.set(xlabel="axial strain ε", ylabel="σ / E",
           title="2500 pentagons, φ 0.84, z reduced on one packing\n(paper's Fig. 6; dashed: "
                 "seed 2)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "fidelity_fig6.png", dpi=120)


def _rows(pattern: str) -> dict[str, dict]:
    return {r["case"]: r for r in map(summary_row, sorted(RUNS.glob(pattern))) if r}


def _pair(rows: list[dict], key: str, fmt: str) -> str:
    return ", ".join(format(r[key], fmt) for r in rows)


def doc_tables() -> str:
    """The condensed tables of docs/fidelity.md: size, Fig. 5, Fig. 6, numerics."""
    out = ["size:", "| N | φ | E_M / E (seed 1, 2) | mean | E_M / E_aff | σ_peak / E (1, 2) | "
           "ε_peak (1, 2) | touching | steps (1, 2) |", "|---|---|---|---|---|---|---|---|---|"]
    for phi in (0.84, 0.72):
        for n in (400, 1000, 2500, 5000):
            rows = [r for r in (summary_row(case_dir(n, phi, s)) for s in SEEDS) if r]
            if not rows:
                continue
            mean = sum(r["E_M"] for r in rows) / len(rows)
            ratio = sum(r["E_M"] / r["E_aff"] for r in rows) / len(rows)
            out.append(f"| {n} | {phi:.2f} | {_pair(rows, 'E_M', '.3f')} | {mean:.3f} | "
                       f"{ratio:.2f} | {_pair(rows, 'peak_stress', '.2e')} | "
                       f"{_pair(rows, 'peak_strain', '.2e')} | "
                       f"{', '.join(_share(r['touching']) for r in rows)} | "
                       f"{_pair(rows, 'steps', 'd')} |")
    out += ["", "fig5:", "| φ | E_M / E (seed 1, 2) | E_aff / E | E_M / E_aff | touching | "
            "≤ 1e-3 d |", "|---|---|---|---|---|---|"]
    for phi in (0.60, 0.66, 0.72, 0.78, 0.84):
        rows = [r for r in (summary_row(case_dir(2500, phi, s)) or summary_row(
            case_dir(2500, phi, s, None, ("loading.max_strain=0.0025",))) for s in SEEDS) if r]
        if rows:
            out.append(f"| {phi:.2f} | {_pair(rows, 'E_M', '.3f')} | "
                       f"{_pair(rows, 'E_aff', '.3f')} | "
                       f"{', '.join(format(r['E_M'] / r['E_aff'], '.2f') for r in rows)} | "
                       f"{', '.join(_share(r['touching']) for r in rows)} | "
                       f"{', '.join(_share(r['near']) for r in rows)} |")
    out += ["", "fig6:", "| z | E_M / E (seed 1, 2) | E_aff / E | σ_peak / E (1, 2) | "
            "ε_peak (1, 2) |", "|---|---|---|---|---|"]
    for z in (None, 5.0, 4.0, 3.0):
        rows = [r for r in (summary_row(case_dir(2500, 0.84, s, z)) for s in SEEDS) if r]
        if rows:
            out.append(f"| {rows[0]['z']:.2f} | {_pair(rows, 'E_M', '.3f')} | "
                       f"{_pair(rows, 'E_aff', '.3f')} | {_pair(rows, 'peak_stress', '.2e')} | "
                       f"{_pair(rows, 'peak_strain', '.2e')} |")
    out += ["", "numerics:", "| φ | setting | E_M / E | σ_peak / E | ε_peak | steps | wall s |",
            "|---|---|---|---|---|---|---|"]
    for case in [(1000, phi, 1, None, ()) for phi in (0.84, 0.72)] + cases("numerics"):
        r = summary_row(case_dir(*case))
        if r:
            setting = ", ".join(case[4]) or "the study's"
            out.append(f"| {case[1]:.2f} | {setting} | {r['E_M']:.3f} | {r['peak_stress']:.3e} "
                       f"| {r['peak_strain']:.3e} | {r['steps']} | {r['wall_time_s']:.0f} |")
    return "\n".join(out)


SEED_FIGURES = (("E_M / E", lambda r: r["E_M"]),
                ("E_M / E_aff", lambda r: r["E_M"] / r["E_aff"]),
                ("σ_peak / E", lambda r: r["peak_stress"]),
                ("ε_peak", lambda r: r["peak_strain"]),
                ("touching", lambda r: r["touching"]),
                ("within 1e-3 d", lambda r: r["near"]),
                ("z", lambda r: r["z"]))


def compare(folder: Path, against: Path) -> str:
    """Mean ± standard deviation (in % of the mean) of the seeds' figures in two folders of
    the ``seeds`` study, and the chance that they differ as much by the draw alone: Welch's
    test for the means, Levene's for the spreads."""
    from scipy import stats

    sets = []
    for root in (folder, against):
        rows = [r for r in (summary_row(root / case_dir(*c).name) for c in cases("seeds")) if r]
        sets.append(rows)
    lines = [f"| | {against} ({len(sets[1])} seeds) | {folder} ({len(sets[0])} seeds) | "
             "Welch, Levene |", "|---|---|---|---:|"]
    for name, figure in SEED_FIGURES:
        new, old = (np.array([figure(r) for r in rows]) for rows in sets)
        welch = stats.ttest_ind(new, old, equal_var=False).pvalue
        levene = stats.levene(new, old).pvalue
        lines.append(f"| {name} | {_spread(old)} | {_spread(new)} | {welch:.2f}, {levene:.2f} |")
    return "\n".join(lines)


def _spread(values) -> str:
    return f"{values.mean():.4g} ± {100 * values.std(ddof=1) / values.mean():.1f}%"


def _share(value) -> str:
    return "–" if value is None else f"{100 * value:.1f}%"


def main() -> None:
    global RUNS
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("study",
                        choices=["all", "size", "rest", "fig5", "fig6", "numerics", "seeds",
                                 "compare", "table"])
    parser.add_argument("--lanes", type=int, default=2, help="runs at once (one thread each)")
    parser.add_argument("--runs", type=Path, default=RUNS, help="the study's folder of runs")
    parser.add_argument("--against", type=Path, help="compare: the folder of the other set")
    args = parser.parse_args()
    RUNS = args.runs.resolve()
    if args.study == "compare":
        print(compare(RUNS, args.against.resolve()))
        return
    if args.study == "table":
        print(table())
        print()
        print(doc_tables())
        figures(ROOT / "docs")
        return
    todo = cases(args.study)
    with ThreadPoolExecutor(args.lanes) as pool:
        for future in [pool.submit(run_case, *c) for c in todo]:
            try:
                future.result()
            except subprocess.CalledProcessError as err:
                print(f"failed: {' '.join(err.cmd[2:5])}: {err.stderr.decode()[-300:]}",
                      flush=True)


if __name__ == "__main__":
    main()
