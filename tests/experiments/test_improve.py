"""One live episode's pieces: the goal-fixing wrapper forwards the whole task interface, and
the goal text is parsed strictly."""

from __future__ import annotations

import numpy as np
import pytest

import icpi.tasks
from icpi.experiments import FixedGoalTask, RunnerError, parse_goal
from icpi.tasks import Task


def declared_attributes() -> list[str]:
    """Every data member `Task` declares (required properties and optional attributes)."""
    return [
        name
        for name, value in vars(Task).items()
        if not name.startswith("_") and (isinstance(value, property) or not callable(value))
        and name not in ("theta_min", "theta_max", "param_names", "param_units")
    ]  # fmt: skip


@pytest.mark.parametrize("name", ["roll-gc", "roll-gc-real", "slide-gc"])
def test_a_fixed_goal_task_is_its_task_in_every_declared_member(name):
    inner = icpi.tasks.make(name)
    goal = np.array([300.0, 170.0]) if name.startswith("roll") else np.array([0.6, 0.05])
    fixed = FixedGoalTask(inner, goal)
    members = declared_attributes()
    assert {"dataset_builder", "goal_region", "state_labels", "tags", "error_bound"} <= set(members)
    for member in members:
        assert getattr(fixed, member) is getattr(inner, member) or np.array_equal(
            getattr(fixed, member), getattr(inner, member)
        ), member
    assert np.array_equal(fixed.sample(5).goal, goal) and fixed.sample(5).seed == 5


def test_a_fixed_goal_needs_a_goal_conditioned_task():
    with pytest.raises(RunnerError, match="'slide' has a fixed goal of its own"):
        FixedGoalTask(icpi.tasks.make("slide"), np.zeros(2))


def test_goal_text_is_numbers_or_refused_by_value():
    assert parse_goal("320,160").tolist() == [320.0, 160.0]
    assert parse_goal("320 160").tolist() == [320.0, 160.0]
    for bad in ("", "u,v", "1,nan"):
        with pytest.raises(RunnerError, match="--goal"):
            parse_goal(bad)
