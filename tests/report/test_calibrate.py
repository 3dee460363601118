"""granfrac calibrate on a local Dask cluster, with a fake packer and a fake runner whose tests
give the strengths of a known Mohr–Coulomb material (tests/report/test_mohr.py fits the
envelope itself)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import cloudpickle
import numpy as np
import pytest

from granfrac import calibrate
from granfrac.errors import ConfigError
from test_sweep import fake_packer, log_call

# The workers are other processes that cannot import this test module: ship its functions.
cloudpickle.register_pickle_by_value(sys.modules[__name__])

COHESION, PHI = 2e-3, np.radians(28.0)
K = (1 + np.sin(PHI)) / (1 - np.sin(PHI))
UCS = 2 * COHESION * np.sqrt(K)
RATIO = 8.0  # UCS / BTS of the fake material
NU = (0.18, 0.22, 0.26)  # Poisson's ratios of the three biaxial tests


def fake_runner(config, run_dir, pack_dir) -> Path:
    """summary.json of a test of the fake material: σ1 = UCS + K σ3 at failure."""
    run_dir = Path(run_dir)
    log_call(run_dir)
    kind = config.test.kind
    test = {"kind": kind}
    if kind == "brazilian":
        test["tensile_strength"] = UCS / RATIO
    elif kind == "biaxial":
        sigma_3 = config.test.confining_stress
        # Stopped at 3 × the uniaxial peak strain (0.005), sooner than the default 0.05.
        assert config.loading.max_strain == pytest.approx(0.015, rel=1e-12)
        k = int(round(sigma_3 / UCS * 10)) - 1  # fractions 0.1, 0.2, 0.3
        test.update(confining_stress=sigma_3, sigma_1_peak=UCS + K * sigma_3,
                    poisson_ratio=NU[k])
    summary = {"peak_stress": UCS if kind == "uniaxial" else None, "young_modulus": 0.9,
               "peak_strain": 0.005,
               "test": test}
    (run_dir / "report").mkdir(parents=True, exist_ok=True)
    (run_dir / "report" / "summary.json").write_text(json.dumps(summary))
    return run_dir


def test_calibration_of_a_known_material(tmp_path, write_config):
    from distributed import LocalCluster

    config = write_config("name: cal\nparticles: {n: 10}\n")
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                      dashboard_address=":0") as cluster:
        out = calibrate.run(config, tmp_path / "out", scheduler=cluster.scheduler_address,
                            packer=fake_packer, runner=fake_runner)
    result = json.loads((out / "calibration.json").read_text())
    assert result["ucs"] == pytest.approx(UCS, rel=1e-12)
    assert result["ucs_over_bts"] == pytest.approx(RATIO, rel=1e-12)
    assert result["poisson_ratio"] == pytest.approx(np.mean(NU), rel=1e-12)
    # The biaxial tests ran at 0.1, 0.2 and 0.3 of the UCS that the uniaxial test gave.
    sigma_3 = sorted(c["sigma_3"] for c in result["circles"])
    np.testing.assert_allclose(sigma_3, UCS * np.array([0.0, 0.1, 0.2, 0.3]), rtol=1e-12)
    envelope = result["mohr_coulomb"]
    assert envelope["cohesion"] == pytest.approx(COHESION, rel=1e-9)
    assert envelope["friction_angle_deg"] == pytest.approx(28.0, rel=1e-9)
    assert envelope["r2"] == pytest.approx(1.0, abs=1e-12)
    assert (out / "calibration.png").stat().st_size > 10_000
    assert all(run["status"] == "finished" for run in result["runs"].values())
    assert (out / "pack" / "calls").read_text().count("call") == 1  # packed once


def test_calibrate_refuses_a_test_kind_and_bad_fractions(tmp_path, write_config):
    biaxial = write_config("name: b\ntest: {kind: biaxial, confining_stress: 1e-3}\n")
    with pytest.raises(ConfigError, match="calibrate sets the tests itself"):
        calibrate.run(biaxial, tmp_path / "out")
    plain = write_config("name: p\n", name="p.yaml")
    with pytest.raises(ConfigError, match="two or more distinct fractions"):
        calibrate.run(plain, tmp_path / "out", fractions=(0.1, 1.5))
    assert not (tmp_path / "out").exists()
