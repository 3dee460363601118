"""``granfrac calibrate CONFIG.yaml``: the laboratory tests of one packing and the numbers that
a user matches to a rock's (DESIGN §6; docs/model.md, "The laboratory tests").

On the packing of CONFIG (made once), as Dask tasks like ``granfrac sweep``'s runs: the
uniaxial test and the Brazilian test at once, then, once the uniaxial test has given the UCS,
biaxial tests at confining stresses σ3 = f × UCS for each fraction f (default 0.1, 0.2, 0.3),
each stopped at STRAIN_FACTOR × the uniaxial peak strain if its deviator has not dropped by
then.
Each test is a run folder branched from the packing, bonded, loaded and reported as
``sweep.run_from_packing`` does, its ``test.*`` keys as overrides::

    OUT/pack/              pack.h5 (kept if it exists with the same pack keys)
    OUT/uniaxial/, OUT/brazilian/, OUT/biaxial_f<f>/     each a run with its report/
    OUT/calibration.json   the numbers below
    OUT/calibration.png    the Mohr circles, the envelope and the curves

calibration.json: ``ucs`` (peak axial stress of the uniaxial test), ``bts`` (2 F_peak / (πD)),
``ucs_over_bts``, ``young_modulus`` (E_M of the uniaxial test), ``poisson_ratio`` (mean of the
biaxial tests', report.labtests) and each test's, ``circles`` (σ3, σ1 at the peak of each
compression test: the uniaxial one at σ3 = 0, the biaxial ones at their prescribed σ3, with
``peak_at_end`` true when the peak is the test's last record: it stopped before its peak),
``mohr_coulomb`` (report.mohr: c, φ_f, R² of the line σ1 = σ_c + K σ3 through them), and
``runs`` (each test's folder, status and error). OUT is ``runs/<name>_calibration`` by default.
A run whose report/summary.json exists is not run again. If a test failed, calibration.json is
written with what the others gave, then the command ends with a SimulationError.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Sequence

from granfrac.config import Config, load_config
from granfrac.errors import ConfigError, SimulationError
from granfrac.io.load import read_load
from granfrac.progress import Progress, null_progress
from granfrac.report import figures
from granfrac.report.labtests import deviator
from granfrac.report.mohr import fit_envelope
from granfrac.report.summary import write_summary
from granfrac.sweep import (SUMMARY, Packer, Runner, _has_packing, _on_one_thread, _one_line,
                            _packing_task, dask_client, make_packing, run_from_packing)

FRACTIONS = (0.1, 0.2, 0.3)
PACK = "pack"
# Under confinement the deviator seldom falls to half its peak, and a biaxial test would run to
# loading.max_strain: calibrate stops it at this many times the uniaxial peak strain (the
# demo's biaxial peaks came at 0.7, 1.2 and 2.5 times it at σ3 = 0.1, 0.2 and 0.3 UCS), if that
# is sooner.
STRAIN_FACTOR = 3.0


def test_config(config: Config, kind: str, max_strain: float | None = None, **keys) -> Config:
    """``config`` with its ``test`` group replaced by ``kind`` and ``keys`` (validated), and
    ``loading.max_strain`` lowered to ``max_strain`` if given."""
    data = config.model_dump()
    data["test"] = {"kind": kind, **{k: v for k, v in keys.items() if v is not None}}
    if max_strain is not None:
        data["loading"]["max_strain"] = min(data["loading"]["max_strain"], max_strain)
    try:
        return Config.model_validate(data)
    except ValueError as err:
        raise ConfigError(f"calibrate: test.kind = {kind!r} with {keys}: {err}") from None


def run(config_path: str | Path, out: Path | None = None, fractions: Sequence[float] = FRACTIONS,
        diameter: float | None = None, workers: int | None = None, scheduler: str | None = None,
        progress: Progress = null_progress, overrides: Sequence[str] = (),
        packer: Packer | None = None, runner: Runner | None = None) -> Path:
    """Run the calibration of ``config_path`` (with ``--set`` ``overrides``); return OUT.

    fractions : the σ3 / UCS of the biaxial tests (two or more, distinct, in (0, 1]).
    diameter : the Brazilian disc's (null: its default). workers, scheduler : as for a sweep.
    packer, runner : as for a sweep (default: the pack stage; bond, load and report).
    Raises ConfigError before anything runs for a bad config or option.
    """
    if workers is not None and scheduler is not None:
        raise ConfigError("give either --workers or --scheduler, not both")
    fractions = sorted(float(f) for f in fractions)
    if len(set(fractions)) < 2 or not all(0.0 < f <= 1.0 for f in fractions):
        raise ConfigError(f"--fractions {fractions}: expected two or more distinct fractions of "
                          "the UCS in (0, 1]")
    base = load_config(config_path, list(overrides))
    if base.test.kind != "uniaxial":
        raise ConfigError(f"{config_path}: test.kind = {base.test.kind!r}: calibrate sets the "
                          "tests itself; leave test.kind out (or uniaxial)")
    out = Path(out if out is not None else Path("runs") / f"{base.name}_calibration").resolve()
    uniaxial = test_config(base, "uniaxial")
    brazilian = test_config(base, "brazilian", diameter=diameter)
    pack_dir = out / PACK
    dirs = {"uniaxial": out / "uniaxial", "brazilian": out / "brazilian"}
    results: dict[str, dict] = {}

    with dask_client(workers, scheduler) as client:
        packed = (pack_dir if _has_packing(pack_dir, base) else
                  client.submit(_on_one_thread, _packing_task, packer or make_packing, base,
                                pack_dir, pure=False))

        def submit(name: str, config: Config):
            if (dirs[name] / SUMMARY).is_file():
                return None
            return client.submit(_on_one_thread, runner or run_from_packing, config,
                                 dirs[name], packed, pure=False)

        futures = {"uniaxial": submit("uniaxial", uniaxial),
                   "brazilian": submit("brazilian", brazilian)}
        n_tests = 2 + len(fractions)
        progress("calibrate", 0, n_tests)
        _settle("uniaxial", futures, dirs, results)
        summary = results["uniaxial"].get("summary", {})
        ucs = summary.get("peak_stress")
        if ucs is None:
            raise SimulationError(f"calibrate: the uniaxial test failed, so the confining "
                                  f"stresses are unknown: {results['uniaxial']['error']}")
        progress("calibrate", 1, n_tests, ucs=ucs)
        for f in fractions:
            name = f"biaxial_f{f:g}"
            dirs[name] = out / name
            futures[name] = submit(name, test_config(
                base, "biaxial", max_strain=STRAIN_FACTOR * summary["peak_strain"],
                confining_stress=f * ucs))
        for k, name in enumerate(n for n in futures if n != "uniaxial"):
            _settle(name, futures, dirs, results)
            progress("calibrate", 2 + k, n_tests)
    calibration = calibrate(results, out)
    write_summary(calibration, out / "calibration.json")
    _draw(calibration, dirs, out / "calibration.png")
    failed = [name for name, r in results.items() if r["status"] == "failed"]
    if failed:
        raise SimulationError(f"calibrate: {len(failed)} of {len(results)} tests failed, first "
                              f"{failed[0]}: {results[failed[0]]['error']} (see "
                              f"{out / 'calibration.json'})")
    return out


def _settle(name: str, futures: dict, dirs: dict, results: dict) -> None:
    """Wait for the test ``name`` and record its status, error and summary in ``results``."""
    future = futures[name]
    result = {"run_dir": dirs[name].name, "status": "skipped" if future is None else "finished",
              "error": ""}
    try:
        if future is not None:
            future.result()
        result["summary"] = json.loads((dirs[name] / SUMMARY).read_text(encoding="utf-8"))
    except Exception as err:  # noqa: BLE001 - any failure of a test is recorded
        result["status"], result["error"] = "failed", _one_line(err)
    results[name] = result


def calibrate(results: dict[str, dict], out: Path) -> dict:
    """calibration.json from the tests' summaries (module docstring); missing numbers null."""
    summaries = {name: r.get("summary") for name, r in results.items()}
    uniaxial, brazilian = summaries.get("uniaxial"), summaries.get("brazilian")
    ucs = uniaxial["peak_stress"] if uniaxial else None
    bts = brazilian["test"]["tensile_strength"] if brazilian else None
    circles = [] if ucs is None else [{"test": "uniaxial", "sigma_3": 0.0, "sigma_1": ucs}]
    poisson = {}
    for name, summary in summaries.items():
        if summary is not None and summary["test"]["kind"] == "biaxial":
            test = summary["test"]
            circles.append({"test": name, "sigma_3": test["confining_stress"],
                            "sigma_1": test["sigma_1_peak"],
                            "peak_at_end": test.get("peak_at_end", False)})
            poisson[name] = test["poisson_ratio"]
    envelope = None
    if len(circles) >= 2:
        try:
            envelope = fit_envelope([c["sigma_3"] for c in circles],
                                    [c["sigma_1"] for c in circles]).summary()
        except ValueError as err:
            envelope = {"error": str(err)}
    known = [v for v in poisson.values() if v is not None]
    return {
        "ucs": ucs,
        "bts": bts,
        "ucs_over_bts": ucs / bts if ucs is not None and bts else None,
        "young_modulus": uniaxial["young_modulus"] if uniaxial else None,
        "poisson_ratio": sum(known) / len(known) if known else None,
        "poisson_ratio_by_test": poisson,
        "circles": circles,
        "mohr_coulomb": envelope,
        "brazilian": brazilian["test"] if brazilian else None,
        "runs": {name: {k: r[k] for k in ("run_dir", "status", "error")}
                 for name, r in results.items()},
    }


def _draw(calibration: dict, dirs: dict[str, Path], path: Path) -> None:
    """calibration.png from calibration.json and the tests' load.h5 series."""
    curves = {}
    for name, folder in dirs.items():
        load_path = folder / "load.h5"
        if not load_path.is_file():
            continue
        stored = read_load(load_path)
        series = stored.series
        if name.startswith("biaxial"):
            curves[name] = (series["strain"],
                            deviator(series, float(stored.attrs["confining_stress"])))
        else:
            curves[name] = (series["strain"], 0.5 * (series["stress_top"]
                                                      + series["stress_bottom"]))
    figures.plot_calibration(calibration, curves, path)
