"""Why the partial narrow phases run, and what the steps solved again cost, from a checkpoint.

Resumes RUN_DIR's load from the last checkpoint of its load.h5 (as ``granfrac load --resume``
does) and takes ``--steps`` steps. Before each it reads the engine's own test (contact.persist
``mark_moved``): the bodies beyond half ``refresh_distance`` from where their last narrow phase
saw them trigger a pass, which looks at the pairs of those beyond a quarter and collides those
of them that have moved relative to themselves (``mark_pairs``). Prints how many steps ran a
pass, the triggering bodies a pass, how many of them had no contact point within DISTANT_GAP
refresh distances (flying fragments, grains leaving a free side), the steps whose every trigger
was of that kind, the bodies marked and the pairs collided a pass; and the steps solved again
with every contact (contact.distant), their count and wall time against the window's.

    .venv/bin/python bench/passes.py runs/p29_120k --steps 300
    .venv/bin/python bench/passes.py runs/p29_120k --steps 50000 --no-triggers   # re-solves only
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from granfrac.contact.distant import DISTANT_GAP
from granfrac.contact.persist import mark_moved
from sweep import resumed_scene
from timing import Timer


def beyond(engine, distance: float, rows: np.ndarray) -> np.ndarray:
    """The rows that have moved by more than ``distance`` since their last narrow phase, by the
    engine's own measure (``mark_moved``, which writes them into the scratch ``rows``)."""
    mark_moved(engine.q, engine.q_narrow, engine.radius_bound, engine.n_bodies, distance,
               distance, rows)
    return rows


def near_bodies(engine) -> np.ndarray:
    """Rows with a contact point within DISTANT_GAP refresh distances."""
    c, nc = engine.contacts, engine.n_contacts
    close = c.gap[:nc] < DISTANT_GAP * engine.params.refresh_distance
    near = np.zeros(len(engine.q), dtype=bool)
    near[c.i[:nc][close]] = True
    near[c.j[:nc][close]] = True
    return near


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", type=Path)
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--no-triggers", action="store_true",
                        help="time the steps only (the triggers' reading costs a few ms a step)")
    args = parser.parse_args()
    engine = resumed_scene(args.run_dir, 0).engine
    p = engine.params
    half = 0.5 * p.refresh_distance if p.local_refresh else p.refresh_distance
    solve_again = engine._solve_with_every_contact = Timer(engine._solve_with_every_contact)
    solved_before = engine.n_solved_again
    first = engine.step_count
    rows = np.zeros(len(engine.q), dtype=np.bool_)
    passes = triggers = isolated = only_isolated = marked = 0
    collided = getattr(engine, "n_pairs_collided", 0)  # an older engine has no such count
    elapsed = 0.0
    for _ in range(args.steps):
        if not args.no_triggers:
            triggering = np.flatnonzero(beyond(engine, half, rows))
            if len(triggering):
                alone = ~near_bodies(engine)[triggering]
                passes += 1
                triggers += len(triggering)
                isolated += int(alone.sum())
                only_isolated += bool(alone.all())
                marked += int(np.count_nonzero(beyond(engine, 0.5 * half, rows)))
        started = time.perf_counter()
        engine.step()
        elapsed += time.perf_counter() - started
    per_pass = max(passes, 1)
    print(f"{args.steps} steps from step {first}: {elapsed:.1f} s in the steps, "
          f"{1e3 * elapsed / args.steps:.2f} ms a step")
    if not args.no_triggers:
        print(f"passes at {passes} steps; {triggers / per_pass:.1f} triggering bodies a pass, "
              f"{isolated / per_pass:.1f} of them with no contact point within {DISTANT_GAP:g} "
              f"refresh distances; {only_isolated} passes triggered by such bodies only; "
              f"{marked / per_pass:.0f} bodies marked a pass, "
              f"{(getattr(engine, 'n_pairs_collided', 0) - collided) / per_pass:.0f} pairs "
              f"collided a pass")
    seconds, n = solve_again.total, engine.n_solved_again - solved_before
    print(f"{n} steps solved again with every contact: {seconds:.2f} s "
          f"({100 * seconds / max(elapsed, 1e-9):.1f}% of the steps' time), "
          f"{1e3 * seconds / max(n, 1):.2f} ms each")


if __name__ == "__main__":
    main()
