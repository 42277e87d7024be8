"""Simulated and real systems: sample a hidden task, roll out a policy, score it.

>>> import icpi.tasks
>>> task = icpi.tasks.make("slide")
>>> instance = task.sample(seed=0)
>>> result = instance.rollout(task.theta_0)
>>> result.cost, result.error

The task interface is `Task` / `TaskInstance` (:mod:`icpi.tasks.base`); tasks are registered
beside their code and listed by :mod:`icpi.tasks.registry`. Modules: ``slide``, ``rope_swing``,
``roll`` (the simulated tasks, each with its scene file), ``trajectory`` (the strike path of
the arm tasks), ``sim`` (compiling and stepping scenes), ``render`` and ``video`` (offscreen
rendering), ``gym`` (Gymnasium environments), ``arms/`` (the generated robot arms) and
``real/`` (the real system, its executors, the camera model and the ball tracker).
"""

from __future__ import annotations

from icpi.tasks import render as _render

# MuJoCo picks its OpenGL backend when first imported: choose a headless one (MUJOCO_GL) before
# any task module imports it (icpi.tasks.render)
_render.configure_gl()

from icpi.tasks.base import (  # noqa: E402
    GoalMarker,
    PolicySpace,
    Recording,
    Rollout,
    SimulationError,
    Task,
    TaskError,
    TaskInstance,
)
from icpi.tasks.real.interrupts import (  # noqa: E402
    Interrupted,
    deferred_interrupts,
    handle_signals,
)
from icpi.tasks.registry import TaskSpec, env_id, make, names, register, spec  # noqa: E402
from icpi.tasks.video import output_format, render_rollout  # noqa: E402

__all__ = [
    "GoalMarker",
    "Interrupted",
    "PolicySpace",
    "Recording",
    "Rollout",
    "SimulationError",
    "Task",
    "TaskError",
    "TaskInstance",
    "TaskSpec",
    "deferred_interrupts",
    "env_id",
    "handle_signals",
    "make",
    "names",
    "output_format",
    "register",
    "render_rollout",
    "spec",
]
