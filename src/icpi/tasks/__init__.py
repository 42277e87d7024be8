"""Simulated and real systems: sample a hidden task, roll out a policy, score it.

    >>> import icpi.tasks
    >>> task = icpi.tasks.make("slide")
    >>> instance = task.sample(seed=0)
    >>> result = instance.rollout(task.theta_0)
    >>> result.cost, result.error
"""

from __future__ import annotations

from collections.abc import Callable

from icpi.tasks.base import (
    PolicySpace,
    Rollout,
    SimulationError,
    Task,
    TaskError,
    TaskInstance,
)

_REGISTRY: dict[str, Callable[[], Task]] = {}


def register(name: str, factory: Callable[[], Task]) -> None:
    """Make `factory` available as `make(name)`; names are unique."""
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
    return factory()


def _register_builtin() -> None:
    from icpi.tasks.slide import SlideGoalTask, SlideTask

    register("slide", SlideTask)
    register("slide-gc", SlideGoalTask)


_register_builtin()

__all__ = [
    "PolicySpace",
    "Rollout",
    "SimulationError",
    "Task",
    "TaskError",
    "TaskInstance",
    "make",
    "names",
    "register",
]
