"""Behaviour of the baselines of paper Sec. 5.1.1 on the analytic linear task."""

from __future__ import annotations

import json

import numpy as np
import pytest
from method_fakes import LinearTask, linear_task_dataset, make_dataset

from icpi.methods.base import MethodError
from icpi.methods.bayes_opt import BayesOpt
from icpi.methods.knn import KNN, LinearKNN
from icpi.methods.random_shooting import RandomShooting
from icpi.tasks.base import Rollout


def fake_rollout(theta, cost, error=(0.0, 0.0)):
    theta = np.asarray(theta, float)
    return Rollout(
        theta=theta,
        requested_theta=theta,
        clipped=False,
        states=np.zeros((1, 2)),
        times=np.zeros(1),
        goal=np.zeros(2),
        error=np.asarray(error, float),
        cost=float(cost),
    )


# --- random shooting ------------------------------------------------------------------------


def test_random_shooting_std_is_half_the_best_cost_times_the_bound_width():
    task = LinearTask()
    theta = np.array([0.1, -0.2, 0.3])
    history = [fake_rollout([0.5, 0.5, 0.5], 0.4), fake_rollout(theta, 0.02)]
    steps = np.array(
        [RandomShooting().propose(task, history, seed).theta - theta for seed in range(4000)]
    )
    want = 0.5 * 0.02 * task.space.width  # [0.02, 0.02, 0.04]
    np.testing.assert_allclose(steps.std(axis=0), want, rtol=0.05)
    assert np.all(np.abs(steps.mean(axis=0)) < 4 * want / np.sqrt(4000))
    info = RandomShooting().propose(task, history, 0).info
    np.testing.assert_allclose(info["std"], want)
    json.dumps(info)


def test_random_shooting_scales_with_the_cost_and_stops_at_zero_cost():
    task = LinearTask()
    theta = np.array([0.1, -0.2, 0.3])
    small = RandomShooting().propose(task, [fake_rollout(theta, 0.01)], 7).theta - theta
    large = RandomShooting().propose(task, [fake_rollout(theta, 0.1)], 7).theta - theta
    np.testing.assert_allclose(large, 10 * small)  # same draw, ten times the std
    zero = RandomShooting().propose(task, [fake_rollout(theta, 0.0)], 7)
    np.testing.assert_array_equal(zero.theta, theta)


def test_random_shooting_clips_to_bounds_and_is_deterministic_per_seed():
    task = LinearTask()
    history = [fake_rollout([1.0, -1.0, 2.0], 5.0)]
    proposals = [RandomShooting().propose(task, history, s) for s in range(50)]
    thetas = np.array([p.theta for p in proposals])
    assert np.all(thetas >= task.theta_min) and np.all(thetas <= task.theta_max)
    assert any(p.info["clipped"] for p in proposals)
    np.testing.assert_array_equal(RandomShooting().propose(task, history, 3).theta, thetas[3])
    with pytest.raises(MethodError):
        RandomShooting().propose(task, [fake_rollout([0, 0, 0], float("nan"))], 0)


# --- KNN-5 and Lin. KNN-20 ------------------------------------------------------------------


def test_knn5_is_the_mean_of_the_5_nearest_labels_by_brute_force():
    task = LinearTask()
    dataset = linear_task_dataset()
    inst = task.sample(3)
    history = [inst.rollout(task.theta_0), inst.rollout([0.3, 0.2, -0.4])]
    best = min(history, key=lambda r: r.cost)
    v = np.concatenate([best.theta, best.error])
    dist = np.linalg.norm((dataset.inputs - v) / dataset.inputs.std(axis=0), axis=1)
    nearest = np.argsort(dist, kind="stable")[:5]
    want = np.clip(best.theta + dataset.delta[nearest].mean(axis=0), task.theta_min, task.theta_max)
    proposal = KNN(dataset).propose(task, history, seed=0)
    np.testing.assert_allclose(proposal.theta, want)
    assert sorted(proposal.info["neighbours"]) == sorted(nearest.tolist())


