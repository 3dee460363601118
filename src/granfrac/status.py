"""``granfrac status [RUN_DIR] [--json]``: where a run stands, from its files alone.

Which stages are done (pack.h5, bonds.h5, load.h5 finished, report/summary.json), the last
phase that a pack not yet done has kept (pack_phase.h5), the load's status, its steps and
strain, the peak so far, its last checkpoint and that checkpoint's age, and the config keys
that differ from the defaults (DESIGN §2). The load's status is the one
its load.h5 records (running | finished | failed | interrupted), except that a ``running`` run
whose process, on this machine, no longer exists is ``stopped``: it was killed without a
word (SIGKILL, a crash, the machine going down) and resumes from its last checkpoint. A load
that has not reached its first checkpoint has no load.h5 yet.

Fast on any run: it reads attributes and series, not snapshots, and imports no Numba.
"""

from __future__ import annotations

import json
import os
import socket
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from granfrac.config import Config, config_from_yaml_text, differences
from granfrac.curve import axial_stress, peak_index
from granfrac.io.hdf5 import read_attrs
from granfrac.io.load import read_load_head

STAGE_FILES = {"pack": "pack.h5", "bond": "bonds.h5", "load": "load.h5",
               "report": "report/summary.json"}


def run_status(run_dir: Path, now: datetime | None = None) -> dict[str, Any]:
    """The status of ``run_dir`` as a dict (the ``--json`` output); ``now`` for the ages."""
    now = now or datetime.now(timezone.utc)
    stages = {stage: (run_dir / name).is_file() for stage, name in STAGE_FILES.items()}
    status: dict[str, Any] = {"run_dir": str(run_dir), "stages": stages, "load": None}
    config_yaml = None
    for stage in ("bond", "pack"):
        if stages[stage]:
            config_yaml = read_attrs(run_dir / STAGE_FILES[stage], stage)[0].config_yaml
            break
    if stages["load"]:
        head = read_load_head(run_dir / "load.h5")
        config_yaml = head.config_yaml
        status["load"] = _load_status(head, now)
        stages["load"] = status["load"]["status"] == "finished"
    phase_file = run_dir / "pack_phase.h5"
    if not stages["pack"] and phase_file.is_file():
        header, attrs = read_attrs(phase_file, "pack_phase")
        config_yaml = header.config_yaml
        status["pack_phase"] = attrs["phase"] + (f" round {attrs['rounds']}"
                                                 if attrs["phase"] == "compaction" else "")
    status["config_differences"] = _non_defaults(config_yaml) if config_yaml else {}
    return status


def _load_status(head, now: datetime) -> dict[str, Any]:
    attrs, series = head.attrs, head.series
    stress = axial_stress(series)
    load: dict[str, Any] = {
        "status": _live_status(attrs), "stop_reason": attrs.get("stop_reason", ""),
        "steps": int(attrs["steps"]),
        "strain": float(series["strain"][-1]) if stress.size else 0.0,
        "peak_stress": None, "peak_strain": None, "stress_share_of_peak": None,
        "checkpoint_step": head.checkpoint_step, "written": head.created,
        "age_s": (now - _parse_time(head.created)).total_seconds(),
        "wall_time_s": float(attrs["wall_time_s"]), "pid": attrs.get("pid"),
        "host": attrs.get("host")}
    if stress.size:
        peak = peak_index(stress)
        load.update(peak_stress=float(stress[peak]), peak_strain=float(series["strain"][peak]),
                    stress_share_of_peak=float(stress[-1] / stress[peak])
                    if stress[peak] > 0 else None)
    return load


def _live_status(attrs: dict) -> str:
    """The recorded status; ``stopped`` for a ``running`` one whose process is gone."""
    status = attrs["status"]
    if status != "running" or attrs.get("host") != socket.gethostname() or "pid" not in attrs:
        return status
    return "running" if _alive(int(attrs["pid"])) else "stopped"


def _alive(pid: int) -> bool:
    """True if a granfrac process of that id exists on this machine."""
    try:
        command = Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return False
        except PermissionError:
            return True
        return True
    return b"granfrac" in command


def _parse_time(text: str) -> datetime:
    return datetime.strptime(text, "%Y-%m-%dT%H:%M:%SZ").replace(tzinfo=timezone.utc)


def _non_defaults(config_yaml: str) -> dict[str, Any]:
    """{key: value} of the keys of a stored config that differ from the defaults (the name
    apart)."""
    config = config_from_yaml_text(config_yaml)
    defaults = Config(name=config.name)
    return {key: new for key, (_, new) in differences(defaults, config).items()}


def describe(status: dict[str, Any]) -> str:
    """The status as a few lines of text."""
    stages = status["stages"]
    lines = [f"run {status['run_dir']}",
             "stages: " + ", ".join(f"{stage} {'done' if done else 'not done'}"
                                    for stage, done in stages.items())]
    if "pack_phase" in status:
        lines.append(f"pack: stopped or running; the end of its {status['pack_phase']} is kept, "
                     "`granfrac pack` run again starts from there")
    load = status["load"]
    if load is None:
        lines.append("load: no load.h5 (not started, or running and not yet at its first "
                     "checkpoint, which comes within loading.checkpoint_minutes)")
    else:
        reason = f" ({load['stop_reason']})" if load["stop_reason"] else ""
        lines.append(f"load: {load['status']}{reason}, {load['steps']} steps, strain "
                     f"{load['strain']:.6g}, {_age(load['wall_time_s'])} of computing")
        if load["peak_stress"] is not None:
            share = load["stress_share_of_peak"]
            now = f", stress now {share:.3g} of it" if share is not None else ""
            lines.append(f"peak so far: stress {load['peak_stress']:.4g} at strain "
                         f"{load['peak_strain']:.6g}{now}")
        checkpoint = (f"step {load['checkpoint_step']}" if load["checkpoint_step"] is not None
                      else "none")
        lines.append(f"last checkpoint: {checkpoint}, written {load['written']} "
                     f"({_age(load['age_s'])} ago)")
        if load["status"] in ("interrupted", "stopped", "failed"):
            lines.append(f"continue with `granfrac load {status['run_dir']} --resume`")
    changed = status["config_differences"]
    lines.append("config keys differing from the defaults: " + (
        ", ".join(f"{key} = {value!r}" for key, value in changed.items()) or "none"))
    return "\n".join(lines)


def _age(seconds: float) -> str:
    seconds = int(round(seconds))
    if seconds < 120:
        return f"{seconds} s"
    if seconds < 7200:
        return f"{seconds // 60} min"
    return f"{seconds / 3600:.1f} h"


def run(run_dir: Path, as_json: bool) -> str:
    """The status of ``run_dir``, as JSON text or lines; InputFileError for an unreadable file."""
    status = run_status(Path(run_dir))
    return json.dumps(status, indent=2) if as_json else describe(status)
