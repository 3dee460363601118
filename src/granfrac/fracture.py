"""What a test broke the sample into, and how breakage came: fragments, bursts, power laws.

- Fragments: the connected components of the graph whose nodes are the grains and whose edges
  are the pairs joined by at least one intact cohesive interaction (scipy.sparse.csgraph). A
  grain that has lost all its bonds is a fragment of its own. A fragment's size is its area
  (the sum of its grains' areas).
- Bursts (the acoustic-emission analogue of rock physics): maximal runs of consecutive steps
  in which interactions broke, followed by the load stage at every step (``BurstTracker``, in
  load.h5's ``bursts``): an event starts at its first breaking step and lasts to its last one;
  its size is the number of interactions broken over the run, its energy the increase of
  ``released_breakage`` (the elastic energy the interactions held when they broke,
  nscd.energy) over the run. For a load.h5 without them, ``bursts`` finds the events of the
  records (every ``loading.record_every`` steps) instead, to that resolution.
- Power law: the discrete maximum-likelihood exponent of Clauset, Shalizi & Newman, SIAM Rev.
  51 (2009) 661, Eq. (3.5): P(s) = s^−α / ζ(α, s_min) for s >= s_min, α maximising
  L(α) = −n ln ζ(α, s_min) − α Σ ln s_k, its standard error 1 / sqrt(−L''(α)), and s_min the
  value that minimises the Kolmogorov–Smirnov distance between the data above it and the fit
  (their §3.3), among values leaving at least MIN_TAIL events.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize_scalar
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.special import zeta

# The fewest events above s_min that a power-law fit uses.
MIN_TAIL = 10
# The exponents searched by the maximum-likelihood fit.
ALPHA_RANGE = (1.0001, 6.0)


@dataclass
class Fragments:
    """The fragments of a sample: ``label`` (N,) the fragment of each grain, ``size`` (K,) the
    area of each fragment, ``n_grains`` (K,) its number of grains, both by decreasing area."""

    label: np.ndarray
    size: np.ndarray
    n_grains: np.ndarray

    @property
    def n(self) -> int:
        return int(self.size.size)

    @property
    def largest_share(self) -> float:
        """The largest fragment's area / the sample's area."""
        return float(self.size[0] / self.size.sum()) if self.n else 0.0


def fragments(area: np.ndarray, i: np.ndarray, j: np.ndarray, intact: np.ndarray) -> Fragments:
    """The fragments of grains of ``area`` (N,) joined by the interactions (i, j) (B,) that are
    ``intact`` (B,) bool. Fragment 0 is the largest; equal areas keep the order of their first
    grain."""
    n = area.size
    keep = np.asarray(intact, dtype=bool)
    graph = coo_matrix((np.ones(int(keep.sum())), (i[keep], j[keep])), shape=(n, n))
    _, raw = connected_components(graph, directed=False)
    size = np.bincount(raw, weights=area)
    order = np.argsort(-size, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    label = rank[raw]
    return Fragments(label=label, size=size[order], n_grains=np.bincount(label))


@dataclass
class Bursts:
    """Breakage events (module docstring), one entry per event, in time order: the step and
    strain of its start (the record before its first breaking one), its duration in steps, the
    interactions broken and the energy they released."""

    start_step: np.ndarray
    start_strain: np.ndarray
    duration: np.ndarray
    size: np.ndarray
    energy: np.ndarray

    @property
    def n(self) -> int:
        return int(self.size.size)


BURST_FIELDS = ("start_step", "start_strain", "duration", "size", "energy")


@dataclass
class BurstTracker:
    """The breakage events of a running test, step by step (module docstring); ``state`` and
    ``from_state`` carry it through a checkpoint."""

    events: list = field(default_factory=list)  # closed events, rows of BURST_FIELDS
    start_step: int = -1  # the open event's first step, -1 when none is open
    start_strain: float = 0.0
    size: int = 0
    released_at_start: float = 0.0
    released: float = 0.0  # released_breakage at the end of the last step seen

    def update(self, step: int, strain: float, n_broken_now: int, released: float) -> None:
        """After step ``step`` (at ``strain``), in which ``n_broken_now`` interactions broke and
        the released energy reached ``released``."""
        if n_broken_now:
            if self.start_step < 0:
                self.start_step, self.start_strain, self.size = step, strain, 0
                self.released_at_start = self.released
            self.size += n_broken_now
        elif self.start_step >= 0:
            self.events.append((self.start_step, self.start_strain, step - self.start_step,
                                self.size, self.released - self.released_at_start))
            self.start_step = -1
        self.released = released

    def table(self, step: int) -> dict[str, np.ndarray]:
        """The events so far, an open one closed at ``step`` (the last step taken)."""
        rows = list(self.events)
        if self.start_step >= 0:
            rows.append((self.start_step, self.start_strain, step + 1 - self.start_step,
                         self.size, self.released - self.released_at_start))
        columns = np.array(rows, dtype=np.float64).reshape(-1, len(BURST_FIELDS)).T
        return dict(zip(BURST_FIELDS, columns))

    def state(self) -> dict[str, np.ndarray]:
        return dict(burst_events=np.array(self.events, dtype=np.float64).reshape(-1, 5),
                    burst_open=np.array([self.start_step, self.start_strain, self.size,
                                         self.released_at_start, self.released]))

    @classmethod
    def from_state(cls, state: dict[str, np.ndarray]) -> "BurstTracker":
        start, strain, size, at_start, released = (float(x) for x in state["burst_open"])
        events = [(int(a), b, int(c), int(d), e) for a, b, c, d, e in state["burst_events"]]
        return cls(events=events, start_step=int(start), start_strain=strain, size=int(size),
                   released_at_start=at_start, released=released)


def bursts_from_table(table: dict[str, np.ndarray]) -> Bursts:
    """The Bursts of load.h5's per-step ``bursts`` table (BurstTracker.table)."""
    return Bursts(start_step=table["start_step"].astype(np.int64),
                  start_strain=np.asarray(table["start_strain"], dtype=np.float64),
                  duration=table["duration"].astype(np.int64),
                  size=table["size"].astype(np.int64),
                  energy=np.asarray(table["energy"], dtype=np.float64))


