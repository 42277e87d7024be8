"""The shared neighbour lookup: normalisation, ordering, dataset checks."""

from __future__ import annotations

import numpy as np
import pytest
from method_fakes import LinearTask, make_dataset

from icpi.methods.base import MethodError
from icpi.methods.neighbours import NeighbourIndex, check_dataset


def random_dataset(n=200, seed=0, scales=(1.0, 1.0, 1.0, 1.0, 1.0)):
    rng = np.random.default_rng(seed)
    v = rng.normal(size=(n, 5)) * np.asarray(scales)
    return make_dataset(v[:, :3], v[:, 3:], rng.normal(size=(n, 3)))


def brute_force(dataset, v, k):
    """Nearest-first indices by exhaustive search in std-normalised [theta, e]."""
    inputs = dataset.inputs
    std = inputs.std(axis=0)
    d = np.linalg.norm((inputs - v) / std, axis=1)
    return np.lexsort((np.arange(len(d)), d))[:k], np.sort(d)[:k]


def test_nearest_matches_brute_force_in_normalised_space():
    # dimensions on wildly different scales: unnormalised, the last one would decide alone
    dataset = random_dataset(scales=(0.01, 1.0, 100.0, 0.001, 10.0))
    index = NeighbourIndex(dataset)
    np.testing.assert_allclose(index.scale, dataset.inputs.std(axis=0))
    rng = np.random.default_rng(1)
    for _ in range(20):
        v = rng.normal(size=5) * np.array([0.01, 1.0, 100.0, 0.001, 10.0])
        idx, dist = index.nearest(v, 20)
        want_idx, want_dist = brute_force(dataset, v, 20)
        np.testing.assert_array_equal(idx, want_idx)
        np.testing.assert_allclose(dist, want_dist)
        assert np.all(np.diff(dist) >= 0)


def test_normalisation_makes_the_lookup_unit_invariant():
    # rescaling one dimension (metres -> millimetres) must not change who is nearest
    base = random_dataset(seed=3)
    scaled_theta = base.theta * np.array([1000.0, 1.0, 1.0])
    scaled = make_dataset(scaled_theta, base.error, base.delta)
    v = np.array([0.2, -0.1, 0.3, 0.0, 0.5])
    idx_a, dist_a = NeighbourIndex(base).nearest(v, 20)
    idx_b, dist_b = NeighbourIndex(scaled).nearest(v * np.array([1000.0, 1, 1, 1, 1]), 20)
    np.testing.assert_array_equal(idx_a, idx_b)
    np.testing.assert_allclose(dist_a, dist_b)


def test_a_constant_dimension_is_not_divided_by_zero():
    dataset = random_dataset(n=30)
    dataset.error[:, 1] = 0.25
    index = NeighbourIndex(dataset)
    assert index.scale[4] == 1.0
    idx, dist = index.nearest(dataset.inputs[7], 3)
    assert idx[0] == 7 and dist[0] == 0.0


def test_ties_are_broken_by_dataset_index():
    # rows 3, 2, 1, 0 are all at the same normalised distance from the origin (theta dims 0
    # and 1 have the same spread); row 4 is far away
    theta = np.array([[0, -1.0, 0], [0, 1.0, 0], [-1.0, 0, 0], [1.0, 0, 0], [2.0, 2.0, 2.0]])
    error = np.array([[0, 0], [0, 0], [0, 0], [0, 0], [1.0, 1.0]])
    index = NeighbourIndex(make_dataset(theta, error, np.zeros((5, 3))))
    idx, dist = index.nearest(np.zeros(5), 3)
    np.testing.assert_array_equal(idx, [0, 1, 2])
    assert dist[0] == dist[1] == dist[2]


def test_k_larger_than_the_dataset_returns_everything():
    dataset = random_dataset(n=7)
    idx, _ = NeighbourIndex(dataset).nearest(np.zeros(5), 20)
    assert sorted(idx.tolist()) == list(range(7))


def test_bad_queries_are_refused():
    index = NeighbourIndex(random_dataset(n=10))
    with pytest.raises(MethodError, match="5"):
        index.nearest(np.zeros(4), 3)
    with pytest.raises(MethodError, match="finite"):
        index.nearest(np.array([0, 0, np.nan, 0, 0]), 3)
    with pytest.raises(MethodError, match="k must"):
        index.nearest(np.zeros(5), 0)


def test_a_dataset_of_another_task_or_version_or_shape_is_refused():
    task = LinearTask()
    good = random_dataset(n=10)
    assert check_dataset(task, good) is good
    with pytest.raises(MethodError, match="'slide'"):
        check_dataset(task, make_dataset(good.theta, good.error, good.delta, task="slide"))
    with pytest.raises(MethodError, match="version '0'"):
        check_dataset(task, make_dataset(good.theta, good.error, good.delta, version="0"))
    with pytest.raises(MethodError, match="3 parameters"):
        check_dataset(task, make_dataset(good.theta[:, :2], good.error, good.delta[:, :2]))
    with pytest.raises(MethodError, match="needs a policy-improvement dataset"):
        check_dataset(task, None)
