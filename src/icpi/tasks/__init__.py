"""Simulated and real systems: sample a hidden task, roll out a policy, score it.

>>> import icpi.tasks
>>> task = icpi.tasks.make("slide")
>>> instance = task.sample(seed=0)
>>> result = instance.rollout(task.theta_0)
>>> result.cost, result.error
"""

from __future__ import annotations

import importlib
from collections.abc import Callable

from icpi.tasks import render as _render

# MuJoCo picks its OpenGL backend when first imported: choose a headless one (MUJOCO_GL) before
# any task module imports it (icpi.tasks.render)
_render.configure_gl()

from icpi.tasks.base import (  # noqa: E402
    PolicySpace,
    Recording,
    Rollout,
    SimulationError,
    Task,
    TaskError,
    TaskInstance,
)

#: name -> factory, or "module:attribute" of a factory imported on first use (so importing
#: icpi.tasks does not build any MuJoCo model)
_REGISTRY: dict[str, Callable[[], Task] | str] = {}


def register(name: str, factory: Callable[[], Task] | str) -> None:
    """Make `factory` (a callable or "module:attribute") available as `make(name)`."""
    if name in _REGISTRY:
        raise ValueError(f"task {name!r} is already registered")
    _REGISTRY[name] = factory


def names() -> list[str]:
    """Names of the registered tasks, sorted."""
    return sorted(_REGISTRY)


def make(name: str) -> Task:
    """Build the task registered under `name`; an unknown name lists the known ones."""
    try:
        factory = _REGISTRY[name]
    except KeyError:
        raise TaskError(f"unknown task {name!r}; known tasks: {', '.join(names())}") from None
    if isinstance(factory, str):
        module, _, attribute = factory.partition(":")
        factory = getattr(importlib.import_module(module), attribute)
    return factory()


register("slide", "icpi.tasks.slide:SlideTask")
register("slide-gc", "icpi.tasks.slide:SlideGoalTask")
register("rope-swing", "icpi.tasks.rope_swing:RopeSwingTask")
register("rope-swing-gc", "icpi.tasks.rope_swing:RopeSwingGoalTask")
register("roll-gc", "icpi.tasks.roll:RollGoalTask")
register("roll-gc-real", "icpi.tasks.real.roll_real:RollRealTask")

__all__ = [
    "PolicySpace",
    "Recording",
    "Rollout",
    "SimulationError",
    "Task",
    "TaskError",
    "TaskInstance",
    "make",
    "names",
    "register",
]
