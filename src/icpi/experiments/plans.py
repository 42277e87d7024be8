"""What a benchmark runs: tasks, their datasets and methods, built through the registries.

A :class:`TaskPlan` is one task with its dataset (if any) and its methods, each under the key
(method name, model spec): a method that queries a language model appears once per model
(paper Sec. 5.2 compares models), any other method once with model None. A benchmark is a
list of plans. :func:`build_plans` builds that list from registry names (refusing unknown or
repeated names by name) and :func:`check_request` refuses a bad N, K, evaluation seeds that a
dataset was built from, and evaluation instances that pose the same task as a training
instance of the dataset (:func:`held_out_conflicts`: the same hidden parameters and goal,
``TaskInstance.task_parameters``, under other seeds).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from icpi.data.dataset import ImprovementDataset
from icpi.errors import InputError
from icpi.methods.base import Method
from icpi.tasks.base import SAME_TASK_TOLERANCE, Task, TaskError, same_task
from icpi.tasks.registry import TaskSource

#: (method registry name, model spec or None): one method of a plan
MethodKey = tuple[str, "str | None"]
#: the most held-out instances one run may hold (``--instances``; the paper uses 100): each
#: is an episode per method, listed in config.json
MAX_INSTANCES = 100_000


class RunnerError(InputError):
    """A benchmark request that cannot be run as asked (bad seeds, mismatched folder...)."""


@dataclass
class TaskPlan:
    """One task of a benchmark, its dataset (if any) and its methods.

    `methods` maps (method name, model spec) to the method built with that model; a plain
    method name as key stands for (name, None) for a method that queries no model, and for
    (name, the one model of `models`) for one that does. `models` lists the model specs of
    the run (in the order given; a model found only in the keys is added). `options` holds
    the registry options each method was built with (method name -> {option: value}).
    """

    task: Task
    methods: dict[Any, Method]
    dataset: ImprovementDataset | None = None
    #: the file the dataset was read from (its sha256 goes into config.json)
    dataset_file: Path | None = None
    models: tuple[str, ...] = ()
    options: dict[str, dict[str, Any]] = field(default_factory=dict)
    #: model spec -> the model object its methods were built with (filled by build_plans)
    language_models: dict[str, Any] = field(default_factory=dict)
    #: keyword options of ``icpi.llm.make_model`` every model was built with (constrain, ...)
    model_options: dict[str, Any] = field(default_factory=dict)
    #: the start policy of every episode when the run gives one (``--theta0``; None: the task's
    #: own ``theta_0``, the centre of its bounds for the shipped tasks). The plan's task then
    #: starts from it (its ``theta_0`` is set), and config.json records it
    theta_0: np.ndarray | None = None
    #: where the task came from (`icpi.tasks.TaskSource`; config.json's ``task_sources``)
    source: TaskSource | None = None

    def __post_init__(self) -> None:
        if self.theta_0 is not None:
            self.theta_0 = check_start(self.task, self.theta_0)
            self.task.theta_0 = self.theta_0
        models = list(dict.fromkeys(self.models))
        normalised: dict[MethodKey, Method] = {}
        for key, method in self.methods.items():
            name, model = key if isinstance(key, tuple) else (key, None)
            if method.uses_llm:
                if model is None:
                    if len(models) != 1:
                        raise RunnerError(
                            f"method {name!r} of task {self.task.name!r} queries a language "
                            f"model: key it as ({name!r}, MODEL) or give the plan exactly one "
                            f"model (it has {models})"
                        )
                    model = models[0]
                elif model not in models:
                    models.append(model)
            else:
                model = None
            if (name, model) in normalised:
                raise RunnerError(f"method {name!r} with model {model!r} is planned twice")
            normalised[(name, model)] = method
        self.methods = normalised
        self.models = tuple(models)

    @property
    def method_names(self) -> list[str]:
        """The plan's method names, each once, in order."""
        return list(dict.fromkeys(name for name, _ in self.methods))


