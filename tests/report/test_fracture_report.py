"""The report's fragments and bursts on the synthetic run: figures, tables and summary.json
against independent counts from its files."""

from __future__ import annotations

import csv
import json

import numpy as np
from matplotlib.image import imread

from granfrac.io.bonds import read_bonds
from granfrac.io.load import read_load
from granfrac.report.figures import DPI


def components_by_search(n: int, i: np.ndarray, j: np.ndarray) -> list[set]:
    """Connected components by depth-first search over an adjacency list."""
    neighbours = [[] for _ in range(n)]
    for a, b in zip(i, j):
        neighbours[a].append(b)
        neighbours[b].append(a)
    seen, parts = np.zeros(n, dtype=bool), []
    for start in range(n):
        if seen[start]:
            continue
        stack, part = [start], set()
        seen[start] = True
        while stack:
            k = stack.pop()
            part.add(k)
            for m in neighbours[k]:
                if not seen[m]:
                    seen[m] = True
                    stack.append(m)
        parts.append(part)
    return parts


def test_fragments_match_a_search_of_the_intact_bonds(reported_run):
    summary = json.loads((reported_run.path / "report" / "summary.json").read_text())
    bonds = read_bonds(reported_run.path / "bonds.h5").bonds
    load = read_load(reported_run.path / "load.h5")
    rows = list(csv.DictReader(open(reported_run.path / "report" / "fragments.csv")))
    assert len(rows) == len(load.snapshots) == len(summary["fragments"]["snapshots"])
    for row, snapshot in zip(rows, load.snapshots):
        intact = ~snapshot.broken
        parts = components_by_search(reported_run.n_grains, bonds.i[intact], bonds.j[intact])
        assert int(row["n_fragments"]) == len(parts)
        assert int(row["n_multi_grain"]) == sum(len(p) > 1 for p in parts)
    final = summary["fragments"]
    assert final["n_fragments"] == len(parts)
    assert abs(sum(final["size_shares"]) - 1.0) < 1e-12
    assert final["largest_share"] == max(final["size_shares"])


def test_bursts_add_up_to_the_broken_interactions(reported_run):
    summary = json.loads((reported_run.path / "report" / "summary.json").read_text())
    load = read_load(reported_run.path / "load.h5")
    rows = list(csv.DictReader(open(reported_run.path / "report" / "bursts.csv")))
    broken = load.series["n_broken"]
    # An event is a run of records whose count rose: count the runs one record at a time.
    rising = np.diff(np.concatenate([[0.0], broken])) > 0
    runs = sum(1 for k in range(rising.size) if rising[k] and (k == 0 or not rising[k - 1]))
    assert len(rows) == runs == summary["bursts"]["n_events"]
    assert sum(int(r["n_broken"]) for r in rows) == broken[-1]
    assert summary["bursts"]["resolution_steps"] == 100


def test_fracture_figures_have_their_size_and_ink(reported_run):
    for name, (width, height) in {"fragments.png": (12.0, 5.6),
                                  "bursts.png": (12.0, 5.0)}.items():
        image = imread(reported_run.path / "report" / name)
        assert image.shape[:2] == (round(height * DPI), round(width * DPI))
        assert image[..., :3].mean(axis=2).var() > 1e-3
