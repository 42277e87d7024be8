"""The task registry: names, tags and factories of the tasks `make` builds.

A task module declares its tasks beside their code, as a module-level tuple ``TASKS`` of
`Task` classes whose class attributes give the registration: `Task.name` and `Task.tags`. The
registry imports the built-in task modules (`BUILTIN_MODULES`, in this order) on its first
use, not on ``import icpi.tasks``: importing the package imports no task module and builds no
MuJoCo model, and `make` builds only the task asked for (a task compiles its scene on first
use). A task defined elsewhere is registered with `register`.

Tags (`Task.tags`) say what a task is, and presets select tasks by them
(:mod:`icpi.experiments.presets`): "simulated" or "real" (a rollout on hardware,
``deterministic = False``), "goal-conditioned" (tau includes the goal), "paper" (a task of the
paper's Table 1, Sec. 3.1; `roll-gc` stands for the paper's real fifth task in simulation) and
"quickstart" (the quickstart preset's tasks).

Gymnasium ids (`env_id`) carry the task's version number: ``slide`` at version "slide-2: ..."
is ``icpi/Slide-v2``.
"""

from __future__ import annotations

import importlib
import re
from collections.abc import Callable, Iterable
from dataclasses import dataclass

from icpi.tasks.base import Task, TaskError

#: the modules of the built-in tasks, imported on the registry's first use; their order is
#: the registration order (the paper's column order), which `names` with tags keeps
BUILTIN_MODULES = (
    "icpi.tasks.slide",
    "icpi.tasks.rope_swing",
    "icpi.tasks.roll",
    "icpi.tasks.real.roll_real",
)


@dataclass(frozen=True)
class TaskSpec:
    """What the registry knows of one task: its name, how to build it and its tags."""

    name: str
    #: a callable that builds the task, or "module:attribute" of one imported on first use
    factory: Callable[[], Task] | str
    tags: frozenset[str] = frozenset()

    def build(self) -> Task:
        factory = self.factory
        if isinstance(factory, str):
            module, _, attribute = factory.partition(":")
            factory = getattr(importlib.import_module(module), attribute)
        return factory()


#: name -> spec, in registration order (the built-in tasks first)
_REGISTRY: dict[str, TaskSpec] = {}
_builtins_loaded = False


def _add(spec: TaskSpec) -> None:
    if spec.name in _REGISTRY:
        raise ValueError(f"task {spec.name!r} is already registered")
    _REGISTRY[spec.name] = spec


def _load_builtins() -> None:
    """Register the tasks of `BUILTIN_MODULES` (once, in their order)."""
    global _builtins_loaded
    if _builtins_loaded:
        return
    # every module first: a module that fails to import leaves the registry as it was
    found = [task for module in BUILTIN_MODULES for task in importlib.import_module(module).TASKS]
    registered = dict(_REGISTRY)
    _REGISTRY.clear()
    for task in found:
        _add(TaskSpec(task.name, task, frozenset(task.tags)))
    for spec in registered.values():  # registered before the first use (tests' fakes)
        _add(spec)
    _builtins_loaded = True


def register(name: str, factory: Callable[[], Task] | str, *, tags: Iterable[str] = ()) -> None:
    """Make `factory` (a callable or "module:attribute") available as `make(name)`, with
    `tags` for the presets (see the module docstring). A name is registered once."""
    _load_builtins()
    _add(TaskSpec(name, factory, frozenset(tags)))


def names(*tags: str) -> list[str]:
    """Names of the registered tasks, sorted; with `tags`, those that have every tag, in
    registration order (the built-in tasks in the paper's column order)."""
    _load_builtins()
    if not tags:
        return sorted(_REGISTRY)
    return [name for name, spec in _REGISTRY.items() if spec.tags.issuperset(tags)]


def spec(name: str) -> TaskSpec:
    """The registration of `name`; an unknown name lists the known ones."""
    _load_builtins()
    try:
        return _REGISTRY[name]
    except KeyError:
        raise TaskError(f"unknown task {name!r}; known tasks: {', '.join(names())}") from None


def make(name: str) -> Task:
    """Build the task registered under `name`; an unknown name lists the known ones."""
    return spec(name).build()


def version_number(task: Task) -> int:
    """The number the task's version starts with: "slide-2: mujoco ..." -> 2, "rope-3 ..." ->
    3, "1" -> 1 (the number that ends the version's first word)."""
    first = re.split(r"[\s:]", str(task.version).strip(), maxsplit=1)[0]
    found = re.search(r"(\d+)$", first)
    if found is None:
        raise TaskError(
            f"task {task.name!r} has version {task.version!r}, which does not start with a word "
            "ending in its number (e.g. 'slide-2: ...'); its Gymnasium id needs the number"
        )
    return int(found.group(1))


def env_id(task: str | Task) -> str:
    """The Gymnasium id of a task (or registered task name): its name in CamelCase with "gc"
    upper-cased, versioned with the task's version number: slide-gc at "slide-2" ->
    "icpi/SlideGC-v2"."""
    name, built = (task, make(task)) if isinstance(task, str) else (task.name, task)
    parts = [p.upper() if p == "gc" else p[:1].upper() + p[1:] for p in name.split("-")]
    return f"icpi/{''.join(parts)}-v{version_number(built)}"
