"""A task whose rollouts run on hardware: `RealTask`, the template of every real system.

A real task declares what any task declares (policy space, theta_0, error bound, goals) and,
for its executor, what a state is: `Task.state_dim` coordinates in `Task.cost_unit`, named by
`Task.state_labels`, inside `RealTask.state_bounds` (a camera's image for pixels, a
workspace for metres; None: any finite value). Every rollout is one execution by the executor
attached to it (``--executor``, `icpi.tasks.real.executor`): icpi sends theta (clipped to the
bounds) and the goal, the executor answers with the states s_1..T it observed, final one last
(or, for a task that tracks them itself, a video: `RealTask.read_video`), and the task scores
them (`RealTask.score`: by default e = s_T - tau_g, cost = ||e||, the paper's final-state
error, Sec. 4.2; a hindsight guide's goal is its own outcome). `roll-gc-real` (pixels of a
ball tracked in a camera) is one such task; examples/throw's ``throw-gc-real`` (a landing
distance in metres, with a simulated executor beside it) is the template for a lab's own
robot (docs/real-systems.md).

A real system is not deterministic (`deterministic = False`): a resumed run takes its
recorded outcomes as they are and never executes them again, and its episodes run one at a
time in the process that holds the executor.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from icpi.tasks.base import Rollout, Task, TaskError, TaskInstance, check_goal, check_seed
from icpi.tasks.real.executor import (
    Executor,
    ExecutorError,
    StateSpec,
    VideoStates,
    make_executor,
    request_for,
)


class RealInstance(TaskInstance):
    """One goal of a real task (None: a hindsight guide, whose goal is its own outcome); each
    rollout is one execution by the task's executor."""

    def __init__(self, task: RealTask, seed: int, goal: np.ndarray | None) -> None:
        self.task = task
        self.seed = seed
        self.goal = None if goal is None else np.asarray(goal, dtype=float)
        self.tau = task.goal_tau(self.goal)

    def rollout(self, theta: object) -> Rollout:
        requested, clipped, was_clipped = self.task.space.check(theta)
        executor = self.task.executor
        if executor is None:
            raise ExecutorError(
                f"task {self.task.name!r} executes its rollouts on your robot: give --executor "
                "COMMAND (see `icpi.tasks.real.executor`) or --executor manual"
            )
        space = self.task.space
        request = request_for(self.task.name, space.names, space.units, clipped, self.goal,
                              self.task.state_spec)  # fmt: skip
        started = time.perf_counter()
        execution = executor.execute(request)
        info = {"wall_time_s": time.perf_counter() - started, **execution.info}
        times = execution.times
        if times is None:
            # the executor did not time its states: their order is all there is
            times = np.arange(len(execution.states), dtype=float)
            info["times"] = "state index: the executor gave no times"
        states = np.asarray(execution.states, dtype=float)
        goal = states[-1].copy() if self.goal is None else self.goal
        error, cost = self.task.score(states, goal)
        return Rollout(theta=clipped, requested_theta=requested, clipped=was_clipped,
                       states=states, times=np.asarray(times, dtype=float), goal=goal.copy(),
                       error=error, cost=cost, info=info)  # fmt: skip

    def __repr__(self) -> str:
        return f"{type(self).__name__}(task={self.task.name!r}, seed={self.seed}, goal={self.tau})"


class RealTask(Task):
    """The template of a task on hardware (see the module docstring).

    A subclass declares the task interface's required members (name, goal_conditioned,
    space, theta_0, error_bound, sample) and its states (`state_dim`, `cost_unit`,
    `state_labels`, `state_bounds`); `attach`, `instance`, the requests and the scoring come
    from here. Override `score` for another cost than the final state's distance, and
    `video_reader` for an executor that may answer with a video.
    """

    deterministic = False
    tags = ("real",)
    dataset_builder = "hindsight"
    #: the box every state lies in, (lowest corner, highest corner) in `cost_unit`; a state
    #: outside it (or a goal outside it) is refused by name. None: any finite state
    state_bounds: tuple[tuple[float, ...], tuple[float, ...]] | None = None

    #: the executor attached by `attach` (None until then)
    executor: Executor | None = None

    @property
    def state_spec(self) -> StateSpec:
        """What a state is, as the executor checks it and the request tells it."""
        return StateSpec(dim=int(self.state_dim), unit=str(self.cost_unit),
                         labels=self.state_labels, bounds=self.state_bounds)  # fmt: skip

    def attach(self, spec: str, *, timeout_s: float | None = None) -> Executor:
        """Attach the executor named by `spec` ("manual" or a command line) for this task's
        states; returns it."""
        kwargs = {} if timeout_s is None else {"timeout_s": timeout_s}
        self.executor = make_executor(spec, state=self.state_spec, video=self.video_reader(),
                                      **kwargs)  # fmt: skip
        return self.executor

    def video_reader(self) -> Callable[[Path], VideoStates] | None:
        """What reads an executor's ``{"video": PATH}`` answer into states (a tracker), or
        None: this task takes states only (the default; a video answer is then refused)."""
        return None

    def score(self, states: np.ndarray, goal: np.ndarray) -> tuple[np.ndarray, float]:
        """e = s_T - tau_g and cost = ||e|| (paper Sec. 4.2), in `cost_unit`."""
        error = np.asarray(states[-1], dtype=float) - np.asarray(goal, dtype=float)
        return error, float(np.linalg.norm(error))

    def check_goal(self, goal: object) -> np.ndarray:
        """A goal of `state_dim` finite coordinates inside `state_bounds`."""
        point = check_goal(goal, dim=int(self.state_dim))
        if self.state_bounds is not None:
            low, high = (np.asarray(c, dtype=float) for c in self.state_bounds)
            if np.any(point < low) or np.any(point > high):
                raise TaskError(
                    f"goal {point.tolist()} of task {self.name!r} lies outside its states "
                    f"({low.tolist()} .. {high.tolist()} {self.cost_unit})"
                )
        return point

    def goal_tau(self, goal: np.ndarray | None) -> dict[str, float]:
        """The instance's tau: its goal coordinates ("goal", or "goal_0", "goal_1", ...)."""
        if goal is None:
            return {}
        if goal.size == 1:
            return {"goal": float(goal[0])}
        return {f"goal_{i}": float(v) for i, v in enumerate(goal)}

    def instance(self, goal: np.ndarray | None, *, seed: int = 0) -> RealInstance:
        """An instance with an explicit goal, or None (a hindsight guide: the request's goal is
        null and the rollout's goal is its own outcome)."""
        checked = None if goal is None else self.check_goal(goal)
        return RealInstance(self, check_seed(seed), checked)
