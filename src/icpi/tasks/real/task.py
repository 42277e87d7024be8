"""A task whose rollouts run on hardware: `RealTask`, the template of every real system.

A real task declares what any task declares (name, policy space, theta_0, error bound,
goals) and what its state is: `Task.state_dim` coordinates in `Task.cost_unit`, named by
`Task.state_labels` (figures) and `RealTask.state_names` (short names: messages, the manual
prompt, the instance's tau), inside `RealTask.state_bounds` (a camera's image for pixels, a
workspace for metres; None: any finite state). Together they are the task's
`RealTask.state_spec`, which its executor checks every answer against. Each rollout is one
execution by the executor attached to the task (``--executor``; the protocol:
`icpi.tasks.real.executor`): icpi sends theta (clipped to the bounds) and the goal, the
executor answers with the states it observed, final one last (or, for a task with a
`RealTask.video_reader`, a video icpi reads them from), and the task scores them
(`RealTask.score`: by default e = s_T - tau_g and cost = ||e||, the paper's final-state
error, Sec. 4.2; a hindsight guide's goal is its own outcome, so its error is zero).

`roll-gc-real` (`icpi.tasks.real.roll_real`: the ball's pixel in a camera, videos tracked by
icpi) is one such task; examples/throw's ``throw-gc-real`` (a landing distance in metres, with
a simulated executor beside it) is the template for a lab's own robot
(docs/real-systems.md).

A real system is not deterministic (`deterministic = False`): a resumed run takes its
recorded outcomes as they are and never executes them again, every executor call is
journalled (intent, then outcome: `icpi.experiments.executions`, `icpi.data.hindsight`), and
its episodes run one at a time in the process that holds the executor.
"""

from __future__ import annotations

import time

import numpy as np

from icpi.tasks.base import Rollout, Task, TaskError, TaskInstance, check_goal, check_seed
from icpi.tasks.real.executor import (
    NOT_STARTED,
    Executor,
    ExecutorError,
    StateSpec,
    VideoReader,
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
                "COMMAND (see `icpi.tasks.real.executor`) or --executor manual",
                NOT_STARTED,
            )
        space = self.task.space
        request = request_for(self.task.name, space.names, space.units, clipped, self.goal)
        started = time.perf_counter()
        execution = executor.execute(request)
        info = {"wall_time_s": time.perf_counter() - started, **execution.info}
        # any Executor's states are the task's (a command's are checked as they are parsed)
        states = self.task.state_spec.check(
            np.asarray(execution.states, dtype=float).tolist(), f"executor {executor.spec!r}"
        )
        times = execution.times
        if times is None:
            # the executor did not time its states: their order is all there is
            times = np.arange(len(states), dtype=float)
            info["times"] = "state index: the executor gave no times"
        goal = states[-1].copy() if self.goal is None else self.goal.copy()
        error, cost = self.task.score(states, goal)
        return Rollout(theta=clipped, requested_theta=requested, clipped=was_clipped,
                       states=states, times=np.asarray(times, dtype=float), goal=goal,
                       error=error, cost=cost, info={"tau": dict(self.tau), **info})  # fmt: skip

    def __repr__(self) -> str:
        return f"{type(self).__name__}(task={self.task.name!r}, seed={self.seed}, goal={self.tau})"


class RealTask(Task):
    """The template of a task on hardware (see the module docstring).

    A subclass declares the task interface's required members but `sample` (name,
    goal_conditioned, space, theta_0, error_bound) and its states (`state_dim`, `cost_unit`,
    `state_labels`, `state_names`, `state_bounds`), with `goal_region`, `version`, `tags`
    and `describe` as any task; `attach`, `instance`, `sample` (a goal uniform in
    `goal_region`), the requests and the scoring come from here. Override `score` for
    another cost than the final state's distance, `video_reader` for an executor that may
    answer with a video, `check_goal` for goals that need more than the state box.
    """

    deterministic = False
    tags = ("real",)
    dataset_builder = "hindsight"
    #: short names of the state coordinates (messages, the manual prompt, tau's "goal_NAME");
    #: None: x / x, y / x, y, z (s0, s1, ... beyond three)
    state_names: tuple[str, ...] | None = None
    #: the box every state lies in, (lowest corner, highest corner) in `cost_unit`; a state
    #: (or a goal) outside it is refused by name. None: any finite state
    state_bounds: tuple[tuple[float, ...], tuple[float, ...]] | None = None

    #: the executor attached by `attach` (None until then)
    executor: Executor | None = None

    @property
    def state_spec(self) -> StateSpec:
        """What a state is, as the executor checks every answer."""
        dim = int(self.state_dim)
        names = self.state_names or StateSpec.of(dim).names
        return StateSpec(dim, str(self.cost_unit), tuple(names), self.state_bounds,
                         f"the states of task {self.name!r}")  # fmt: skip

    def attach(self, spec: str, *, timeout_s: float | None = None) -> Executor:
        """Attach the executor named by `spec` ("manual" or a command line) for this task's
        states; returns it."""
        kwargs = {} if timeout_s is None else {"timeout_s": timeout_s}
        self.executor = make_executor(spec, state=self.state_spec, video=self.video_reader(),
                                      **kwargs)  # fmt: skip
        return self.executor

    def video_reader(self) -> VideoReader | None:
        """What reads an executor's ``{"video": PATH}`` answer into states (`roll-gc-real`: its
        ball tracker), or None: this task takes states only (the default; a video answer is
        then refused by name)."""
        return None

    def score(self, states: np.ndarray, goal: np.ndarray) -> tuple[np.ndarray, float]:
        """The error and cost of observed `states` (final last) towards `goal`: e = s_T - tau_g
        and cost = ||e|| (paper Sec. 4.2), in `cost_unit`."""
        error = np.asarray(states[-1], dtype=float) - np.asarray(goal, dtype=float)
        return error, float(np.linalg.norm(error))

    def check_goal(self, goal: object) -> np.ndarray:
        """A goal: `state_dim` finite coordinates inside `state_bounds`; TaskError naming it
        otherwise."""
        point = check_goal(goal, dim=int(self.state_dim))
        why = self.state_spec.outside(point)
        if why is not None:
            raise TaskError(f"goal {point.tolist()} {why}")
        return point

    def goal_tau(self, goal: np.ndarray | None) -> dict[str, float]:
        """An instance's tau: its goal ("goal" for a 1-D state, else "goal_NAME" per
        coordinate); empty for a hindsight guide."""
        if goal is None:
            return {}
        if goal.size == 1:
            return {"goal": float(goal[0])}
        names = self.state_spec.names
        return {f"goal_{n}": float(v) for n, v in zip(names, goal, strict=True)}

    def sample(self, seed: int) -> RealInstance:
        """Instance `seed`: a goal uniform in `goal_region` (drawn from `seed`)."""
        seed = check_seed(seed)
        if self.goal_region is None:
            raise TaskError(
                f"task {self.name!r} declares no goal_region to sample goals from: declare one, "
                "or give the goal (icpi improve --goal)"
            )
        rng = np.random.default_rng(seed)
        low, high = (np.asarray(c, dtype=float) for c in self.goal_region)
        return self.instance(rng.uniform(low, high), seed=seed)

    def instance(self, goal: np.ndarray | None, *, seed: int = 0) -> RealInstance:
        """An instance with an explicit goal, or None (a hindsight guide: the request's goal is
        null and the rollout's goal is its own outcome)."""
        checked = None if goal is None else self.check_goal(goal)
        return RealInstance(self, check_seed(seed), checked)
