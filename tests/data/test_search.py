"""The brute-force theta* search, on analytic tasks whose answer is known."""

from __future__ import annotations

import numpy as np
import pytest

from icpi.data.search import SearchResult, brute_force, margin, on_bound, search_settings
from icpi.tasks.base import PolicySpace, Rollout, SimulationError, Task, TaskInstance


class _Analytic(Task):
    """A 3-parameter task whose outcome is a known smooth map of theta (no simulation)."""

    name = "analytic"
    goal_conditioned = True
    space = PolicySpace(
        names=("a", "b", "c"),
        units=("rad", "m", "s"),
        low=np.array([-1.0, 0.0, 0.5]),
        high=np.array([1.0, 2.0, 5.0]),
    )
    theta_0 = np.array([0.0, 1.0, 2.75])
    error_bound = 10.0

    def sample(self, seed: int) -> _AnalyticInstance:
        return _AnalyticInstance(self, seed, np.array([0.3, -0.2]))


class _AnalyticInstance(TaskInstance):
    def __init__(self, task: _Analytic, seed: int, goal: np.ndarray, fail_if=None) -> None:
        self.task, self.seed, self.goal, self.tau = task, seed, goal, {}
        self.fail_if = fail_if
        self.calls = 0

    @staticmethod
    def outcome(theta: np.ndarray) -> np.ndarray:
        a, b, c = theta
        # nonlinear, with a 1-D family of solutions like the slide tasks (3 params, 2 outputs)
        return np.array([b**2 / c + 0.1 * np.cos(3 * a), np.sin(a) * b])

    def rollout(self, theta: object) -> Rollout:
        requested, clipped, was_clipped = self.task.space.check(theta)
        self.calls += 1
        if self.fail_if is not None and self.fail_if(clipped):
            raise SimulationError("forced failure")
        s = self.outcome(clipped)
        error = s - self.goal
        return Rollout(
            theta=clipped,
            requested_theta=requested,
            clipped=was_clipped,
            states=s[None, :],
            times=np.zeros(1),
            goal=self.goal,
            error=error,
            cost=float(np.linalg.norm(error)),
        )


def test_finds_a_solution_within_tolerance_and_counts_rollouts() -> None:
    task = _Analytic()
    inst = task.sample(0)
    result = brute_force(inst, tol=1e-4)
    assert isinstance(result, SearchResult)
    assert result.solved and result.cost < 1e-4
    assert result.n_rollouts == inst.calls
    assert result.n_rollouts > 27  # the 3^3 grid does not contain an exact solution
    np.testing.assert_allclose(inst.outcome(result.theta), inst.goal, atol=1e-4)
    assert np.all(result.theta >= task.space.low) and np.all(result.theta <= task.space.high)
    assert result.rollout is not None and result.rollout.cost == result.cost


def test_unreachable_goal_returns_the_best_rollout_unsolved() -> None:
    task = _Analytic()
    inst = _AnalyticInstance(task, 0, np.array([50.0, 0.0]))  # b^2 / c <= 8 within bounds
    result = brute_force(inst, tol=1e-3, max_rollouts_per_start=30)
    assert not result.solved
    # the best the bounds allow is b = 2, c = 0.5, a = 0: 8 + 0.1
    np.testing.assert_allclose(result.theta[1:], [2.0, 0.5], atol=1e-6)
    assert result.cost == pytest.approx(50.0 - 8.1, abs=0.01)


def test_failed_rollouts_are_counted_not_fatal() -> None:
    task = _Analytic()
    inst = _AnalyticInstance(task, 0, np.array([0.3, -0.2]), fail_if=lambda th: th[0] > 0.5)
    result = brute_force(inst, tol=1e-4)
    assert result.failures > 0 and result.solved
    all_fail = _AnalyticInstance(task, 0, np.array([0.3, -0.2]), fail_if=lambda th: True)
    with pytest.raises(SimulationError, match="every one"):
        brute_force(all_fail, grid_points=2, refine=0)


