"""`throw-gc`: throw a ball so that it lands at a goal distance; drag and wind are hidden.

A pure-Python icpi task (no simulator): the ball leaves the hand `RELEASE_HEIGHT` above the
ground at theta = (launch angle, launch speed) and flies under gravity and quadratic air drag
in a horizontal wind, dv/dt = -g e_z - k |v - w| (v - w), integrated with RK4 at `DT` until it
reaches the ground (the crossing within the last step from its start's acceleration: exact
without drag). The state s_t is the ball's horizontal distance from the hand (1-D); the
error is e = landing distance - goal and the cost |e|, in metres.
"""

from __future__ import annotations

import numpy as np

from icpi.tasks import PolicySpace, Rollout, Task, TaskInstance
from icpi.tasks.base import check_goal, check_seed

GRAVITY = 9.81  # m/s^2
RELEASE_HEIGHT = 1.5  # m
DT = 0.01  # s, RK4 step
POLICY_SPACE = PolicySpace(
    names=("angle", "speed"), units=("rad", "m/s"), low=np.array([0.1, 3.0]),
    high=np.array([1.4, 15.0]),
)  # fmt: skip
THETA_0 = np.array([0.6, 8.0])
DRAG = (0.005, 0.03)  # k, 1/m (rho C_d A / 2m of a light ball)
WIND = (-3.0, 3.0)  # m/s, along the throw
GOALS = (3.0, 12.0)  # m


def flight(theta: np.ndarray, drag: float, wind: float) -> tuple[np.ndarray, np.ndarray]:
    """Times (s) and horizontal distances (m) of the flight, the landing point last."""
    angle, speed = float(theta[0]), float(theta[1])

    def accel(vx: float, vz: float) -> tuple[float, float]:
        rx, rz = vx - wind, vz
        f = drag * (rx * rx + rz * rz) ** 0.5
        return -f * rx, -GRAVITY - f * rz

    x, z, vx, vz = 0.0, RELEASE_HEIGHT, speed * np.cos(angle), speed * np.sin(angle)
    xs, ts = [x], [0.0]
    while True:
        vx0, vz0 = vx, vz
        a1 = accel(vx, vz)
        a2 = accel(vx + DT / 2 * a1[0], vz + DT / 2 * a1[1])
        a3 = accel(vx + DT / 2 * a2[0], vz + DT / 2 * a2[1])
        a4 = accel(vx + DT * a3[0], vz + DT * a3[1])
        nx = x + DT * (vx + DT / 6 * (a1[0] + a2[0] + a3[0]))
        nz = z + DT * (vz + DT / 6 * (a1[1] + a2[1] + a3[1]))
        vx += DT / 6 * (a1[0] + 2 * a2[0] + 2 * a3[0] + a4[0])
        vz += DT / 6 * (a1[1] + 2 * a2[1] + 2 * a3[1] + a4[1])
        if nz <= 0.0:  # landed in this step: the crossing of z + vz t + az t^2 / 2 = 0
            tau = 2 * z / (-vz0 + (vz0 * vz0 - 2 * a1[1] * z) ** 0.5)
            xs.append(x + vx0 * tau + a1[0] * tau * tau / 2)
            ts.append(ts[-1] + tau)
            return np.array(ts), np.array(xs)
        x, z = nx, nz
        xs.append(x)
        ts.append(ts[-1] + DT)


class ThrowInstance(TaskInstance):
    def __init__(self, task: ThrowTask, seed: int, drag: float, wind: float, goal: float):
        self.task, self.seed = task, seed
        self.tau = {"drag": drag, "wind": wind, "goal": goal}
        self.goal = np.array([goal])

    def rollout(self, theta: object) -> Rollout:
        requested, executed, clipped = self.task.space.check(theta)
        times, xs = flight(executed, self.tau["drag"], self.tau["wind"])
        error = xs[-1:] - self.goal
        return Rollout(
            theta=executed, requested_theta=requested, clipped=clipped, states=xs[:, None],
            times=times, goal=self.goal.copy(), error=error, cost=float(abs(error[0])),
        )  # fmt: skip


class ThrowTask(Task):
    """`throw-gc`: land a thrown ball at a goal distance of 3-12 m.

    Policy: theta = (angle rad in [0.1, 1.4], speed m/s in [3, 15]), clipped if outside.
    State: the ball's horizontal distance (m) over its flight; e = landing distance - goal.
    Hidden: drag k in [0.005, 0.03] 1/m and wind in [-3, 3] m/s, uniform per seed; the goal
    uniform in [3, 12] m. Version throw-1: RK4 at 10 ms from 1.5 m.
    """

    name = "throw-gc"
    goal_conditioned = True
    tags = ("simulated", "goal-conditioned")
    space = POLICY_SPACE
    theta_0 = THETA_0
    error_bound = 40.0  # m: no throw in the bounds lands 40 m from a goal
    state_dim = 1
    state_labels = ("distance from the hand",)
    version = "throw-1: RK4 10 ms, quadratic drag, horizontal wind"
    goal_region = ((GOALS[0],), (GOALS[1],))

    def sample(self, seed: int) -> ThrowInstance:
        rng = np.random.default_rng(check_seed(seed))
        return self.instance(rng.uniform(*GOALS), seed=seed)

    def instance(self, goal: object, *, seed: int = 0) -> ThrowInstance:
        """Hidden drag and wind from `seed`, the goal given (m): hindsight datasets, --goal."""
        rng = np.random.default_rng([check_seed(seed), 1])
        drag, wind = float(rng.uniform(*DRAG)), float(rng.uniform(*WIND))
        return ThrowInstance(self, seed, drag, wind, float(check_goal(goal, dim=1)[0]))

    def describe(self, goal: np.ndarray) -> str:
        return (
            "A robot throws a ball from its hand, 1.5 m above flat ground, along a line. "
            f"The goal is for the ball to land {float(np.ravel(goal)[0]):.3f} meters away.\n\n"
            "The action is the launch angle above the horizontal (between 0.100 and 1.400 "
            "radians) and the launch speed (between 3.000 and 15.000 meters per second); "
            "actions are clipped into this range. Air drag and a wind along the line are "
            "unknown.\n\nThe robot has already thrown the ball several times. Each line "
            "below gives the action taken and where the ball landed relative to the goal "
            "(meters, positive: too far), separated by a semi-colon."
        )


TASKS = (ThrowTask,)
