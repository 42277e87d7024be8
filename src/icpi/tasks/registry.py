"""The task registry: names, tags, factories and sources of the tasks `make` builds.

A task module declares its tasks beside their code, as a module-level tuple ``TASKS`` of
`Task` classes whose class attributes give the registration: `Task.name` and `Task.tags`. The
registry imports the built-in task modules (`BUILTIN_MODULES`, in this order) on its first
use, not on ``import icpi.tasks``: importing the package imports no task module and builds no
MuJoCo model, and `make` builds only the task asked for (a task compiles its scene on first
use).

Tasks from outside the package join in three ways, every process (the command line, worker
processes, Ray tasks) finding them the same way:

* **an installed plugin**: a distribution that declares an entry point in the group
  `ENTRY_POINT_GROUP` (``icpi.tasks``), e.g. in its ``pyproject.toml``::

      [project.entry-points."icpi.tasks"]
      throw = "icpi_throw"

  The entry point names a module with a ``TASKS`` tuple (as the built-in modules have) or one
  `Task` class (``"icpi_throw:ThrowTask"``). Entry points are read through
  ``importlib.metadata`` on the registry's first use, after the built-in tasks;
* **a module on the path**, named in front of the task as Gymnasium does:
  ``make("my_tasks:throw-gc")`` (``--task my_tasks:throw-gc``) imports ``my_tasks`` (from
  ``sys.path``, else from the current directory), registers its ``TASKS`` and builds
  ``throw-gc``; the task's name stays ``throw-gc`` (records, datasets), and its `TaskSpec`'s
  `reference` is what another process needs to find it again;
* **a call** to `register` (a script, a test).

Every task of a plugin or module is checked as it is registered (`icpi.tasks.check`): a
plugin that fails to import, or whose tasks fail the check, is one `PluginWarning` line
naming the plugin and its entry point (never a traceback) and registers nothing; the other
tasks are not affected. `plugin_failures` lists what failed. Each registration records where
the task came from (`TaskSource`: the module, and the distribution and version that provide
it), which a run's config.json keeps.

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
import os
import re
import sys
import types
import warnings
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from importlib import metadata
from typing import Any

from icpi.tasks.base import Task, TaskError

#: the modules of the built-in tasks, imported on the registry's first use; their order is
#: the registration order (the paper's column order), which `names` with tags keeps
BUILTIN_MODULES = (
    "icpi.tasks.slide",
    "icpi.tasks.rope_swing",
    "icpi.tasks.roll",
    "icpi.tasks.real.roll_real",
)
#: the entry-point group of task plugins (``[project.entry-points."icpi.tasks"]``)
ENTRY_POINT_GROUP = "icpi.tasks"
#: characters a task name may not hold (":" separates a module, "," a list of tasks)
_RESERVED = re.compile(r"[:,=\s]")
#: tags that only the built-in tasks carry: the presets that reproduce the paper select by them
BUILTIN_TAGS = frozenset({"paper", "quickstart"})


class PluginWarning(UserWarning):
    """A plugin (entry point or module) that could not be imported or registered: one line
    naming it; the other tasks are registered as usual."""


@dataclass(frozen=True)
class TaskSource:
    """Where a registered task came from: what a run's config.json records for it.

    `kind` is "builtin" (a module of icpi), "entry-point" (a plugin's entry point in
    `ENTRY_POINT_GROUP`), "module" (``--task MODULE:NAME``) or "registered" (a `register`
    call). `module` is the module that defines the task; `distribution` and `version` are
    those of the installed distribution that provides it (None for a module outside any).
    """

    kind: str
    module: str | None = None
    distribution: str | None = None
    version: str | None = None
    #: "NAME = VALUE" of the entry point (kind "entry-point")
    entry_point: str | None = None

    def as_json(self) -> dict[str, str | None]:
        return {
            "kind": self.kind,
            "module": self.module,
            "distribution": self.distribution,
            "version": self.version,
            "entry_point": self.entry_point,
        }

    def describe(self) -> str:
        """A short text for listings: "icpi-throw 0.1.0 (entry point throw = icpi_throw)"."""
        provider = " ".join(v for v in (self.distribution, self.version) if v)
        if self.kind == "builtin":
            return provider or "icpi"
        if self.kind == "entry-point":
            name = (self.entry_point or "").partition(" =")[0]
            return f"{provider} (plugin {name})".strip()
        where = f"module {self.module}" if self.module else "register()"
        return f"{where}" + (f", {provider}" if provider else "")


@dataclass(frozen=True)
class TaskSpec:
    """What the registry knows of one task: its name, how to build it, its tags and source."""

    name: str
    #: a callable that builds the task, or "module:attribute" of one imported on first use
    factory: Callable[[], Task] | str
    tags: frozenset[str] = frozenset()
    source: TaskSource = field(default_factory=lambda: TaskSource("registered"))

    def build(self) -> Task:
        factory = self.factory
        if isinstance(factory, str):
            module, _, attribute = factory.partition(":")
            factory = getattr(importlib.import_module(module), attribute)
        return factory()

    @property
    def reference(self) -> str:
        """The text `make` takes in a fresh process to build this task: its name, or
        "MODULE:NAME" for a task of a module named on the command line."""
        if self.source.kind == "module" and self.source.module:
            return f"{self.source.module}:{self.name}"
        return self.name


@dataclass(frozen=True)
class PluginFailure:
    """A plugin that registered nothing, and the one line that says why."""

    plugin: str
    message: str


#: name -> spec, in registration order (the built-in tasks first)
_REGISTRY: dict[str, TaskSpec] = {}
_FAILURES: list[PluginFailure] = []
_builtins_loaded = False
#: the source given to what is registered while a plugin or module is being imported
_loading: list[TaskSource] = []


def _add(spec: TaskSpec) -> None:
    if spec.name in _REGISTRY:
        by = _REGISTRY[spec.name].source.describe()
        raise ValueError(f"task {spec.name!r} is already registered (by {by})")
    if not isinstance(spec.name, str) or not spec.name or _RESERVED.search(spec.name):
        raise ValueError(
            f"task name {spec.name!r} must be a non-empty text without ':', ',', '=' or spaces"
        )
    _REGISTRY[spec.name] = spec


def _distribution_of(module: str) -> tuple[str | None, str | None]:
    """(name, version) of the installed distribution providing top-level package of
    `module`, or (None, None)."""
    top = module.split(".")[0]
    try:
        names = metadata.packages_distributions().get(top) or []
    except Exception:  # a broken installation's metadata: the source is then unknown
        names = []
    for name in names:
        try:
            return name, metadata.version(name)
        except metadata.PackageNotFoundError:
            continue
    return None, None


def _icpi_source(module: str) -> TaskSource:
    try:
        version = metadata.version("icpi")
    except metadata.PackageNotFoundError:  # pragma: no cover - a source tree without install
        version = None
    return TaskSource("builtin", module, "icpi", version)


def _load_builtins() -> None:
    """Register the tasks of `BUILTIN_MODULES` (once, in their order), then the plugins'."""
    global _builtins_loaded
    if _builtins_loaded:
        return
    # every module first: a module that fails to import leaves the registry as it was
    found = [
        (task, module)
        for module in BUILTIN_MODULES
        for task in importlib.import_module(module).TASKS
    ]
    registered = dict(_REGISTRY)
    _REGISTRY.clear()
    for task, module in found:
        _add(TaskSpec(task.name, task, frozenset(task.tags), _icpi_source(module)))
    for spec in registered.values():  # registered before the first use (tests' fakes)
        _add(spec)
    _builtins_loaded = True
    load_entry_points()


