"""The hindsight builder (paper Sec. 4.4): labels, determinism, the journal and its resume."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import icpi.tasks
from icpi.data.dataset import load
from icpi.data.hindsight import (
    BUILDER,
    HindsightSettings,
    JournalError,
    build_hindsight,
)
from icpi.errors import InputError
from icpi.tasks.base import PolicySpace, Rollout, SimulationError, Task, TaskInstance


class LinearInstance(TaskInstance):
    def __init__(self, task: LinearTask, goal) -> None:
        self.task, self.seed = task, 0
        self.goal = None if goal is None else np.asarray(goal, float)
        self.tau = {}

    def rollout(self, theta) -> Rollout:
        requested, clipped, was = self.task.space.check(theta)
        self.task.calls += 1
        if self.task.fail_next:
            self.task.fail_next -= 1
            raise SimulationError("the simulation went unstable")
        final = np.array([clipped[0] + 2 * clipped[1], clipped[2] - clipped[0]])
        states = np.vstack([np.zeros(2), final])
        goal = final if self.goal is None else self.goal
        return Rollout(
            clipped,
            requested,
            was,
            states,
            np.array([0.0, 1.0]),
            goal,
            final - goal,
            float(np.linalg.norm(final - goal)),
        )


class LinearTask(Task):
    """A goal-conditioned task whose outcome is a linear map of theta (fast, exact)."""

    name = "linear-gc"
    goal_conditioned = True
    space = PolicySpace(("a", "b", "c"), ("m", "m", "s"), np.zeros(3), np.ones(3))
    theta_0 = np.full(3, 0.5)
    error_bound = 10.0

    def __init__(self) -> None:
        self.calls = 0
        self.fail_next = 0

    def sample(self, seed: int) -> LinearInstance:
        return LinearInstance(self, [1.0, 0.0])

    def instance(self, goal, *, seed: int = 0) -> LinearInstance:
        return LinearInstance(self, goal)


SETTINGS = HindsightSettings(guides=3, alternatives=4, seed=5)


def test_examples_are_alternatives_labelled_towards_their_guide() -> None:
    task = LinearTask()
    data = build_hindsight(task, SETTINGS)
    assert len(data) == 12 and task.calls == 15  # 3 guides + 12 alternatives, no search
    for i in range(len(data)):
        # the goal is the guide's outcome, so theta_star (= theta_g) reaches it exactly
        star = data.theta_star[i]
        np.testing.assert_allclose(data.goal[i], [star[0] + 2 * star[1], star[2] - star[0]])
        np.testing.assert_allclose(data.delta[i], data.theta_star[i] - data.theta[i])
        final = data.states[i][-1]
        np.testing.assert_allclose(data.error[i], final - data.goal[i])
        assert data.cost[i] == pytest.approx(np.linalg.norm(data.error[i]))
    assert np.array_equal(np.unique(data.instance_seed), [1_000_000, 1_000_001, 1_000_002])
    assert len(np.unique(data.theta_star, axis=0)) == 3
    assert data.meta["builder"] == BUILDER
    assert data.meta["settings"] == SETTINGS.as_json()
    again = build_hindsight(LinearTask(), SETTINGS)
    assert np.array_equal(again.theta, data.theta) and np.array_equal(again.error, data.error)


def test_failed_rollouts_are_redrawn_and_counted() -> None:
    task = LinearTask()
    task.fail_next = 2
    data = build_hindsight(task, SETTINGS)
    assert len(data) == 12
    assert data.meta["stats"]["failed_guide_rollouts"] == 2


class Crash(Exception):
    pass


def test_journal_resumes_without_executing_anything_twice(tmp_path: Path) -> None:
    journal = tmp_path / "collect.jsonl"
    whole = build_hindsight(LinearTask(), SETTINGS)

    task = LinearTask()
    executed: list[tuple] = []

    def crash_after(kind, guide, k, rollout):
        executed.append((kind, guide, k))
        if len(executed) == 7:
            raise Crash

    with pytest.raises(Crash):
        build_hindsight(task, SETTINGS, journal=journal, on_rollout=crash_after)
    kinds = [json.loads(line)["kind"] for line in journal.read_text().splitlines()]
    # the header, and every execution's intent and outcome, written as it happened
    assert kinds[0] == "header" and kinds[1::2] == ["intent"] * 7 and len(kinds) == 1 + 2 * 7
    # a crash while writing leaves a partial last line: it was never recorded
    with open(journal, "a") as fh:
        fh.write('{"kind": "alternative", "gui')
    resumed_task = LinearTask()
    again: list[tuple] = []
    data = build_hindsight(
        resumed_task, SETTINGS, journal=journal, on_rollout=lambda *a: again.append(a[:3])
    )
    assert resumed_task.calls == 15 - 7
    assert not set(again) & set(executed)
    assert np.array_equal(data.theta, whole.theta) and np.array_equal(data.error, whole.error)
    assert data.meta["stats"]["reused_from_journal"] == 7
    assert all(json.loads(line) for line in journal.read_text().splitlines())


def test_an_unfinished_simulated_execution_runs_again_a_real_one_is_refused(
    tmp_path: Path,
) -> None:
    from icpi.data.hindsight import UnfinishedCallError

    journal = tmp_path / "j.jsonl"
    whole = build_hindsight(LinearTask(), SETTINGS, journal=journal)
    lines = journal.read_text().splitlines()
    # a build stopped during its last execution: its intent is there, its outcome is not
    journal.write_text("\n".join(lines[:-1]) + "\n")
    task = LinearTask()  # deterministic: nothing ran on hardware, it is executed again
    assert np.array_equal(build_hindsight(task, SETTINGS, journal=journal).theta, whole.theta)
    assert task.calls == 1
    journal.write_text("\n".join(lines[:-1]) + "\n")
    real = LinearTask()
    real.deterministic = False
    with pytest.raises(UnfinishedCallError, match="alternative 3 .*the robot may have"):
        build_hindsight(real, SETTINGS, journal=journal)
    assert real.calls == 0


def test_journal_of_other_settings_is_refused(tmp_path: Path) -> None:
    journal = tmp_path / "j.jsonl"
    build_hindsight(LinearTask(), SETTINGS, journal=journal)
    other = HindsightSettings(guides=3, alternatives=5, seed=5)
    with pytest.raises(JournalError, match="other settings.*alternatives"):
        build_hindsight(LinearTask(), other, journal=journal)
    journal.write_text("not json\n{}\n")
    with pytest.raises(JournalError, match="line 1, is not JSON"):
        build_hindsight(LinearTask(), SETTINGS, journal=journal)


def test_bad_settings_and_tasks_are_refused() -> None:
    with pytest.raises(InputError, match="guides must be an integer >= 1"):
        HindsightSettings(guides=0)
    with pytest.raises(InputError, match="training seeds"):
        HindsightSettings(first_seed=5)
    with pytest.raises(InputError, match="goal-conditioned"):
        build_hindsight(icpi.tasks.make("slide"), SETTINGS)


def test_builds_a_valid_dataset_file_for_a_simulated_task(tmp_path: Path) -> None:
    task = icpi.tasks.make("slide-gc")
    data = build_hindsight(task, HindsightSettings(guides=2, alternatives=2))
    path = data.save(tmp_path / "slide-gc-hindsight.npz")
    loaded = load(path)
    assert loaded.task == "slide-gc" and len(loaded) == 4
    assert loaded.meta["builder"] == BUILDER
    # the alternatives' errors are the task's own: re-executing one reproduces it
    instance = task.instance(loaded.goal[0], seed=int(loaded.instance_seed[0]))
    np.testing.assert_array_equal(instance.rollout(loaded.theta[0]).error, loaded.error[0])


def test_guides_outside_the_goal_region_are_replaced(tmp_path: Path) -> None:
    region = ((1.5, -0.3), (2.5, 0.3))  # a+2b in [1.5, 2.5], c-a in [-0.3, 0.3]
    settings = HindsightSettings(guides=3, alternatives=2, seed=1, goal_region=region)
    journal = tmp_path / "j.jsonl"
    task = LinearTask()
    data = build_hindsight(task, settings, journal=journal)
    assert np.all(data.goal >= region[0]) and np.all(data.goal <= region[1])
    outside = data.meta["stats"]["guides_outside_goal_region"]
    kinds = [json.loads(line)["kind"] for line in journal.read_text().splitlines()[1:]]
    assert outside > 0 and kinds.count("guide-outside") == outside
    assert task.calls == 3 + outside + 6
    assert data.meta["settings"]["goal_region"] == [list(region[0]), list(region[1])]
    # resuming the journal re-executes nothing, the rejected guides included
    again = LinearTask()
    assert np.array_equal(build_hindsight(again, settings, journal=journal).theta, data.theta)
    assert again.calls == 0
    with pytest.raises(InputError, match="goal_region"):
        HindsightSettings(goal_region=((1.0, 1.0), (0.0, 2.0)))
