"""``granfrac run``: the four stages in order on one run directory (DESIGN §1)."""

from __future__ import annotations

from pathlib import Path

from granfrac.config import Config
from granfrac.errors import Interrupted
from granfrac.progress import Progress


def run(config: Config, run_dir: Path, progress: Progress) -> Path:
    """pack -> bond -> load -> report; return the report directory."""
    from granfrac import report
    from granfrac.stages import bond, load, pack

    pack.run(config, run_dir, progress)
    bond.run(run_dir, progress)
    try:
        load.run(run_dir, progress)
    except Interrupted as err:
        raise Interrupted(f"{err}, then `granfrac report {run_dir}`", err.signum) from None
    return report.run(run_dir, progress)
