"""Simulated and real systems: sample a hidden task, roll out a policy, score it.

>>> import icpi.tasks
>>> task = icpi.tasks.make("slide")
>>> instance = task.sample(seed=0)
>>> result = instance.rollout(task.theta_0)
>>> result.cost, result.error

The task interface is `Task` / `TaskInstance` (:mod:`icpi.tasks.base`), checked by
:mod:`icpi.tasks.check`; tasks are registered beside their code, or by installed plugins
(entry points ``icpi.tasks``) and modules named as ``MODULE:NAME``, and listed by
:mod:`icpi.tasks.registry`. Modules: ``slide``, ``rope_swing``,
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
from icpi.tasks.check import TaskReport, check, implements  # noqa: E402
from icpi.tasks.real.interrupts import (  # noqa: E402
    Interrupted,
    deferred_interrupts,
    handle_signals,
)
from icpi.tasks.registry import (  # noqa: E402
    ENTRY_POINT_GROUP,
    PluginWarning,
    TaskSource,
    TaskSpec,
    env_id,
    make,
    names,
    plugin_failures,
    register,
    spec,
)
from icpi.tasks.video import output_format, render_rollout  # noqa: E402

__all__ = [
    "ENTRY_POINT_GROUP",
    "GoalMarker",
    "Interrupted",
    "PluginWarning",
    "PolicySpace",
    "Recording",
    "Rollout",
    "SimulationError",
    "Task",
    "TaskError",
    "TaskInstance",
    "TaskReport",
    "TaskSource",
    "TaskSpec",
    "check",
    "deferred_interrupts",
    "env_id",
    "handle_signals",
    "implements",
    "make",
    "names",
    "output_format",
    "plugin_failures",
    "register",
    "render_rollout",
    "spec",
]
