"""`puck-gc`: a gantry's striker pushes a puck to a goal on a table; friction and mass hidden.

A MuJoCo task written from icpi's task template (DEVELOPERS.md, "Writing a task"): the scene
``puck.xml`` beside this module, edited per instance through `mujoco.MjSpec`; MuJoCo stepped
only through `icpi.tasks.sim.native_rollout` (a MuJoCo warning fails the rollout); states read
by joint name; `SimulatedInstance.execute` the one method an instance implements (rendering
and the qualitative figure's frames come with it).
"""

from __future__ import annotations

import mujoco
import numpy as np

from icpi.tasks import PolicySpace, Rollout, SimulationError, Task
from icpi.tasks import sim as icpi_sim
from icpi.tasks.base import SimulatedInstance, check_goal, check_seed

SCENE = "puck.xml"
POLICY_SPACE = PolicySpace(
    names=("angle", "distance", "duration"), units=("rad", "m", "s"),
    low=np.array([-0.4, 0.05, 0.2]), high=np.array([0.4, 0.3, 2.0]),
)  # fmt: skip
THETA_0 = np.array([0.0, 0.15, 1.0])
#: hidden parameters: puck-table sliding friction, puck mass (kg)
FRICTION = (0.1, 0.3)
MASS = (0.05, 0.2)
#: goals (table plane x, y; m): the lowest and highest corner of the box they are drawn from
GOAL_LOW, GOAL_HIGH = np.array([0.25, -0.08]), np.array([0.6, 0.08])
#: the striker starts this far behind the puck's centre along the push (m): the two radii
#: and 1 cm
START_GAP = 0.03 + 0.02 + 0.01
#: seconds simulated after the push, and the speed under which the puck is at rest (m/s)
SETTLE_S, REST_SPEED = 2.5, 1e-3
LOG_RATE = 100.0  # Hz, states kept per second


class PuckSim:
    """The compiled scene of one (friction, mass); `push(theta)` simulates one push."""

    def __init__(self, friction: float, mass: float) -> None:
        spec = icpi_sim.load_scene(SCENE, package="icpi_puck")
        spec.pair("puck_table").friction[:2] = friction
        spec.geom("puck").mass = mass
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        self.dt = float(self.model.opt.timestep)
        index = icpi_sim.StateIndex(self.model)
        self.puck = index.qpos("puck_x", "puck_y")
        self.puck_speed = index.qvel("puck_x", "puck_y")

    def push(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Every full-physics state of the push (time first, the initial state included) and
        the row indices logged at `LOG_RATE`."""
        angle, distance, duration = theta
        direction = np.array([np.cos(angle), np.sin(angle)])
        steps = int(round((duration + SETTLE_S) / self.dt))
        t = np.arange(1, steps + 1) * self.dt
        # the paper's linear interpolation of the tool path, then held at its end
        along = -START_GAP + distance * np.clip(t / duration, 0.0, 1.0)
        control = along[:, None] * direction[None, :]
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:2] = -START_GAP * direction  # the striker behind the puck
        mujoco.mj_forward(self.model, self.data)
        start = icpi_sim.get_state(self.model, self.data)
        states = icpi_sim.native_rollout(
            self.model, self.data, start, control, context=f"puck push theta={theta.tolist()}"
        ).states
        full = np.vstack([start, states])
        if np.linalg.norm(full[-1, self.puck_speed]) > REST_SPEED:
            raise SimulationError(f"the puck still moves {SETTLE_S} s after the push")
        every = int(round(1 / (LOG_RATE * self.dt)))
        return full, np.unique(np.r_[np.arange(0, len(full), every), len(full) - 1])


class PuckInstance(SimulatedInstance):
    """One (friction, mass, goal); its scene compiled on first use (`sim`)."""

    def execute(self, theta: object, keep_physics: bool = False) -> tuple[Rollout, np.ndarray]:
        requested, executed, clipped = self.task.space.check(theta)
        full, logged = self.sim.push(executed)
        states = full[logged][:, self.sim.puck]
        error = states[-1] - self.goal
        rollout = Rollout(
            theta=executed, requested_theta=requested, clipped=clipped, states=states,
            times=full[logged, 0], goal=self.goal.copy(), error=error,
            cost=float(np.linalg.norm(error)),
        )  # fmt: skip
        return rollout, (full if keep_physics else None)


class PuckTask(Task):
    """`puck-gc`: push a puck to a goal on the table with a gantry's striker.

    ## Policy space
    theta = (angle rad in [-0.4, 0.4], distance m in [0.05, 0.3], duration s in [0.2, 2]):
    the striker starts 6 cm behind the puck along the angle and moves along it by the
    distance in the duration (linear interpolation, critically damped servos), then holds.
    ## State, error and cost
    s_t = the puck's centre on the table plane (m) at 100 Hz until it rests; e = s_T - tau_g,
    cost = ||e|| (m). A puck still moving 2.5 s after the push fails the rollout.
    ## Hidden parameters and goals
    Friction uniform in [0.1, 0.3], mass in [0.05, 0.2] kg, the goal uniform in
    [0.25, 0.6] x [-0.08, 0.08] m, per seed.
    ## Version history
    - puck-1: MuJoCo 4, 2 ms implicitfast, condim-3 puck on a plane.
    """

    name = "puck-gc"
    goal_conditioned = True
    tags = ("simulated", "goal-conditioned")
    space = POLICY_SPACE
    theta_0 = THETA_0
    error_bound = 3.0  # m: no push in the bounds slides the puck 3 m
    state_labels = ("table x", "table y")
    version = f"puck-1: mujoco {mujoco.__version__}, 2 ms implicitfast, condim-3 puck"
    goal_region = (tuple(GOAL_LOW.tolist()), tuple(GOAL_HIGH.tolist()))

    def sample(self, seed: int) -> PuckInstance:
        rng = np.random.default_rng(check_seed(seed))
        return self.instance(rng.uniform(GOAL_LOW, GOAL_HIGH), seed=seed)

    def instance(self, goal: object, *, seed: int = 0) -> PuckInstance:
        """The hidden friction and mass of `seed`, and the goal given (m)."""
        rng = np.random.default_rng([check_seed(seed), 1])
        tau = {"friction": float(rng.uniform(*FRICTION)), "mass": float(rng.uniform(*MASS))}
        return PuckInstance(self, seed, tau, check_goal(goal))

    def simulation(self, tau: dict[str, float]) -> PuckSim:
        return PuckSim(tau["friction"], tau["mass"])


TASKS = (PuckTask,)
