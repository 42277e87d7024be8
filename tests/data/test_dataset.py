"""Dataset files: round trip, and loud failure on missing, truncated or foreign files."""

from __future__ import annotations

import json
import zipfile

import numpy as np
import pytest

from icpi.data import FORMAT_VERSION, DatasetError, ImprovementDataset, load, load_for


def _dataset(n: int = 7, task: str = "slide", version: str = "1") -> ImprovementDataset:
    rng = np.random.default_rng(0)
    return ImprovementDataset(
        task=task,
        task_version=version,
        theta=rng.normal(size=(n, 3)),
        error=rng.normal(size=(n, 2)),
        delta=rng.normal(size=(n, 3)),
        theta_star=rng.normal(size=(n, 3)),
        cost=rng.uniform(size=n),
        goal=rng.normal(size=(n, 2)),
        instance_seed=np.arange(n, dtype=np.int64) + 1_000_000,
        states=[rng.normal(size=(int(rng.integers(1, 30)), 2)) for _ in range(n)],
        meta={"build_seconds": 1.5},
    )


def test_round_trip_keeps_every_array_and_trajectory(tmp_path):
    original = _dataset()
    path = original.save(tmp_path / "d.npz")
    loaded = load(path)
    assert loaded.task == "slide" and loaded.task_version == "1"
    for name in ("theta", "error", "delta", "theta_star", "cost", "goal", "instance_seed"):
        np.testing.assert_array_equal(getattr(loaded, name), getattr(original, name))
    assert len(loaded.states) == len(original.states)
    for a, b in zip(loaded.states, original.states, strict=True):
        np.testing.assert_array_equal(a, b)
    assert loaded.meta["build_seconds"] == 1.5
    np.testing.assert_array_equal(loaded.inputs, np.hstack([original.theta, original.error]))


def test_missing_file_names_the_path_and_the_fix(tmp_path):
    with pytest.raises(DatasetError, match=r"does not exist.*icpi dataset build"):
        load(tmp_path / "nope.npz")


def test_truncated_file_is_refused(tmp_path):
    path = _dataset().save(tmp_path / "d.npz")
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(DatasetError, match="truncated"):
        load(path)


def test_garbage_file_is_refused(tmp_path):
    path = tmp_path / "d.npz"
    path.write_bytes(b"not a dataset at all")
    with pytest.raises(DatasetError):
        load(path)


def _rewrite_header(path, **changes):
    with np.load(path) as npz:
        arrays = {k: npz[k] for k in npz.files}
    header = json.loads(str(arrays["header"]))
    header.update(changes)
    arrays["header"] = np.array(json.dumps(header))
    np.savez(path, **arrays)


def test_wrong_format_version_is_refused(tmp_path):
    path = _dataset().save(tmp_path / "d.npz")
    _rewrite_header(path, format_version=FORMAT_VERSION + 1)
    with pytest.raises(DatasetError, match="format version"):
        load(path)


def test_missing_array_is_refused(tmp_path):
    path = _dataset().save(tmp_path / "d.npz")
    with np.load(path) as npz:
        arrays = {k: npz[k] for k in npz.files if k != "delta"}
    np.savez(path, **arrays)
    with pytest.raises(DatasetError, match="delta"):
        load(path)


def test_non_finite_values_are_refused(tmp_path):
    bad = _dataset()
    bad.error[2, 1] = np.nan
    path = bad.save(tmp_path / "d.npz")
    with pytest.raises(DatasetError, match="non-finite"):
        load(path)


def test_dataset_of_another_task_or_version_is_refused(tmp_path):
    path = _dataset(task="slide", version="1").save(tmp_path / "d.npz")
    with pytest.raises(DatasetError, match="not 'slide-gc'"):
        load_for("slide-gc", "1", path)
    with pytest.raises(DatasetError, match="task version"):
        load_for("slide", "2", path)
    assert len(load_for("slide", "1", path)) == 7


def test_save_is_atomic_and_leaves_no_temporary(tmp_path):
    _dataset().save(tmp_path / "d.npz")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d.npz"]
    assert zipfile.is_zipfile(tmp_path / "d.npz")