def check_start(task: Task, theta: object) -> np.ndarray:
    """A start policy for `task`: its number of finite values, inside the bounds (a start is
    executed as given, so one outside the bounds is refused, not clipped)."""
    space = task.space
    try:
        values = np.asarray(theta, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        values = np.array([np.nan])
    if values.size != space.dim or not np.all(np.isfinite(values)):
        raise RunnerError(
            f"the start policy of task {task.name!r} must be {space.dim} finite numbers "
            f"{space.names}, got {theta!r}"
        )
    if np.any(values < space.low) or np.any(values > space.high):
        raise RunnerError(
            f"the start policy {values.tolist()} of task {task.name!r} lies outside its bounds "
            f"({space.describe()}); give one inside them"
        )
    return values


def check_request(plans: Sequence[TaskPlan], instances: Sequence[int], iterations: int) -> None:
    """Refuse bad N, K, evaluation seeds that the dataset was built from, and evaluation
    instances that are the same task as a training instance of the dataset under another
    seed (`held_out_conflicts`). `instances` may be a range: nothing is listed, ``--dry-run``
    and a run check alike."""
    if not plans:
        raise RunnerError("no task to run; give at least one task")
    if isinstance(iterations, bool) or not isinstance(iterations, (int, np.integer)):
        raise RunnerError(f"iterations must be an integer >= 1, got {iterations!r}")
    if iterations < 1:
        raise RunnerError(f"iterations must be >= 1, got {iterations}")
    if len(instances) == 0:
        raise RunnerError("instances must hold at least one seed")
    if len(instances) > MAX_INSTANCES:
        raise RunnerError(
            f"--instances {len(instances)} is more than the {MAX_INSTANCES:,} held-out "
            "instances one run may hold"
        )
    if isinstance(instances, range):  # distinct integers; only the first may be negative
        if instances.step != 1 or instances.start < 0:
            raise RunnerError(f"instance seeds must be non-negative integers, got {instances}")
        members: range | set[int] = instances
    else:
        for seed in instances:
            if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
                raise RunnerError(f"instance seeds must be non-negative integers, got {seed!r}")
        members = {int(s) for s in instances}
        if len(members) != len(instances):
            raise RunnerError(f"instance seeds must be distinct, got {list(instances)[:20]}")
    for plan in plans:
        if not plan.methods:
            raise RunnerError(f"no method to run on task {plan.task.name!r}")
        if plan.dataset is None:
            continue
        overlap = sorted(s for s in plan.dataset.training_seeds if s in members)
        if overlap:
            shown = ", ".join(map(str, overlap[:10])) + (" ..." if len(overlap) > 10 else "")
            free = max(plan.dataset.training_seeds) + 1
            raise RunnerError(
                f"evaluation seeds {shown} of task {plan.task.name!r} are training instances "
                f"of its dataset ({len(plan.dataset.training_seeds)} training seeds, "
                f"{min(plan.dataset.training_seeds)}..{max(plan.dataset.training_seeds)}); "
                f"held-out instances must not be in the dataset: choose other seeds, e.g. "
                f"starting at {free}"
            )
        conflicts = held_out_conflicts(plan.task, plan.dataset, instances)
        if conflicts:
            held, trained = conflicts[0]
            instance = plan.task.sample(held)
            shown = ", ".join(f"{k}={v:g}" for k, v in instance.tau.items()) or (
                f"goal {instance.goal.tolist()}"
            )
            more = f" (and {len(conflicts) - 1} more)" if len(conflicts) > 1 else ""
            source = f" ({plan.dataset_file})" if plan.dataset_file else ""
            raise RunnerError(
                f"held-out instance {held} of task {plan.task.name!r} is the same task as "
                f"training instance {trained} of its dataset{source}: {shown}{more}; a "
                "held-out instance must be a task the dataset was not built from: choose other "
                "seeds or another dataset"
            )


def training_tasks(task: Task, dataset: ImprovementDataset) -> list[tuple[int, dict[str, float]]]:
    """(seed, task parameters) of every training instance `dataset` was built from.

    A training instance is ``task.sample(seed)``; where the dataset records another goal for
    the seed (a hindsight dataset takes a guide's outcome as its goal), it is the instance with
    that goal, ``task.instance(goal, seed=seed)``.
    """
    found: list[tuple[int, dict[str, float]]] = []
    seeds = dataset.instance_seed
    for seed in sorted(dataset.training_seeds):
        instance = task.sample(seed)
        for goal in np.unique(dataset.goal[seeds == seed], axis=0):
            if instance.goal is not None and _close(instance.goal, goal):
                found.append((seed, instance.task_parameters()))
                continue
            try:
                relabelled = task.instance(goal, seed=seed)
            except TaskError as error:
                raise RunnerError(
                    f"the dataset of task {task.name!r} records goal {goal.tolist()} for training "
                    f"seed {seed}, but task.sample({seed}) has goal {instance.goal} and the task "
                    f"cannot build an instance with a given goal (task.instance(goal, seed=...)): "
                    f"{error}"
                ) from error
            found.append((seed, relabelled.task_parameters()))
    return found


def held_out_conflicts(
    task: Task, dataset: ImprovementDataset, instances: Iterable[int]
) -> list[tuple[int, int]]:
    """(held-out seed, training seed) for every held-out instance among `instances` that is
    the same task (``same_task`` of their ``task_parameters``) as a training instance of
    `dataset`, in the order of `instances`."""
    trained = training_tasks(task, dataset)
    conflicts = []
    for seed in instances:
        params = task.sample(int(seed)).task_parameters()
        for training_seed, training in trained:
            if same_task(params, training):
                conflicts.append((int(seed), training_seed))
                break
    return conflicts


def _close(a: np.ndarray, b: np.ndarray) -> bool:
    a, b = np.asarray(a, dtype=float).reshape(-1), np.asarray(b, dtype=float).reshape(-1)
    if a.shape != b.shape:
        return False
    scale = np.maximum(1.0, np.maximum(np.abs(a), np.abs(b)))
    return bool(np.all(np.abs(a - b) <= SAME_TASK_TOLERANCE * scale))


@dataclass(frozen=True)
class PlanRequest:
    """The arguments of :func:`build_plans` as plain values: calling it builds the plans.

    The plans are built once per process: calling it again returns the same plans. It
    pickles without them, so a worker process or a Ray task builds its own from it (loading
    tasks, datasets and models once there). `tasks` are task references as ``make`` takes
    them (a name, or "MODULE:NAME" for a task of a module on the path), so a fresh interpreter
    finds a plugin's or a module's task as this one did.
    """

    tasks: tuple[str, ...]
    methods: tuple[str, ...] | None = None
    models: tuple[str, ...] = ("embedded",)
    dataset_files: tuple[str, ...] = ()
    options: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    model_options: Mapping[str, Any] = field(default_factory=dict)
    #: task -> start policy (`build_plans`' `theta_0`)
    theta_0: Mapping[str, Sequence[float]] = field(default_factory=dict)
    _built: list[TaskPlan] | None = field(default=None, init=False, repr=False, compare=False)

    def __call__(self) -> list[TaskPlan]:
        if self._built is None:
            built = build_plans(
                self.tasks,
                self.methods,
                models=self.models,
                dataset_files=self.dataset_files,
                options=self.options,
                model_options=self.model_options,
                theta_0=self.theta_0,
            )
            object.__setattr__(self, "_built", built)
        return list(self._built)

    def __getstate__(self) -> dict[str, Any]:
        return {k: v for k, v in self.__dict__.items() if k != "_built"} | {"_built": None}


def build_plans(
    tasks: Iterable[str],
    methods: Iterable[str] | None,
    *,
    models: Sequence[str] = ("embedded",),
    dataset_files: Iterable[str | Path] = (),
    options: Mapping[str, Mapping[str, Any]] | None = None,
    model_options: Mapping[str, Any] | None = None,
    theta_0: Mapping[str, Sequence[float]] | None = None,
) -> list[TaskPlan]:
    """Build tasks, datasets and methods through the registries.

    `methods` None means every registered method. Every method that queries a language model
    is built once per spec of `models` (each a :class:`~icpi.llm.lazy.LazyModel`,
    one per spec shared by all tasks, so a model loads once, on its first query). A dataset
    file is used for the task it was built for; a task without one uses its shipped dataset
    when there is one, else none (a method that needs one then refuses by name). `options`
    (method name -> {option: value}, e.g. from ``icpi.methods.parse_options``) go to the
    registry's ``make``; the plans record every option of each method, defaults included.
    `model_options` are ``icpi.llm.make_model``'s keywords for every model (``constrain``,
    ``cache``, ``timeout``, ``retries``). `theta_0` (task -> start policy) replaces the start
    of the tasks it names (`TaskPlan.theta_0`; a start equal to the task's own is no change).
    """
    import icpi.methods as method_registry
    import icpi.tasks as task_registry
    from icpi.data import dataset as data
    from icpi.llm.lazy import LazyModel

    references = [str(t).strip() for t in tasks]
    if not references:
        raise RunnerError(f"no task given; known tasks: {', '.join(task_registry.names())}")
    specs_by_name = {}
    for reference in references:
        entry = task_registry.spec(reference)  # refuses an unknown task, listing the known ones
        if entry.name in specs_by_name:
            raise RunnerError(f"a task is given twice: {references}")
        specs_by_name[entry.name] = entry
    task_names = list(specs_by_name)
    if not hasattr(method_registry, "make"):
        raise RunnerError("the method registry icpi.methods is not available in this install")
    known_methods = list(method_registry.names())
    method_names = known_methods if methods is None else list(methods)
    for name in method_names:
        if name not in known_methods:
            raise RunnerError(f"unknown method {name!r}; known methods: {', '.join(known_methods)}")
    if not method_names:
        raise RunnerError(f"no method given; known methods: {', '.join(known_methods)}")
    if len(set(method_names)) != len(method_names):
        raise RunnerError(f"a method is given twice: {method_names}")
    specs = [str(m).strip() for m in models]
    if any(not m for m in specs):
        raise RunnerError(f"a model spec is empty: {list(models)}")
    if len(set(specs)) != len(specs):
        raise RunnerError(f"a model is given twice: {specs}")
    options = {m: dict(v) for m, v in (options or {}).items()}
    for name in options:
        if name not in method_names:
            raise RunnerError(
                f"options given for method {name!r}, which is not run ({', '.join(method_names)})"
            )
    options = {m: _resolved_options(method_registry, m, options.get(m, {})) for m in method_names}

    explicit: dict[str, Path] = {}
    for file in dataset_files:
        path = Path(file).expanduser().resolve()
        found = data.load(path)
        if found.task not in task_names:
            raise RunnerError(
                f"dataset {path} is for task {found.task!r}, which is not among the tasks "
                f"run ({', '.join(task_names)})"
            )
        if found.task in explicit:
            raise RunnerError(f"two datasets given for task {found.task!r}")
        explicit[found.task] = path

    starts = dict(theta_0 or {})
    for name in starts:
        if name not in task_names:
            raise RunnerError(
                f"a start policy is given for task {name!r}, which is not run "
                f"({', '.join(task_names)})"
            )

    model_options = dict(model_options or {})
    lazy = {spec: LazyModel(spec, options=model_options) for spec in specs}
    plans = []
    for name in task_names:
        task = specs_by_name[name].build()
        path = explicit.get(name) or data.default_path(name)
        dataset = data.load_for(name, str(task.version), path) if path is not None else None
        start = None
        if name in starts:
            start = check_start(task, starts[name])
            if np.array_equal(start, np.asarray(task.theta_0, dtype=float)):
                start = None  # the task's own start: nothing to record
        built = _build_methods(method_registry, task, dataset, method_names, lazy, options)
        plans.append(
            TaskPlan(
                task=task,
                methods=built,
                dataset=dataset,
                dataset_file=path,
                models=tuple(specs),
                options={m: dict(v) for m, v in options.items() if v},
                language_models={spec: lazy[spec] for spec in specs},
                model_options=model_options,
                theta_0=start,
                source=specs_by_name[name].source,
            )
        )
    return plans


def _build_methods(
    registry: Any,
    task: Task,
    dataset: ImprovementDataset | None,
    method_names: Sequence[str],
    models: Mapping[str, Any],
    options: Mapping[str, Mapping[str, Any]],
) -> dict[MethodKey, Method]:
    """Every method for `task`: once per model (specs -> models) if it queries one."""
    specs = list(models)
    built: dict[MethodKey, Method] = {}
    for method in method_names:
        kwargs = dict(options.get(method, {}))

        def make(spec: str | None, method: str = method, kwargs: dict = kwargs) -> Method:
            model = models[spec] if spec is not None else None
            return registry.make(method, task, dataset=dataset, model=model, **kwargs)

        queries = _uses_llm(registry, method)
        first = None
        if queries is None:  # a registry that cannot say: build it once to find out
            first = make(specs[0] if specs else None)
            queries = first.uses_llm
        if not queries:
            built[(method, None)] = first if first is not None else make(None)
            continue
        if not specs:
            raise RunnerError(
                f"method {method!r} queries a language model; give at least one model"
            )
        for i, spec in enumerate(specs):
            built[(method, spec)] = first if (i == 0 and first is not None) else make(spec)
    return built


def _resolved_options(registry: Any, name: str, given: Mapping[str, Any]) -> dict[str, Any]:
    """Every option of method `name`, the given ones checked and the others at their
    defaults (what the method is built with, and so what config.json records)."""
    try:
        entry = registry.spec(name)
    except (AttributeError, InputError):
        return dict(given)
    resolve = getattr(entry, "resolve_options", None)
    return resolve(given) if resolve is not None else dict(given)


def _uses_llm(registry: Any, name: str) -> bool | None:
    """Whether the registered method `name` queries a language model (None: unknown)."""
    try:
        return bool(registry.uses_llm(name))
    except (AttributeError, InputError):
        return None


def models_in_use(plans: Sequence[TaskPlan]) -> list[Any]:
    """The model objects (one per spec) that some planned method queries, in order."""
    found: dict[str, Any] = {}
    for plan in plans:
        for _, spec in plan.methods:
            if spec is not None and spec in plan.language_models:
                found.setdefault(spec, plan.language_models[spec])
    return list(found.values())


def uses_llm(plans: Sequence[TaskPlan]) -> bool:
    """True when a method of the plans queries a language model."""
    return any(m.uses_llm for plan in plans for m in plan.methods.values())