def test_a_start_near_a_solution_is_refined_before_the_grid() -> None:
    task = _Analytic()
    solution = brute_force(task.sample(0), tol=1e-4).theta
    inst = task.sample(0)
    result = brute_force(inst, tol=1e-4, starts=[solution + 0.02 * task.space.width])
    assert result.solved
    assert result.n_rollouts == inst.calls < 27  # fewer than the coarse grid alone
    np.testing.assert_allclose(inst.outcome(result.theta), inst.goal, atol=1e-4)
    # a start outside the bounds is moved into the inner box: no rollout is clipped
    clipped: list[bool] = []

    class Recorded(_AnalyticInstance):
        def rollout(self, theta: object) -> Rollout:
            result = super().rollout(theta)
            clipped.append(result.clipped)
            return result

    assert brute_force(Recorded(task, 0, inst.goal), tol=1e-4, starts=[task.space.high + 10]).solved
    assert clipped and not any(clipped)
    # which policies a call starts from is not a setting a dataset's meta records
    assert "starts" not in search_settings()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"grid_points": 1}, "grid_points"),
        ({"refine": -1}, "refine"),
        ({"starts": [[0.0, 1.0]]}, r"starts\[0\] must be 3 finite numbers, got \[0.0, 1.0\]"),
        ({"starts": [[0.0, 1.0, 2.0], [0.0, np.nan, 1.0]]}, r"starts\[1\]"),
    ],
)
def test_bad_arguments_are_refused(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        brute_force(_Analytic().sample(0), **kwargs)


class _NarrowBasinInstance(_AnalyticInstance):
    """The goal is reached only near a = -0.5 (normalised 0.25), on the finer grid but between
    the coarse grid's points, with a flat cost elsewhere that no local refinement climbs."""

    visited: list[tuple[float, ...]]

    @staticmethod
    def outcome(theta: np.ndarray) -> np.ndarray:
        a = theta[0]
        return np.array([max(0.0, 1.0 - abs(a + 0.5) / 0.1), 0.0])

    def rollout(self, theta: object) -> Rollout:
        self.visited = getattr(self, "visited", [])
        self.visited.append(tuple(np.asarray(theta, dtype=float).tolist()))
        return super().rollout(theta)


def test_an_unsolved_coarse_pass_escalates_to_the_finer_grid_without_repeating_rollouts() -> None:
    task = _Analytic()
    inst = _NarrowBasinInstance(task, 0, np.array([1.0, 0.0]))
    result = brute_force(inst, tol=1e-3)
    assert result.solved
    assert result.theta[0] == pytest.approx(-0.5, abs=0.05)
    assert result.n_rollouts == len(inst.visited) == len(set(inst.visited))
    assert result.n_rollouts > 27  # the coarse pass alone did not solve it


# --- solutions away from the bounds first ---------------------------------------------------


class _BoxTask(_Analytic):
    """Parameters in [0, 1] x [0, 2] x [0, 4]; outcomes are maps of the normalised x."""

    space = PolicySpace(
        names=("a", "b", "c"),
        units=("m", "m", "m"),
        low=np.zeros(3),
        high=np.array([1.0, 2.0, 4.0]),
    )
    theta_0 = np.array([0.5, 1.0, 2.0])


class _CurveInstance(_AnalyticInstance):
    """Solved on the curve x1 = 1 - x0, x2 = x0^2 (normalised), which runs from the box's
    corner (0, 1, 0), where the whole-box grid finds it, to the corner (1, 0, 1)."""

    def rollout(self, theta: object) -> Rollout:
        self.visited = getattr(self, "visited", [])
        self.visited.append(tuple(np.asarray(theta, dtype=float).tolist()))
        return super().rollout(theta)

    @staticmethod
    def outcome(theta: np.ndarray) -> np.ndarray:
        x = theta / np.array([1.0, 2.0, 4.0])
        return np.array([x[0] + x[1] - 1.0, x[2] - x[0] ** 2])


class _FaceInstance(_AnalyticInstance):
    """Solved only on the face x0 = 1 (the upper bound of a)."""

    @staticmethod
    def outcome(theta: np.ndarray) -> np.ndarray:
        x = theta / np.array([1.0, 2.0, 4.0])
        return np.array([x[0] - 1.0, x[1] + x[2] - 1.0])


def test_a_solution_away_from_the_bounds_is_preferred() -> None:
    task = _BoxTask()
    whole_box = brute_force(_CurveInstance(task, 0, np.zeros(2)), tol=1e-3, margin=0.0)
    assert whole_box.solved and on_bound(whole_box.theta, task.space)  # the corner (0, 1, 0)
    inst = _CurveInstance(task, 0, np.zeros(2))
    result = brute_force(inst, tol=1e-3)
    assert result.solved and result.cost < 1e-3
    assert not on_bound(result.theta, task.space)
    assert margin(result.theta, task.space) >= 0.05 - 1e-12
    np.testing.assert_allclose(inst.outcome(result.theta), 0.0, atol=1e-3)
    assert len(inst.visited) == len(set(inst.visited)) == result.n_rollouts  # no repeats
    again = brute_force(_CurveInstance(task, 0, np.zeros(2)), tol=1e-3)
    np.testing.assert_array_equal(again.theta, result.theta)  # deterministic
    assert again.n_rollouts == result.n_rollouts


def test_a_goal_reached_only_on_a_bound_is_still_solved_at_a_bounded_extra_cost() -> None:
    task = _BoxTask()
    settings = {"tol": 1e-3, "grid_points": 3, "refine": 3, "max_rollouts_per_start": 60}
    before = brute_force(_FaceInstance(task, 0, np.zeros(2)), margin=0.0, **settings)
    result = brute_force(_FaceInstance(task, 0, np.zeros(2)), **settings)
    assert result.solved and result.theta[0] == pytest.approx(1.0)
    # the inner pass costs at most its grids and its refinements
    inner_pass = 3**3 + 5**3 + 2 * 3 * 60
    assert before.n_rollouts < result.n_rollouts <= before.n_rollouts + inner_pass


@pytest.mark.parametrize("value", [-0.01, 0.5, 0.7])
def test_a_margin_outside_zero_to_one_half_is_refused(value: float) -> None:
    with pytest.raises(ValueError, match="margin"):
        brute_force(_Analytic().sample(0), margin=value)


def test_on_bound_and_margin_are_fractions_of_each_range() -> None:
    space = _BoxTask.space
    assert on_bound(np.array([0.5, 1.0, 4.0 - 0.003]), space)  # within 0.1 % of 4
    assert not on_bound(np.array([0.5, 1.0, 4.0 - 0.005]), space)
    assert margin(np.array([0.5, 0.2, 2.0]), space) == pytest.approx(0.1)
