"""`throw-gc-real`: `throw-gc` on your own robot, the template of a real task.

Everything but the execution is the simulated task's (policy space, theta_0, goals, the
In-Weights text); each rollout is executed by the executor you attach (``--executor``): icpi
sends theta and the goal as JSON, your command throws and answers with the ball's distance
from the hand over its flight, the landing point last (`icpi.tasks.real.executor`).
`python -m icpi_throw.executor_sim` is such a command that simulates, for trying it without
a robot.
"""

from __future__ import annotations

import numpy as np

from icpi.tasks.base import check_seed
from icpi.tasks.real import RealTask
from icpi_throw.throw import GOALS, POLICY_SPACE, THETA_0, ThrowTask


class ThrowRealTask(RealTask):
    """`throw-gc-real`: land a ball thrown by your robot at a goal distance of 3-12 m.

    The state is one coordinate, the distance from the hand in metres, between 0 and 60 m
    (the field: a state outside is an executor error); e = landing distance - goal, cost |e|.
    Version throw-real-1: executor protocol 2 (any state dimension).
    """

    name = "throw-gc-real"
    goal_conditioned = True
    tags = ("real", "goal-conditioned")
    space = POLICY_SPACE
    theta_0 = THETA_0
    error_bound = 60.0  # m: no landing on the field is further from a goal
    state_dim = 1
    state_labels = ThrowTask.state_labels
    state_bounds = ((0.0,), (60.0,))
    version = "throw-real-1: executor protocol 2"
    goal_region = ((GOALS[0],), (GOALS[1],))
    describe = ThrowTask.describe

    def sample(self, seed: int):
        rng = np.random.default_rng(check_seed(seed))
        return self.instance(np.array([rng.uniform(*GOALS)]), seed=seed)


TASKS = (ThrowRealTask,)
