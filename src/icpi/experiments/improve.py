"""One live policy-improvement episode (`icpi improve`): a real (or simulated) system, one goal.

    icpi improve --task roll-gc-real --executor "python my_robot.py" --goal 320,160 \
        --method lin-knn-20 --iterations 10 --dataset collected.npz --out runs/live

The episode is an ordinary benchmark episode (`icpi.experiments.run_benchmark` with one task,
one method, one instance), so it writes the usual run folder (config.json, results.jsonl as
each iteration happens; `icpi report DIR` works) and resumes after a crash or an interruption
by running the same command again: a deterministic (simulated) task replays its records, a
real one (``Task.deterministic = False``) takes them as they are and never executes them
again. The goal is fixed for every instance by `FixedGoalTask`; `LiveEpisode` prints each
iteration (theta, state, cost, best so far) as it happens.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import IO, Any

import numpy as np

from icpi.experiments.plans import RunnerError, TaskPlan
from icpi.tasks.base import Task, TaskInstance


class FixedGoalTask(Task):
    """`task` with every instance's goal fixed to `goal` (task units): `sample(seed)` is
    ``task.instance(goal, seed=seed)``. Every other member of the task interface is the wrapped
    task's; what the wrapped task has beyond it (``image_size``, ``simulation``, ...) is reached
    through `inner`."""

    def __init__(self, task: Task, goal: np.ndarray) -> None:
        if not task.goal_conditioned:
            raise RunnerError(
                f"task {task.name!r} has a fixed goal of its own; --goal is for "
                "goal-conditioned tasks"
            )
        if not task.implements("instance"):
            raise RunnerError(
                f"task {task.name!r} does not implement instance(goal, seed), which --goal "
                "needs (an instance for the goal given); `icpi tasks --check` lists what a "
                "task lacks"
            )
        self.inner = task
        self.goal = np.asarray(task.instance(goal, seed=0).goal, dtype=float)

    # the declared interface, forwarded (Task declares every one of these)
    name = property(lambda self: self.inner.name)
    goal_conditioned = property(lambda self: self.inner.goal_conditioned)
    space = property(lambda self: self.inner.space)
    theta_0 = property(lambda self: self.inner.theta_0)
    error_bound = property(lambda self: self.inner.error_bound)
    state_dim = property(lambda self: self.inner.state_dim)
    version = property(lambda self: self.inner.version)
    cost_unit = property(lambda self: self.inner.cost_unit)
    deterministic = property(lambda self: self.inner.deterministic)
    outcome_tolerance = property(lambda self: self.inner.outcome_tolerance)
    camera = property(lambda self: self.inner.camera)
    fit_camera = property(lambda self: self.inner.fit_camera)
    state_labels = property(lambda self: self.inner.state_labels)
    dataset_builder = property(lambda self: self.inner.dataset_builder)
    goal_region = property(lambda self: self.inner.goal_region)
    hindsight_in_goal_region = property(lambda self: self.inner.hindsight_in_goal_region)
    tags = property(lambda self: self.inner.tags)

    def sample(self, seed: int) -> TaskInstance:
        return self.inner.instance(self.goal, seed=seed)

    def instance(self, goal: np.ndarray | None, *, seed: int = 0) -> TaskInstance:
        return self.inner.instance(goal, seed=seed)

    def describe(self, goal: np.ndarray) -> str:
        return self.inner.describe(goal)

    def attach(self, spec: str, *, timeout_s: float | None = None) -> Any:
        return self.inner.attach(spec, timeout_s=timeout_s)

    def implements(self, member: str) -> bool:
        return self.inner.implements(member)


def parse_goal(text: str) -> np.ndarray:
    """ "U,V" (or "U V") -> array([U, V]); RunnerError naming the text otherwise."""
    parts = text.replace(",", " ").split()
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = []
    if len(values) < 1 or not np.all(np.isfinite(values)):
        raise RunnerError(f"--goal {text!r} is not a list of numbers such as 320,160")
    return np.array(values)


def improve_plan(
    task_name: str,
    method: str,
    *,
    goal: str | np.ndarray | None = None,
    model: str | None = None,
    dataset_file: str | Path | None = None,
    executor: str | None = None,
    executor_timeout: float | None = None,
) -> TaskPlan:
    """The plan of one live episode: `method` on task `task_name` (built through
    `build_plans`: its dataset is the given file, else the task's shipped one; the model
    `model`, default the embedded one), with the executor `executor` attached if the task is a
    real system and every goal fixed to `goal` (task units, or its ``--goal`` text) if given.
    The executor's refusals (`attach_executors`) come before anything is built."""
    import icpi.tasks
    from icpi.experiments.plans import build_plans
    from icpi.experiments.settings import attach_executors

    attach_executors([icpi.tasks.make(task_name)], executor, executor_timeout)
    goal = parse_goal(goal) if isinstance(goal, str) else goal
    (plan,) = build_plans(
        [task_name],
        [method],
        models=[model if model is not None else "embedded"],
        dataset_files=[dataset_file] if dataset_file is not None else [],
    )
    if executor is not None:
        plan.task.attach(executor, timeout_s=executor_timeout)
    if goal is not None:
        # the methods keep the wrapped task (the same space, bounds and description)
        plan.task = FixedGoalTask(plan.task, goal)
    return plan


class LiveEpisode:
    """Prints each iteration of a live episode as it is recorded (the progress protocol of
    `run_benchmark`: start, update, and use as a context manager)."""

    def __init__(self, task: Task, stream: IO[str] | None = None) -> None:
        self.task = task
        self.stream = stream
        self.unit = task.cost_unit

    def _say(self, text: str) -> None:
        import sys

        stream = self.stream if self.stream is not None else sys.stdout
        stream.write(text + "\n")
        stream.flush()

    def start(
        self,
        plans: Sequence[TaskPlan],
        instances: Sequence[int],
        iterations: int,
        existing: Mapping[tuple, Sequence[Mapping[str, Any]]],
    ) -> None:
        done = [r for records in existing.values() for r in records]
        if done:
            self._say(f"resuming: {len(done)} iteration(s) recorded, taken as they are")
            for record in done:
                self.update(record)

    def update(self, record: Mapping[str, Any]) -> None:
        space = self.task.space
        theta = record.get("theta")
        if theta is None:
            theta = record.get("requested_theta")
        theta = [] if theta is None else np.asarray(theta, dtype=float).reshape(-1)
        policy = ", ".join(f"{float(v):.4f} {u}" for v, u in zip(theta, space.units, strict=False))
        line = f"iteration {int(record['iteration']):>2}: theta ({policy})"
        if record.get("failed"):
            self._say(f"{line}: failed: {record.get('failure')}")
            return
        state = np.asarray(record["goal"], dtype=float) + np.asarray(record["error"], dtype=float)
        states = ", ".join(f"{v:.2f}" for v in state)
        self._say(
            f"{line}  state ({states}) {self.unit}  cost {float(record['cost']):.3f} {self.unit}"
            f"  best {float(record['best_cost']):.3f} {self.unit} (iteration "
            f"{record['best_iteration']})"
        )

    def stop(self) -> None:
        pass

    def __enter__(self) -> LiveEpisode:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()
