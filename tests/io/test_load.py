"""load.h5: what the writer is given, the reader gives back; broken files are named."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from granfrac.errors import InputFileError
from granfrac.io.load import ATTRS, SERIES, Snapshot, read_load, write_load

CONFIG_YAML = "name: demo\nseed: 3\n"


def make_series(n: int = 5) -> dict[str, np.ndarray]:
    series = {name: np.arange(n, dtype=np.float64) + k for k, name in enumerate(SERIES)}
    series["energy_bond"] = np.linspace(0.0, 1.0, n)  # a name the schema does not list
    return series


def make_snapshot(k: int, n: int = 4, n_bonds: int = 6) -> Snapshot:
    rng = np.random.default_rng(k)
    return Snapshot(step=10 * k, time=1.0 * k, strain=1e-3 * k,
                    center=rng.random((n, 2)), angle=rng.random(n),
                    broken=rng.random(n_bonds) < 0.5,
                    contact_i=np.array([0, 1, n]), contact_j=np.array([1, 2, 3]),
                    contact_normal=np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 1.0]]),
                    contact_rn=rng.random(3), wall_point=rng.random((2, 2)))


def make_attrs(**changes) -> dict:
    attrs = {"n_particles": 4, "sample_width": 2.0, "sample_height": 2.4, "status": "finished",
             "stop_reason": "stress below 0.5 of the peak", "steps": 40, "wall_time_s": 1.5,
             "non_converged_steps": 0, "mean_iterations": 12.5, "max_residual": 1e-5}
    attrs.update(changes)
    return attrs


def test_everything_written_is_read_back(tmp_path):
    path = tmp_path / "load.h5"
    series, snapshots = make_series(), [make_snapshot(k) for k in range(3)]
    checkpoint = {"velocity": np.ones((4, 3)), "delta": np.zeros((6, 2))}
    write_load(path, series, snapshots, checkpoint, CONFIG_YAML, 3, None, make_attrs())
    load = read_load(path)
    assert set(load.series) == set(series)
    for name, values in series.items():
        assert load.series[name].dtype == np.float64
        np.testing.assert_array_equal(load.series[name], values)
    assert len(load.snapshots) == 3
    for got, sent in zip(load.snapshots, snapshots):
        assert (got.step, got.time, got.strain) == (sent.step, sent.time, sent.strain)
        assert isinstance(got.step, int)
        for name in ("center", "angle", "broken", "contact_i", "contact_j", "contact_normal",
                     "contact_rn", "wall_point"):
            np.testing.assert_array_equal(getattr(got, name), getattr(sent, name))
        assert got.broken.dtype == np.bool_ and got.contact_i.dtype == np.int64
    assert set(load.checkpoint) == set(checkpoint)
    np.testing.assert_array_equal(load.checkpoint["velocity"], checkpoint["velocity"])
    assert load.checkpoint_step == 40
    assert {name: load.attrs[name] for name in ATTRS} == make_attrs()
    assert (load.config_yaml, load.seed) == (CONFIG_YAML, 3)


def test_snapshots_keep_their_time_order_past_ten(tmp_path):
    path = tmp_path / "load.h5"
    write_load(path, make_series(), [make_snapshot(k) for k in range(12)], None, CONFIG_YAML,
               3, None, make_attrs())
    load = read_load(path)
    assert [s.step for s in load.snapshots] == [10 * k for k in range(12)]
    assert load.checkpoint is None and load.checkpoint_step is None


@pytest.mark.parametrize("series, attrs, match", [
    ({k: v for k, v in make_series().items() if k != "strain"}, make_attrs(), "strain"),
    ({**make_series(), "time": np.zeros(3)}, make_attrs(), "equal length"),
    (make_series(), make_attrs(status="done"), "status"),
    (make_series(), {k: v for k, v in make_attrs().items() if k != "steps"}, "steps"),
])
def test_the_writer_refuses_what_breaks_the_schema(tmp_path, series, attrs, match):
    with pytest.raises(ValueError, match=match):
        write_load(tmp_path / "load.h5", series, [], None, CONFIG_YAML, 3, None, attrs)
    assert not (tmp_path / "load.h5").exists()


def test_a_missing_series_is_named(tmp_path):
    path = tmp_path / "load.h5"
    write_load(path, make_series(), [make_snapshot(0)], None, CONFIG_YAML, 3, None, make_attrs())
    with h5py.File(path, "a") as h5:
        del h5["series/stress_top"]
    with pytest.raises(InputFileError, match="series/stress_top"):
        read_load(path)


def test_a_missing_snapshot_dataset_is_named(tmp_path):
    path = tmp_path / "load.h5"
    write_load(path, make_series(), [make_snapshot(0)], None, CONFIG_YAML, 3, None, make_attrs())
    with h5py.File(path, "a") as h5:
        del h5["snapshots/00000/contact_rn"]
    with pytest.raises(InputFileError, match="snapshots/00000/contact_rn"):
        read_load(path)


def test_series_of_unequal_length_are_refused_on_reading(tmp_path):
    path = tmp_path / "load.h5"
    write_load(path, make_series(), [], None, CONFIG_YAML, 3, None, make_attrs())
    with h5py.File(path, "a") as h5:
        del h5["series/time"]
        h5["series/time"] = np.zeros(2)
    with pytest.raises(InputFileError, match="equal length"):
        read_load(path)