def test_lin_knn20_recovers_an_exactly_linear_label_rule():
    rng = np.random.default_rng(4)
    v = rng.uniform(-1, 1, size=(300, 5)) * np.array([1.0, 1.0, 2.0, 0.1, 0.1])
    W = rng.normal(size=(5, 3))
    c = np.array([0.05, -0.02, 0.1])
    dataset = make_dataset(v[:, :3], v[:, 3:], v @ W + c)
    task = LinearTask()
    query = fake_rollout([0.2, -0.3, 0.5], 0.1, error=(0.03, -0.02))
    q = np.concatenate([query.theta, query.error])
    proposal = LinearKNN(dataset).propose(task, [query], seed=0)
    np.testing.assert_allclose(proposal.theta, np.clip(query.theta + q @ W + c, -1, 2), atol=1e-9)
    assert proposal.info["rank"] == 6 and len(proposal.info["neighbours"]) == 20
    # knn-5 does not: averaging labels is not evaluating the rule at the query
    assert not np.allclose(KNN(dataset).propose(task, [query], 0).theta, proposal.theta, atol=1e-3)


def test_lin_knn_uses_only_the_neighbourhood():
    # a label rule that is linear on each side of theta_0 = 0 with different slopes:
    # queried far on the right, only right-hand examples must matter
    rng = np.random.default_rng(5)
    theta = rng.uniform(-1, 1, size=(400, 3))
    error = rng.uniform(-0.1, 0.1, size=(400, 2))
    slope = np.where(theta[:, :1] > 0, -1.0, 3.0)
    delta = slope * theta
    dataset = make_dataset(theta, error, delta)
    query = fake_rollout([0.8, 0.6, 0.7], 0.1, error=(0.0, 0.0))
    proposal = LinearKNN(dataset).propose(LinearTask(), [query], seed=0)
    np.testing.assert_allclose(proposal.theta, [0.0, 0.0, 0.0], atol=1e-9)


def test_dataset_methods_refuse_a_dataset_of_another_task():
    d = linear_task_dataset()
    other = make_dataset(d.theta, d.error, d.delta, task="rope-swing")
    history = [fake_rollout([0, 0, 0], 1.0)]
    for method in (KNN(other), LinearKNN(other)):
        with pytest.raises(MethodError, match="'rope-swing'"):
            method.propose(LinearTask(), history, seed=0)


# --- Bayesian optimisation ------------------------------------------------------------------


def quadratic_history(task, thetas):
    optimum = np.array([0.4, -0.3, 1.0])
    scale = task.space.width
    return [
        fake_rollout(t, float(np.sum(((np.asarray(t) - optimum) / scale) ** 2))) for t in thetas
    ]


def test_bayes_opt_improves_on_a_quadratic_within_bounds_and_is_deterministic():
    task = LinearTask()
    history = quadratic_history(task, [task.theta_0])
    method = BayesOpt()
    for _ in range(15):
        proposal = method.propose(task, history, seed=1)
        assert np.all(proposal.theta >= task.theta_min) and np.all(proposal.theta <= task.theta_max)
        json.dumps(proposal.info)
        history += quadratic_history(task, [proposal.theta])
    costs = [r.cost for r in history]
    assert min(costs) < 0.25 * costs[0]
    # replaying the same history gives the same proposals; another seed differs
    replay = BayesOpt().propose(task, history[:5], seed=1)
    np.testing.assert_array_equal(replay.theta, history[5].theta)
    assert not np.array_equal(BayesOpt().propose(task, history[:5], seed=2).theta, replay.theta)


def test_bayes_opt_accepts_repeated_policies():
    task = LinearTask()
    history = quadratic_history(task, [task.theta_max, task.theta_max, task.theta_0])
    theta = BayesOpt().propose(task, history, seed=0).theta
    assert np.all(theta >= task.theta_min) and np.all(theta <= task.theta_max)