def bursts(series: dict[str, np.ndarray]) -> Bursts:
    """The breakage events of a load.h5's series (``step``, ``strain``, ``n_broken`` and, if
    recorded, ``released_breakage``); before the first record nothing had broken."""
    step = np.concatenate([[0.0], series["step"]])
    strain = np.concatenate([[0.0], series["strain"]])
    broken = np.concatenate([[0.0], series["n_broken"]])
    released = np.concatenate([[0.0], series.get("released_breakage",
                                                 np.zeros(len(series["step"])))])
    breaking = np.diff(broken) > 0  # record k + 1 broke interactions
    edges = np.diff(np.concatenate([[0], breaking.astype(np.int8), [0]]))
    start, end = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)  # records [start, end]
    return Bursts(start_step=step[start].astype(np.int64),
                  start_strain=strain[start], duration=(step[end] - step[start]).astype(np.int64),
                  size=(broken[end] - broken[start]).astype(np.int64),
                  energy=released[end] - released[start])


@dataclass
class PowerLaw:
    """A discrete power-law fit (module docstring): exponent α, its standard error, s_min, the
    number of events at or above it, the KS distance; ``alpha`` is None when there are fewer
    than MIN_TAIL events or they do not vary."""

    alpha: float | None
    sigma: float | None
    s_min: int | None
    n_tail: int
    ks: float | None

    def summary(self) -> dict:
        return dict(exponent=self.alpha, exponent_sigma=self.sigma, s_min=self.s_min,
                    n_tail=self.n_tail, ks_distance=self.ks)


def fit_power_law(sizes: np.ndarray) -> PowerLaw:
    """The discrete maximum-likelihood power law of integer ``sizes`` >= 1 (module docstring)."""
    s = np.sort(np.asarray(sizes, dtype=np.int64))
    best = PowerLaw(None, None, None, 0, None)
    for s_min in np.unique(s):
        tail = s[s >= s_min]
        if tail.size < MIN_TAIL:
            break
        if tail[-1] == s_min:
            continue
        alpha = _mle(tail, int(s_min))
        ks = _ks(tail, int(s_min), alpha)
        if best.ks is None or ks < best.ks:
            best = PowerLaw(alpha, _sigma(tail, int(s_min), alpha), int(s_min), int(tail.size),
                            ks)
    return best


def _log_likelihood(alpha: float, tail: np.ndarray, s_min: int) -> float:
    return float(-tail.size * np.log(zeta(alpha, s_min)) - alpha * np.log(tail).sum())


def _mle(tail: np.ndarray, s_min: int) -> float:
    result = minimize_scalar(lambda a: -_log_likelihood(a, tail, s_min), bounds=ALPHA_RANGE,
                             method="bounded", options=dict(xatol=1e-8))
    return float(result.x)


def _sigma(tail: np.ndarray, s_min: int, alpha: float) -> float:
    """1 / sqrt(−L''(α)), L'' by central differences."""
    h = 1e-4
    second = (_log_likelihood(alpha + h, tail, s_min) - 2.0 * _log_likelihood(alpha, tail, s_min)
              + _log_likelihood(alpha - h, tail, s_min)) / (h * h)
    return float(1.0 / np.sqrt(-second)) if second < 0 else float("nan")


def power_law_ccdf(s: np.ndarray, alpha: float, s_min: int) -> np.ndarray:
    """P(S >= s) = ζ(α, s) / ζ(α, s_min) of the fitted law, for integers s >= s_min."""
    return zeta(alpha, np.asarray(s, dtype=np.float64)) / zeta(alpha, s_min)


def _ks(tail: np.ndarray, s_min: int, alpha: float) -> float:
    """Largest distance between the empirical and the fitted P(S >= s) over the tail's values."""
    values = np.unique(tail)
    empirical = 1.0 - np.searchsorted(tail, values, side="left") / tail.size
    return float(np.max(np.abs(empirical - power_law_ccdf(values, alpha, s_min))))
