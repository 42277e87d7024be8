"""The task interface check: every missing or malformed piece of a task in one report."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "experiments"))
from experiment_fakes import FakeInstance, FakeTask, register_task  # noqa: E402

import icpi.tasks  # noqa: E402
from icpi.tasks import Rollout, check, implements  # noqa: E402


class GoalTask(FakeTask):
    """The fake task with a goal-conditioned instance builder."""

    name = "fake-complete"

    def instance(self, goal, *, seed=0):
        instance = FakeInstance(self, seed)
        instance.goal = np.asarray(goal, dtype=float)
        return instance


@pytest.mark.parametrize("name", ["slide", "slide-gc", "rope-swing", "rope-swing-gc",
                                  "roll-gc", "roll-gc-real"])  # fmt: skip
def test_every_built_in_task_declares_the_interface(name):
    report = check(icpi.tasks.make(name), execute=False)
    assert report.ok, report.lines()


def test_a_complete_task_executes_theta_0_and_reports_ok():
    report = check(GoalTask())
    assert report.ok and report.errors == [] and report.incomplete == []
    assert report.lines()[0].startswith("fake-complete: ok: every required member is declared")
    assert "rollout of theta_0 on instance 0: cost" in report.lines()[0]
    # what is left at its default is listed with what it would enable
    assert any("describe(goal) (the In-Weights baseline" in o for o in report.optional)
    assert any("TaskInstance.record (rendering" in o for o in report.optional)


def test_a_goal_conditioned_task_without_instance_is_incomplete_in_one_line():
    report = check(FakeTask())  # goal-conditioned, no instance(goal, seed)
    assert not report.ok
    (line,) = [x for x in report.lines() if "incomplete" in x]
    assert line.startswith("fake: incomplete: instance(goal, seed) is not implemented")
    assert "hindsight datasets" in line and "icpi improve --goal" in line
    assert not implements(FakeTask, "instance") and implements(GoalTask, "instance")


def test_every_problem_of_a_task_is_named_at_once():
    class Sloppy(GoalTask):
        name = "sloppy"
        theta_0 = np.array([5.0, 0.0])
        error_bound = -1.0
        state_labels = ("only one",)
        goal_region = ((0.0,), (1.0,))
        dataset_builder = "by-hand"
        tags = ("real",)

    report = check(Sloppy(), execute=False)
    (line,) = [x for x in report.lines() if ": error:" in x]
    for needle in (
        "theta_0 [5.0, 0.0] lies outside the policy bounds",
        "error_bound must be a positive finite number, got -1.0",
        "state_labels must be 2 texts",
        "goal_region must be (lowest corner",
        "dataset_builder must be one of brute-force, hindsight, got 'by-hand'",
        "tag 'real' contradicts deterministic = True",
    ):
        assert needle in line, needle  # fmt: skip


def test_a_task_class_without_required_members_names_them():
    class Bare(icpi.tasks.Task):
        name = "bare"
        goal_conditioned = False

    report = check(Bare)
    assert report.errors == [
        "lacks the required member(s) error_bound, sample(seed), space, theta_0 (Task declares "
        "them: name, goal_conditioned, space, theta_0, error_bound, sample(seed))"
    ]


def test_a_rollout_of_the_wrong_shape_is_an_error():
    class Flat(FakeInstance):
        def rollout(self, theta):
            r = super().rollout(theta)
            return Rollout(r.theta, r.requested_theta, r.clipped, r.states[:, :1], r.times[:2],
                           r.goal, r.error, r.cost)  # fmt: skip

    class FlatTask(GoalTask):
        name = "flat"

        def sample(self, seed):
            return Flat(self, seed)

    report = check(FlatTask())
    text = " ".join(report.errors)
    assert "rollout states have shape (5, 1), expected (T >= 1, 2)" in text
    assert "rollout times must be 5 seconds" in text


def test_a_task_that_raises_is_reported_not_raised():
    class Exploding(GoalTask):
        name = "exploding"

        def sample(self, seed):
            raise KeyError("calibration file")

    assert check(Exploding()).errors == ["sample(0) raised KeyError: 'calibration file'"]


runner = CliRunner()


def test_icpi_tasks_check_prints_one_line_per_finding_and_fails_when_incomplete(monkeypatch):
    from icpi.cli import app

    register_task(monkeypatch, "fake", FakeTask)
    register_task(monkeypatch, "fake-complete", GoalTask)
    result = runner.invoke(app, ["tasks", "--check", "fake"])
    assert result.exit_code == 1
    lines = result.output.strip().splitlines()
    assert lines[0].startswith("fake: incomplete: instance(goal, seed) is not implemented")
    assert lines[1].startswith("fake: optional, not declared:")
    result = runner.invoke(app, ["tasks", "--check", "fake-complete"])
    assert result.exit_code == 0, result.output
    assert result.output.startswith("fake-complete: ok")
