"""Held-out means held out: no benchmark instance is a task its dataset was built from, for
every task, and a plan that would hold out a training task is refused in one line naming both
seeds."""

from __future__ import annotations

import numpy as np
import pytest
from experiment_fakes import FakeInstance, FakeTask, HalfwayMethod, fake_dataset

import icpi.tasks
from icpi.data import dataset as data
from icpi.experiments import RunnerError, TaskPlan, run_benchmark
from icpi.experiments.plans import held_out_conflicts, training_tasks
from icpi.tasks.base import TRAINING_SEED_START, same_task

#: the default build's training instances (`icpi dataset build`: 30 from TRAINING_SEED_START)
DEFAULT_TRAINING = 30


def training_set(task):
    """The dataset a benchmark of `task` uses: the shipped one, else the seeds a default build
    would train on (a stand-in dataset of those instances' goals)."""
    path = data.shipped_path(task.name)
    if path.is_file():
        return data.load_for(task.name, str(task.version), path)
    seeds = range(TRAINING_SEED_START, TRAINING_SEED_START + DEFAULT_TRAINING)
    goals = np.array([task.sample(s).goal for s in seeds])
    n, d = len(goals), task.space.dim
    return data.ImprovementDataset(
        task=task.name,
        task_version=str(task.version),
        theta=np.zeros((n, d)),
        error=np.zeros((n, 2)),
        delta=np.zeros((n, d)),
        theta_star=np.zeros((n, d)),
        cost=np.zeros(n),
        goal=goals,
        instance_seed=np.array(list(seeds)),
        states=[np.zeros((1, 2))] * n,
    )


@pytest.mark.parametrize("name", icpi.tasks.names())
def test_no_held_out_instance_of_seeds_0_to_999_is_a_training_task(name):
    task = icpi.tasks.make(name)
    dataset = training_set(task)
    assert len(training_tasks(task, dataset)) >= len(dataset.training_seeds)
    assert held_out_conflicts(task, dataset, range(1000)) == []


class Periodic(FakeInstance):
    """Seeds s and s + 100 are the same task (a task drawn from a small set, as rope-swing-gc's
    goals are)."""

    def __init__(self, task, seed):
        super().__init__(task, seed % 100)
        self.seed = seed


class PeriodicTask(FakeTask):
    name = "periodic"

    def sample(self, seed):
        return Periodic(self, seed)


def test_a_held_out_instance_that_is_a_training_task_is_refused_naming_both_seeds(tmp_path):
    task = PeriodicTask()
    dataset = fake_dataset(task, seeds=(104, 150))
    plan = [TaskPlan(task=task, methods={"halfway": HalfwayMethod()}, dataset=dataset)]
    with pytest.raises(RunnerError) as caught:
        run_benchmark(plan, instances=[3, 4, 5, 50], iterations=2, out=tmp_path)
    message = str(caught.value)
    assert "\n" not in message
    assert "held-out instance 4 of task 'periodic' is the same task as training instance 104" in (
        message
    )
    assert "(and 1 more)" in message  # seed 50 is seed 150's task
    assert not (tmp_path / "results.jsonl").exists()
    run_benchmark(plan, instances=[3, 5], iterations=2, out=tmp_path / "ok")


def test_tasks_are_compared_within_a_tolerance_and_by_every_parameter():
    a = {"radius": 0.03, "friction": 0.012, "goal[0]": 0.8, "goal[1]": 0.0}
    assert same_task(a, {**a, "goal[0]": 0.8 + 1e-9})
    assert not same_task(a, {**a, "goal[0]": 0.8 + 1e-4})
    assert not same_task(a, {**a, "friction": 0.0125})
    assert not same_task(a, {k: v for k, v in a.items() if k != "radius"})


def test_a_hindsight_dataset_is_compared_by_the_goals_it_recorded():
    # roll-gc's dataset labels its guides' outcomes as goals: a training instance is the one
    # with the recorded goal, not task.sample(seed)'s
    task = icpi.tasks.make("roll-gc")
    dataset = data.load_for(task.name, str(task.version))
    assert held_out_conflicts(task, dataset, range(20)) == []
    seed = min(dataset.training_seeds)
    dataset.goal[dataset.instance_seed == seed] = task.sample(7).goal
    assert held_out_conflicts(task, dataset, range(20)) == [(7, seed)]


def test_rope_swing_gc_held_out_goals_were_training_goals_before_the_split():
    # at rope-3 both drew from all 121 cells: a dataset of such goals leaks into seeds 0-99
    from icpi.tasks import rope_swing

    task = icpi.tasks.make("rope-swing-gc")
    dataset = training_set(task)
    leaked = np.array(rope_swing.HELD_OUT_GOALS[:5])
    seeds = sorted(dataset.training_seeds)[:5]
    for seed, goal in zip(seeds, leaked, strict=True):
        dataset.goal[dataset.instance_seed == seed] = goal
    held = [s for s in range(1000) if any(np.array_equal(task.sample(s).goal, g) for g in leaked)]
    assert held and [h for h, _ in held_out_conflicts(task, dataset, range(1000))] == held