def _one_line(exc: BaseException) -> str:
    text = " ".join(part.strip() for part in str(exc).splitlines() if part.strip())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


@contextmanager
def _registering(source: TaskSource) -> Iterator[None]:
    """Give `source` to everything registered inside; on an exception, unregister it again
    (a plugin registers all of its tasks or none)."""
    before = set(_REGISTRY)
    _loading.append(source)
    try:
        yield
    except BaseException:
        for name in set(_REGISTRY) - before:
            del _REGISTRY[name]
        raise
    finally:
        _loading.pop()


def _tasks_of(obj: Any, where: str) -> list[type[Task]]:
    """The task classes an entry point or module names: a module's ``TASKS``, or one class."""
    if isinstance(obj, types.ModuleType):
        tasks = vars(obj).get("TASKS")
        if tasks is None:
            return []
        if not isinstance(tasks, (tuple, list)):
            raise TaskError(f"{where}: TASKS must be a tuple of Task classes, got {tasks!r}")
        obj_list = list(tasks)
    elif isinstance(obj, type) and issubclass(obj, Task):
        obj_list = [obj]
    else:
        raise TaskError(
            f"{where} names {obj!r}, which is neither a module with a TASKS tuple nor a Task class"
        )
    for item in obj_list:
        if not (isinstance(item, type) and issubclass(item, Task)):
            raise TaskError(f"{where}: TASKS holds {item!r}, which is not a Task class")
    return obj_list


