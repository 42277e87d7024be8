"""build_dataset on a cheap analytic task (labels, seeds, meta, determinism), and rebuilds of
shipped datasets made on another machine."""

from __future__ import annotations

import numpy as np
import pytest

from icpi.data import load
from icpi.data.build import TRAINING_SEED_START, build_dataset
from icpi.errors import InputError
from icpi.tasks.base import PolicySpace, Rollout, Task, TaskInstance
from icpi.tasks.numerics import fingerprint


class _Plane(Task):
    """s = A x (x = theta normalised to [0, 1]^3); the goal moves with the seed."""

    name = "plane"
    goal_conditioned = True
    error_bound = 10.0
    space = PolicySpace(("a", "b", "c"), ("m", "m", "s"), np.zeros(3), np.array([1.0, 2.0, 4.0]))
    theta_0 = np.array([0.5, 1.0, 2.0])

    def sample(self, seed: int) -> TaskInstance:
        goal = np.random.default_rng(seed).uniform(0.3, 0.7, 2)
        return _PlaneInstance(self, seed, goal)


class _PlaneInstance(TaskInstance):
    def __init__(self, task: _Plane, seed: int, goal: np.ndarray) -> None:
        self.task, self.seed, self.goal, self.tau = task, seed, goal, {}

    def rollout(self, theta: object) -> Rollout:
        requested, clipped, was_clipped = self.task.space.check(theta)
        x = (clipped - self.task.space.low) / self.task.space.width
        s = np.array([x[0] + 0.5 * x[1], x[1] - 0.3 * x[2] + 0.2])
        error = s - self.goal
        states = np.vstack([np.zeros(2), s])
        cost = float(np.linalg.norm(error))
        times = np.array([0.0, 1.0])
        return Rollout(clipped, requested, was_clipped, states, times, self.goal, error, cost)


def test_build_labels_policies_near_theta_star_and_records_how(tmp_path):
    task = _Plane()
    data = build_dataset(task, n_instances=3, samples_per_instance=4)
    assert len(data) == 12
    assert data.training_seeds == set(range(TRAINING_SEED_START, TRAINING_SEED_START + 3))
    np.testing.assert_allclose(data.delta, data.theta_star - data.theta)
    assert np.all(data.theta >= task.space.low) and np.all(data.theta <= task.space.high)
    for i, seed in enumerate(data.instance_seed):
        np.testing.assert_array_equal(data.theta_star[i], data.theta_star[4 * (i // 4)])
        instance = task.sample(int(seed))
        assert instance.rollout(data.theta_star[i]).cost < 0.005  # theta* solves its instance
        np.testing.assert_allclose(data.error[i], instance.rollout(data.theta[i]).error)
    meta = data.meta
    assert meta["builder"] == "icpi.data.build.build_dataset"
    assert meta["settings"]["n_instances"] == 3 and meta["settings"]["samples_per_instance"] == 4
    assert meta["settings"]["search"]["margin"] == 0.05
    assert meta["stats"]["unsolved_instances"] == 0
    assert meta["stats"]["theta_star_on_bound"] == {"distinct": 3, "on_bound": 0}
    assert meta["numerics"] == fingerprint()  # the numerics that built it
    again = build_dataset(task, n_instances=3, samples_per_instance=4)
    np.testing.assert_array_equal(again.theta, data.theta)  # deterministic
    loaded = load(data.save(tmp_path / "plane.npz"))
    assert loaded.meta == data.meta and loaded.task == "plane"


@pytest.mark.parametrize(
    "kwargs", [{"n_instances": 0}, {"samples_per_instance": 0}, {"first_seed": 5}]
)
def test_bad_build_arguments_are_refused(kwargs):
    with pytest.raises(InputError):
        build_dataset(_Plane(), **kwargs)


#: theta* of a rebuild on other numerics, as a fraction of each parameter's range: measured up
#: to 8.5e-13 (slide-gc's 30 instances rebuilt with OpenBLAS's Sandybridge kernels on an AVX2
#: CPU vs the shipped AVX-512 build; every search took the same branches), with a margin
#: (docs/reproducibility.md); a search that took another branch lands ~1e-2 apart
THETA_STAR_TOLERANCE = 1e-9


@pytest.mark.numerics
@pytest.mark.parametrize("name", ["slide", "slide-gc"])
def test_a_rebuild_agrees_with_the_shipped_dataset_within_the_tolerance(name):
    """The shipped dataset was built on another machine: rebuilding its first two training
    instances here finds the same theta* (the same search branches) within the tolerance, and
    the same examples within the task's outcome tolerance."""
    import icpi.tasks
    from icpi.data import dataset as datasets

    task = icpi.tasks.make(name)
    shipped = datasets.load(datasets.shipped_path(name))
    rebuilt = build_dataset(task, n_instances=2)
    rows = np.isin(shipped.instance_seed, rebuilt.instance_seed)
    assert rows.sum() == len(rebuilt) == 20
    np.testing.assert_array_equal(shipped.instance_seed[rows], rebuilt.instance_seed)
    width = task.space.width
    np.testing.assert_allclose(rebuilt.theta_star / width, shipped.theta_star[rows] / width,
                               rtol=0, atol=THETA_STAR_TOLERANCE)  # fmt: skip
    np.testing.assert_allclose(rebuilt.theta / width, shipped.theta[rows] / width, rtol=0,
                               atol=THETA_STAR_TOLERANCE)  # fmt: skip
    atol = task.outcome_tolerance.atol
    np.testing.assert_allclose(rebuilt.error, shipped.error[rows], rtol=0, atol=atol)
    np.testing.assert_allclose(rebuilt.cost, shipped.cost[rows], rtol=0, atol=atol)
