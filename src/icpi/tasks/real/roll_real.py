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

from functools import partial

import numpy as np

from icpi.tasks.base import check_seed
from icpi.tasks.real.executor import Executor, StateSpec, VideoReader
from icpi.tasks.real.task import RealInstance, RealTask
from icpi.tasks.real.tracker import BallTracker, track_video
from icpi.tasks.roll import (
    GOAL_HIGH,
    GOAL_LOW,
    IMAGE_SIZE,
    RollGoalTask,
    check_pixel_goal,
    describe,
)
from icpi.tasks.trajectory import POLICY_SPACE, THETA_0

VERSION = "roll-real-1: executor protocol 1 (JSON theta in; tracked pixels or a video out)"


class RollRealTask(RealTask):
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

    ## Template
    One instance of `icpi.tasks.real.task.RealTask`: its states are `StateSpec.pixels` of
    `image_size` (named u, v: tau is ``goal_u``, ``goal_v``), its video reader the twin
    camera's ball tracker.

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
    state_names = ("u", "v")
    version = VERSION
    cost_unit = "px"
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
        self.tracker: BallTracker | None = None

    @property
    def error_bound(self) -> float:
        """Pixels: no error can exceed the image."""
        return float(max(self.image_size))

    @property
    def state_spec(self) -> StateSpec:
        """A pixel (u, v) inside the camera's `image_size` image."""
        return StateSpec.pixels(self.image_size, self.state_names)

    @property
    def state_bounds(self) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """The image, pixels (see `StateSpec.pixels`)."""
        return self.state_spec.bounds

    def attach(
        self, spec: str, *, timeout_s: float | None = None, tracker: BallTracker | None = None
    ) -> Executor:
        """Attach the executor named by `spec` ("manual" or a command line). Videos are
        tracked with `tracker`, by default the simulated twin's (its camera's ball size,
        threshold and playing-surface region; a camera set up like it needs no other)."""
        self.tracker = tracker
        return super().attach(spec, timeout_s=timeout_s)

    def video_reader(self) -> VideoReader:
        """The ball tracked in every frame (`icpi.tasks.real.tracker.track_video`), with the
        tracker given to `attach`, else the simulated twin's."""
        if self.tracker is None:
            self.tracker = RollGoalTask().simulation().tracker
        return partial(track_video, tracker=self.tracker)

    @property
    def start_pixel(self) -> np.ndarray:
        """The ball's start pixel for the In-Weights text: given, else the simulated twin's."""
        if self._start_pixel is None:
            self._start_pixel = RollGoalTask().start_pixel
        return self._start_pixel

    def describe(self, goal: np.ndarray) -> str:
        goal = check_pixel_goal(goal, self.image_size)
        return describe(self.start_pixel, goal, *self.image_size)

    def check_goal(self, goal: object) -> np.ndarray:
        """A goal pixel (u, v) inside the image."""
        return check_pixel_goal(goal, self.image_size)

    def sample(self, seed: int) -> RealInstance:
        seed = check_seed(seed)
        if self.fixed_goal is not None:
            return self.instance(self.fixed_goal, seed=seed)
        rng = np.random.default_rng(seed)
        return self.instance(rng.uniform(GOAL_LOW, GOAL_HIGH), seed=seed)


#: the tasks of this module, registered by `icpi.tasks.registry` (names and tags: class attributes)
TASKS = (RollRealTask,)