def _register_checked(tasks: Iterable[type[Task]], source: TaskSource, plugin: str) -> None:
    """Register task classes of a plugin or module, each checked first (`icpi.tasks.check`,
    its declarations): one TaskError naming every error otherwise. A task that is incomplete
    (a capability it declares but lacks) is registered, with one `PluginWarning` naming it."""
    from icpi.tasks.check import check

    reports = []
    for cls in tasks:
        if _spec_of_class(cls) is not None:
            continue  # registered by the module itself (a `register` call at import)
        report = check(cls, execute=False)
        reserved = sorted(BUILTIN_TAGS & set(cls.tags))
        if reserved:
            report.errors.append(
                f"tags {reserved} are reserved for icpi's own tasks (the paper and quickstart "
                "presets select by them)"
            )
        if report.errors:
            raise TaskError(f"task {report.name!r} ({cls.__name__}): {'; '.join(report.errors)}")
        reports.append((cls, report))
    for cls, report in reports:
        _add(TaskSpec(report.name, cls, frozenset(cls.tags), source))
    for _, report in reports:
        if report.incomplete:
            warnings.warn(
                f"{plugin}: task {report.name!r} is incomplete: {'; '.join(report.incomplete)}",
                PluginWarning,
                stacklevel=4,
            )


def _spec_of_class(cls: type) -> TaskSpec | None:
    return next((s for s in _REGISTRY.values() if s.factory is cls), None)


def load_entry_points(group: str = ENTRY_POINT_GROUP) -> None:
    """Register the tasks of every installed plugin's entry point in `group`; a plugin that
    fails is one `PluginWarning` and registers nothing (see the module docstring)."""
    try:
        found = list(metadata.entry_points(group=group))
    except Exception as exc:  # unreadable metadata of some distribution
        _fail("the installed plugins", f"could not be listed: {_one_line(exc)}")
        return
    for ep in found:
        dist = ep.dist.name if ep.dist is not None else None
        version = ep.dist.version if ep.dist is not None else None
        label = f"entry point {group}: {ep.name} = {ep.value}"
        plugin = f"plugin {dist} {version}" if dist else "a plugin"
        source = TaskSource("entry-point", ep.module, dist, version, f"{ep.name} = {ep.value}")
        try:
            with _registering(source):
                obj = ep.load()
                _register_checked(_tasks_of(obj, label), source, f"{plugin} ({label})")
        except Exception as exc:
            _fail(f"{plugin} ({label})", _one_line(exc))


def _fail(plugin: str, reason: str) -> None:
    failure = PluginFailure(plugin, f"{plugin} was not loaded: {reason}")
    _FAILURES.append(failure)
    warnings.warn(failure.message, PluginWarning, stacklevel=3)


def plugin_failures() -> list[PluginFailure]:
    """The plugins that failed to load in this process, in order."""
    _load_builtins()
    return list(_FAILURES)


