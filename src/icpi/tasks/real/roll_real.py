"""The `roll-gc-real` task (paper Sec. 3.1.5): `roll-gc` on the user's own robot and camera.

The paper's real task: a robot with a block end-effector strikes a cue ball on a billiards
table; a top-down camera tracks the ball; the state is its pixel location. icpi cannot run the
authors' robot, so this task hands every rollout to an *executor* that the user names
(`icpi.tasks.real.executor`: a command that runs their robot and camera, or ``manual``: the
operator executes theta and types the ball's final pixel). Everything else is `roll-gc`'s:
the policy space and bounds (`slide-gc`'s), the cost and error in pixels, the tracker (for an
executor that returns a video), the In-Weights description, the goal region.

A real system is not deterministic (`deterministic = False`): resuming a run takes the
recorded outcomes as they are and never executes them again on the hardware.
"""

from __future__ import annotations

import time

import numpy as np

from icpi.tasks.base import Rollout, Task, TaskInstance, check_seed
from icpi.tasks.real.executor import (
    NOT_STARTED,
    Executor,
    ExecutorError,
    make_executor,
    request_for,
)
from icpi.tasks.real.tracker import BallTracker
from icpi.tasks.roll import (
    GOAL_HIGH,
    GOAL_LOW,
    IMAGE_SIZE,
    RollGoalTask,
    check_pixel_goal,
    describe,
    finish_rollout,
)
from icpi.tasks.trajectory import POLICY_SPACE, THETA_0

VERSION = "roll-real-1: executor protocol 1 (JSON theta in; tracked pixels or a video out)"


class RollRealInstance(TaskInstance):
    """One goal of `roll-gc-real`: each rollout is one execution by the task's executor."""

    def __init__(self, task: RollRealTask, seed: int, goal: np.ndarray | None) -> None:
        self.task = task
        self.seed = seed
        self.goal = None if goal is None else np.asarray(goal, dtype=float)
        self.tau = {} if goal is None else {"goal_u": float(goal[0]), "goal_v": float(goal[1])}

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
        times = execution.times
        if times is None:
            # the executor did not time its states: their order is all there is
            times = np.arange(len(execution.states), dtype=float)
            info["times"] = "state index: the executor gave no times"
        return finish_rollout(self, requested, clipped, was_clipped, execution.states, times, info)

    def __repr__(self) -> str:
        return f"RollRealInstance(seed={self.seed}, goal={self.tau})"


class RollRealTask(Task):
    """`roll-gc-real` (paper Sec. 3.1.5): strike a real cue ball to a goal pixel.

    ## Description
    The user's robot strikes a cue ball on a billiards table; a top-down camera tracks it. Each
    rollout is executed by the attached executor (`attach`, or ``--executor`` on the command
    line), see `icpi.tasks.real.executor` for the protocol.

    ## Policy space
    `roll-gc`'s (`slide-gc`'s): theta = (approach angle rad, distance m, duration s) in
    [-0.464, 0.464] x [0.112, 0.35] x [0.5, 5.0], clipped and recorded if outside; the request
    sent to the executor holds the executed (clipped) theta.

    ## State, error and cost
    s_t = the ball's tracked pixel (u, v), the final (rest) one last, as the executor returns
    them (or as icpi tracks them in its video); times are the video's frame times or the
    executor's "times" (seconds), else the states' indices (0, 1, ...; `info["times"]` says
    so). e = s_T - tau_g, cost = ||e|| (pixels);
    `image_size` (default `roll-gc`'s 640 x 360) bounds every pixel: an executor pixel outside
    it is an error.

    ## Goals
    `sample(seed)`: uniform in `roll-gc`'s goal rectangle (pixels of its camera; a different
    camera should give explicit goals); ``goal=`` fixes every instance's goal (`icpi improve
    --goal U,V`); `instance(None)` has no goal (a hindsight guide: the request's goal is null
    and the rollout's goal is its own outcome).

    ## Determinism
    `deterministic = False`: runs resume from their records without re-executing them.

    ## Version history
    - roll-real-1: executor protocol 1 (`icpi.tasks.real.executor`).
    """

    name = "roll-gc-real"
    goal_conditioned = True
    tags = ("real", "goal-conditioned", "paper")
    space = POLICY_SPACE
    theta_0 = THETA_0
    state_dim = 2
    state_labels = ("u (image right)", "v (image down)")
    version = VERSION
    cost_unit = "px"
    deterministic = False
    dataset_builder = "hindsight"
    goal_region = RollGoalTask.goal_region

    def __init__(
        self,
        executor: Executor | None = None,
        *,
        goal: np.ndarray | None = None,
        image_size: tuple[int, int] = IMAGE_SIZE,
        start_pixel: np.ndarray | None = None,
    ) -> None:
        self.image_size = (int(image_size[0]), int(image_size[1]))
        self.fixed_goal = None if goal is None else check_pixel_goal(goal, self.image_size)
        self._start_pixel = None if start_pixel is None else np.asarray(start_pixel, float)
        self.executor = executor

    @property
    def error_bound(self) -> float:
        """Pixels: no error can exceed the image."""
        return float(max(self.image_size))

    def attach(
        self, spec: str, *, timeout_s: float | None = None, tracker: BallTracker | None = None
    ) -> Executor:
        """Attach the executor named by `spec` ("manual" or a command line). Videos are
        tracked with `tracker`, by default the simulated twin's (its camera's ball size,
        threshold and playing-surface region; a camera set up like it needs no other)."""
        kwargs = {} if timeout_s is None else {"timeout_s": timeout_s}
        if tracker is None:
            tracker = RollGoalTask().simulation().tracker
        self.executor = make_executor(spec, image_size=self.image_size, tracker=tracker, **kwargs)
        return self.executor

    @property
    def start_pixel(self) -> np.ndarray:
        """The ball's start pixel for the In-Weights text: given, else the simulated twin's."""
        if self._start_pixel is None:
            self._start_pixel = RollGoalTask().start_pixel
        return self._start_pixel

    def describe(self, goal: np.ndarray) -> str:
        goal = check_pixel_goal(goal, self.image_size)
        return describe(self.start_pixel, goal, *self.image_size)

    def sample(self, seed: int) -> RollRealInstance:
        seed = check_seed(seed)
        if self.fixed_goal is not None:
            return self.instance(self.fixed_goal, seed=seed)
        rng = np.random.default_rng(seed)
        return self.instance(rng.uniform(GOAL_LOW, GOAL_HIGH), seed=seed)

    def instance(self, goal: np.ndarray | None, *, seed: int = 0) -> RollRealInstance:
        """An instance with an explicit goal pixel (u, v), or None (a hindsight guide)."""
        checked = None if goal is None else check_pixel_goal(goal, self.image_size)
        return RollRealInstance(self, check_seed(seed), checked)


#: the tasks of this module, registered by `icpi.tasks.registry` (names and tags: class attributes)
TASKS = (RollRealTask,)
