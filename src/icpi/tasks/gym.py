"""Gymnasium environments over icpi tasks: one-step episodes, one task instance each.

    >>> import gymnasium, icpi.tasks.gym
    >>> env = gymnasium.make("icpi/Slide-v2")
    >>> obs, info = env.reset(seed=0)        # samples tau, executes theta_0, obs = its error
    >>> obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

* ``reset(seed)`` draws an instance seed from the env's ``np_random`` and samples
  ``task.sample(instance_seed)``. It then executes the task's common start ``theta_0`` (the
  paper's iteration 0) and observes its error, so the one action is an improvement step
  from what was seen, as in ICPI; with ``observe_theta_0=False`` the reset observation is
  zeros and nothing is executed.
* ``step(theta)`` executes theta (clipped to the bounds by the task, recorded in info) and
  ends the episode: ``terminated=True``, ``truncated=False``, ``reward = -cost``.
* observation: the error e = s_t - tau_g (paper Sec. 4.2, task units, metres for the slide
  tasks) as float32 in a Box of +-``error_bound`` (default: the task's declared
  ``Task.error_bound``); an error beyond it is clipped into the box and
  ``info["observation_clipped"]`` says so. The unclipped error is in info.
* action space: ``Box(theta_min, theta_max)`` in the task's units, float64 (so a policy
  inside the bounds is executed exactly as given).
* a real system (``Task.deterministic`` False, e.g. ``icpi/RollGCReal-v1``) needs its
  executor: ``gymnasium.make(id, executor="python my_robot.py")`` (or ``"manual"``,
  ``executor_timeout`` seconds); every reset and step then executes on the robot (a reset
  executes theta_0 unless ``observe_theta_0=False``). Without one, making it says so.
* info: the full rollout as a dict (``dataclasses.asdict`` of :class:`~icpi.tasks.Rollout`:
  theta, requested_theta, clipped, states, times, goal, error, cost, info -- the task's own
  info less wall-clock timings, so that a seeded episode is reproducible) plus
  ``instance_seed``, ``tau`` and ``observation_clipped``. A rollout that raises
  :class:`~icpi.tasks.SimulationError` propagates it.

Environment ids are ``icpi/<CamelName>-v<N>`` with "gc" upper-cased and N the task's version
number (`icpi.tasks.env_id`), so an id changes when the task's physics does:

==================  ===========================  ==================
task                version                      Gymnasium id
==================  ===========================  ==================
``slide``           slide-2                      ``icpi/Slide-v2``
``slide-gc``        slide-2                      ``icpi/SlideGC-v2``
``rope-swing``      rope-2                       ``icpi/RopeSwing-v2``
``rope-swing-gc``   rope-4                       ``icpi/RopeSwingGC-v4``
``roll-gc``         roll-1                       ``icpi/RollGC-v1``
``roll-gc-real``    roll-real-1                  ``icpi/RollGCReal-v1``
==================  ===========================  ==================

(``icpi tasks`` prints the current ids.) The ids of earlier releases, all ``-v0``, are not
registered: ``gymnasium.make("icpi/Slide-v0")`` raises Gymnasium's own ``DeprecatedEnv``,
"Environment version v0 for `icpi/Slide` is deprecated. Please use `icpi/Slide-v2`
instead." (Gymnasium has no alias that would keep an old id running the new physics
silently, and it should not.) Every registered task gets its id when this module is
imported; :func:`register_envs` may be called again after more tasks are registered (it
skips ids already registered).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

import icpi.tasks as task_registry
from icpi.tasks.base import Rollout, Task
from icpi.tasks.registry import env_id


def rollout_info(rollout: Rollout) -> dict[str, Any]:
    """The rollout as a dict, without wall-clock timings in its ``info`` (keys containing
    "wall"), so that equal seeds and actions give equal info."""
    info = dataclasses.asdict(rollout)
    info["info"] = {k: v for k, v in info["info"].items() if "wall" not in str(k)}
    return info


class PolicyImprovementEnv(gymnasium.Env):
    """One-step episodes on a task: observe theta_0's error, choose theta, get -cost."""

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(
        self,
        task: str | Task = "slide",
        *,
        error_bound: float | None = None,
        observe_theta_0: bool = True,
        render_mode: str | None = None,
        executor: str | None = None,
        executor_timeout: float | None = None,
    ) -> None:
        if render_mode is not None:
            raise ValueError(f"render_mode {render_mode!r} is not supported; use None")
        self.task = task_registry.make(task) if isinstance(task, str) else task
        if not self.task.deterministic:
            if executor is None:
                raise ValueError(
                    f"{env_id(self.task)} runs on a real system: give the executor of its "
                    f"rollouts, gymnasium.make({env_id(self.task)!r}, executor='python "
                    "my_robot.py') (a command, see icpi.tasks.real.executor) or "
                    "executor='manual'"
                )
            self.task.attach(executor, timeout_s=executor_timeout)
        elif executor is not None:
            raise ValueError(f"executor is for real systems; {self.task.name!r} is simulated")
        bound = self.task.error_bound if error_bound is None else error_bound
        if not (np.isfinite(bound) and bound > 0):
            raise ValueError(f"error_bound must be a positive finite number, got {bound!r}")
        self.error_bound = float(bound)
        self.observe_theta_0 = observe_theta_0
        dim = int(self.task.state_dim)
        self.observation_space = spaces.Box(
            low=-self.error_bound, high=self.error_bound, shape=(dim,), dtype=np.float32
        )
        self.action_space = spaces.Box(
            low=np.asarray(self.task.theta_min, dtype=np.float64),
            high=np.asarray(self.task.theta_max, dtype=np.float64),
            dtype=np.float64,
        )
        self.render_mode = None
        self.instance = None

    def _observe(self, error: np.ndarray) -> tuple[np.ndarray, bool]:
        error = np.asarray(error, dtype=np.float64).reshape(-1)
        clipped = np.clip(error, -self.error_bound, self.error_bound)
        return clipped.astype(np.float32), bool(np.any(clipped != error))

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        instance_seed = int(self.np_random.integers(0, 2**31 - 1))
        self.instance = self.task.sample(instance_seed)
        info: dict[str, Any] = {
            "instance_seed": instance_seed,
            "tau": dict(self.instance.tau),
            "goal": np.array(self.instance.goal, dtype=np.float64),
        }
        if self.observe_theta_0:
            rollout = self.instance.rollout(self.task.theta_0)
            obs, clipped = self._observe(rollout.error)
            info["theta_0_rollout"] = rollout_info(rollout)
        else:
            obs, clipped = np.zeros(self.observation_space.shape, dtype=np.float32), False
        info["observation_clipped"] = clipped
        return obs, info

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self.instance is None:
            raise gymnasium.error.ResetNeeded("call reset() before step()")
        rollout = self.instance.rollout(action)
        obs, clipped = self._observe(rollout.error)
        info = rollout_info(rollout)
        info.update(
            instance_seed=int(self.instance.seed),
            tau=dict(self.instance.tau),
            observation_clipped=clipped,
        )
        self.instance = None  # one step per episode
        return obs, -float(rollout.cost), True, False, info


def register_envs() -> dict[str, str]:
    """Register an env for every registered task (idempotent); returns task name -> env id."""
    ids = {}
    for name in task_registry.names():
        eid = env_id(name)
        if eid not in gymnasium.registry:
            gymnasium.register(
                id=eid,
                entry_point="icpi.tasks.gym:PolicyImprovementEnv",
                kwargs={"task": name},
            )
        ids[name] = eid
    return ids


#: task name -> Gymnasium id of the tasks registered when this module was imported
ENV_IDS = register_envs()