def _import_module(module: str) -> types.ModuleType:
    """Import `module` from ``sys.path``, else from the current directory (as ``python -m``
    would); a module that is not found or fails to import is one TaskError."""
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as exc:
        here = os.getcwd()
        if exc.name != module.split(".")[0] or here in sys.path:
            raise TaskError(f"cannot import module {module!r}: {_one_line(exc)}") from None
    sys.path.append(here)
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as exc:
        sys.path.remove(here)
        raise TaskError(
            f"cannot import module {module!r} (not on the Python path, nor in the current "
            f"directory {here}): {_one_line(exc)}; add its folder to PYTHONPATH or install it"
        ) from None
    except Exception as exc:
        raise TaskError(f"module {module!r} failed to import: {_one_line(exc)}") from None


#: modules loaded for ``MODULE:NAME`` in this process
_modules_loaded: set[str] = set()


def _load_module(module: str) -> None:
    """Import `module` for ``MODULE:NAME`` and register its tasks (once)."""
    if module in _modules_loaded:
        return
    distribution, version = _distribution_of(module)
    source = TaskSource("module", module, distribution, version)
    try:
        with _registering(source):
            obj = _import_module(module)
            _register_checked(_tasks_of(obj, f"module {module}"), source, f"module {module}")
    except TaskError:
        raise
    except Exception as exc:
        raise TaskError(f"module {module!r} failed to import: {_one_line(exc)}") from None
    _modules_loaded.add(module)


def register(name: str, factory: Callable[[], Task] | str, *, tags: Iterable[str] = ()) -> TaskSpec:
    """Make `factory` (a callable or "module:attribute") available as `make(name)`, with
    `tags` for the presets (see the module docstring). A name is registered once. Called
    while a plugin or module is imported, the task's source is that plugin's."""
    _load_builtins()
    if _loading:
        source = _loading[-1]
    else:
        module = factory.partition(":")[0] if isinstance(factory, str) else _module(factory)
        distribution, version = _distribution_of(module) if module else (None, None)
        source = TaskSource("registered", module, distribution, version)
    spec = TaskSpec(name, factory, frozenset(tags), source)
    _add(spec)
    return spec


def _module(factory: Any) -> str | None:
    module = getattr(factory, "__module__", None)
    return module if isinstance(module, str) else None


def names(*tags: str) -> list[str]:
    """Names of the registered tasks, sorted; with `tags`, those that have every tag, in
    registration order (the built-in tasks in the paper's column order)."""
    _load_builtins()
    if not tags:
        return sorted(_REGISTRY)
    return [name for name, spec in _REGISTRY.items() if spec.tags.issuperset(tags)]


def split_reference(reference: str) -> tuple[str | None, str]:
    """ "my_tasks:throw-gc" -> ("my_tasks", "throw-gc"); "slide" -> (None, "slide")."""
    module, colon, name = str(reference).strip().rpartition(":")
    return (module.strip() or None, name.strip()) if colon else (None, name.strip())


def spec(reference: str) -> TaskSpec:
    """The registration of a task name, or of "MODULE:NAME" (the module imported first);
    an unknown name lists the known ones and the plugins that failed to load."""
    _load_builtins()
    module, name = split_reference(reference)
    if module is not None:
        _load_module(module)
    try:
        return _REGISTRY[name]
    except KeyError:
        pass
    if module is not None:
        theirs = [n for n, s in _REGISTRY.items() if s.source.module == module]
        raise TaskError(
            f"module {module!r} registers no task {name!r}; it registers: "
            f"{', '.join(theirs) or 'none (no TASKS tuple, no register call)'}"
        )
    failed = "".join(f"; {f.message}" for f in _FAILURES)
    raise TaskError(
        f"unknown task {name!r}; known tasks: {', '.join(names())}{failed} (a task of your "
        "own: install its plugin, or give it as MODULE:NAME with MODULE on the Python path)"
    )


def make(reference: str) -> Task:
    """Build the task registered under a name or "MODULE:NAME"; an unknown name lists the
    known ones."""
    return spec(reference).build()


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
    if isinstance(task, str):
        name, built = split_reference(task)[1], make(task)
    else:
        name, built = task.name, task
    parts = [p.upper() if p == "gc" else p[:1].upper() + p[1:] for p in name.split("-")]
    return f"icpi/{''.join(parts)}-v{version_number(built)}"
