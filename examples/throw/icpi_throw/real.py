"""`throw-gc-real`: `throw-gc` on your own robot, the template of a real task.

Everything but the execution is the simulated task's (policy space, theta_0, goals, the
In-Weights text); each rollout is executed by the executor you attach (``--executor``): icpi
sends theta and the goal as JSON, your command throws and answers with the ball's distance
from the hand over its flight, the landing point last (the protocol: `icpi.tasks.real.executor`).
`python -m icpi_throw.executor_sim` is such a command that simulates, to try it without a robot.
"""

from __future__ import annotations

from icpi.tasks.real.task import RealTask
from icpi_throw.throw import GOALS, POLICY_SPACE, THETA_0, ThrowTask


class ThrowRealTask(RealTask):
    """`throw-gc-real`: land a ball thrown by your robot at a goal distance of 3-12 m.

    Policy: `throw-gc`'s, theta = (angle rad in [0.1, 1.4], speed m/s in [3, 15]), clipped.
    State: one coordinate, the ball's distance from the hand in metres, between 0 and 60 m
    (the field: a state outside it is an executor error); e = landing distance - goal, cost
    |e| (m). Goals uniform in [3, 12] m, or given (``icpi improve --goal 7.5``); a hindsight
    guide (``icpi dataset collect``) is sent goal null. Version throw-real-1.
    """

    name = "throw-gc-real"
    goal_conditioned = True
    tags = ("real", "goal-conditioned")
    space = POLICY_SPACE
    theta_0 = THETA_0
    error_bound = 60.0  # m: no landing on the field is further from a goal
    state_dim = 1
    cost_unit = "m"
    state_labels = ThrowTask.state_labels
    state_names = ("x",)
    state_bounds = ((0.0,), (60.0,))
    version = "throw-real-1: executor protocol 1, distance from the hand (m)"
    goal_region = ((GOALS[0],), (GOALS[1],))
    describe = ThrowTask.describe


TASKS = (ThrowRealTask,)
