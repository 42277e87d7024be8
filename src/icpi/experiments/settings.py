"""What a benchmark is asked to run, resolved from command-line values into plain data.

`resolve_benchmark` merges, in this order of precedence, what was given, a preset's values
(:mod:`icpi.experiments.presets`) and the defaults (`DEFAULT_INSTANCES`,
`DEFAULT_ITERATIONS`, `DEFAULT_MODEL`); given neither tasks nor a preset, it resumes the run
folder ``--out`` with the folder's own settings (config.json), any value given beside them
having to agree; `model_options` checks the language models' options. `attach_executors`
gives the real systems of a run their executor and refuses what cannot run on one robot;
`parse_theta` reads a policy given as text, `parse_starts` the start policies of
``--theta0``.
Every refusal is an :class:`~icpi.errors.InputError` naming the bad value, as the command
line prints it.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from icpi.errors import InputError
from icpi.experiments import presets
from icpi.experiments.config import file_sha256, task_references
from icpi.experiments.plans import MAX_INSTANCES, PlanRequest
from icpi.experiments.pools import Pool, SerialPool
from icpi.experiments.store import read_config
from icpi.tasks.base import Task

#: held-out instances N, iterations K and the model, when neither they nor a preset are given
DEFAULT_INSTANCES = 3
DEFAULT_ITERATIONS = 10
DEFAULT_MODEL = "embedded"


def check_count(option: str, value: int | None, least: int) -> None:
    """Refuse a count below `least` (None: not given), naming the option."""
    if value is not None and value < least:
        raise InputError(f"{option} must be an integer >= {least}, got {value}")


def parse_theta(text: str) -> list[float]:
    """ "0.1,0.3,0.6" (``--theta``) -> [0.1, 0.3, 0.6]; InputError naming the bad value
    otherwise."""
    values = []
    for part in text.split(","):
        try:
            values.append(float(part))
        except ValueError:
            raise InputError(
                f"--theta must be comma-separated numbers such as 0.0,0.3,0.6; "
                f"{part.strip()!r} in {text!r} is not a number"
            ) from None
    return values


def parse_starts(texts: Sequence[str], tasks: Sequence[str]) -> dict[str, list[float]]:
    """``--theta0`` texts -> task -> start policy: ``TASK=V1,V2,V3`` for that task, or
    ``V1,V2,V3`` for every task of the run (`tasks`); a task given twice is refused."""
    starts: dict[str, list[float]] = {}
    for text in texts:
        name, sep, values = str(text).rpartition("=")
        targets = [name.strip()] if sep else list(tasks)
        if sep and not name.strip():
            raise InputError(f"--theta0 {text!r}: give TASK=V1,V2,V3 or V1,V2,V3")
        theta = [float(v) for v in _theta0_values(values, text)]
        for task in targets:
            if task in starts:
                raise InputError(f"--theta0 gives task {task!r} two start policies")
            starts[task] = theta
    return starts


def _theta0_values(values: str, text: str) -> list[float]:
    try:
        return parse_theta(values)
    except InputError:
        raise InputError(
            f"--theta0 must be V1,V2,V3 (every task of the run) or TASK=V1,V2,V3, numbers "
            f"separated by commas, e.g. slide=0.0,0.35,0.78; got {text!r}"
        ) from None


@dataclass(frozen=True)
class BenchmarkSettings:
    """A benchmark's resolved settings (what `PlanRequest` and `run_benchmark` take)."""

    tasks: tuple[str, ...]
    #: None: every registered method
    methods: tuple[str, ...] | None
    #: the held-out instances' seeds: a range (``--first-instance``, ``--instances``) or the
    #: resumed run's
    seeds: Sequence[int]
    iterations: int
    models: tuple[str, ...]
    #: method name -> {option: value}, parsed (or the resumed run's)
    options: Mapping[str, Mapping[str, Any]]
    #: ``--constrain`` as given or resumed (None: the default)
    constrain: str | None
    datasets: tuple[Path, ...]
    #: `icpi.llm.make_model`'s keywords for every model (`model_options`)
    model_options: Mapping[str, Any] = field(default_factory=dict)
    #: the run folder whose settings these are (resumed), else None
    resumed: Path | None = None
    #: task -> start policy (``--theta0``, or the resumed run's); a task not named starts from
    #: its own ``theta_0``
    theta_0: Mapping[str, Sequence[float]] = field(default_factory=dict)

    def describe(self, method_names: Sequence[str], pool: Pool, folder: Path) -> str:
        """The line a benchmark starts with: what it runs, how and where."""
        seeds = self.seeds
        return (
            f"benchmark: tasks {', '.join(self.tasks)}; methods {', '.join(method_names)}; "
            f"instances {seeds[0]}..{seeds[-1]}; K={self.iterations}; models "
            f"{', '.join(self.models)}; {pool.describe()}; folder {folder}"
        )

    def plan_request(self) -> PlanRequest:
        """The plans of these settings (built when it is called)."""
        return PlanRequest(
            tasks=self.tasks,
            methods=self.methods,
            models=self.models,
            dataset_files=tuple(str(p) for p in self.datasets),
            options=self.options,
            model_options=self.model_options,
            theta_0=self.theta_0,
        )


def resolve_benchmark(
    *,
    tasks: Sequence[str] | None = None,
    methods: Sequence[str] | None = None,
    instances: int | None = None,
    first_instance: int = 0,
    iterations: int | None = None,
    models: Sequence[str] = (),
    options: Sequence[str] = (),
    out: Path | None = None,
    preset: str | None = None,
    datasets: Sequence[Path] = (),
    constrain: str | None = None,
    cache: Path | None = None,
    no_cache: bool = False,
    request_timeout: float | None = None,
    request_retries: int | None = None,
    system: str | None = None,
    omit_params: Sequence[str] = (),
    theta_0: Sequence[str] = (),
    notify: Callable[[str], None] = lambda message: None,
) -> BenchmarkSettings:
    """The settings of ``icpi benchmark`` from its options (`options`: the ``--option``
    texts; `theta_0`: the ``--theta0`` texts, `parse_starts`; the models' options as
    `model_options` takes them). A preset's method options apply under the ``--option``
    ones (`Preset.options_for`). `notify` is told, as it happens, that a folder is resumed
    with its settings."""
    import icpi.methods
    import icpi.tasks

    check_count("--instances", instances, 1)
    check_count("--iterations", iterations, 1)
    check_count("--first-instance", first_instance, 0)
    if instances is not None and instances > MAX_INSTANCES:
        raise InputError(
            f"--instances {instances} is more than the {MAX_INSTANCES:,} held-out instances "
            "one run may hold"
        )

    method_names = list(methods) if methods else None
    task_names = list(tasks) if tasks else None
    datasets, models = list(datasets), list(models)
    parsed: Mapping[str, Any] | None = None
    seeds: list[int] | None = None
    resumed = None
    chosen: presets.Preset | None = None
    starts: Mapping[str, Sequence[float]] | None = None
    if task_names is None and preset is None:
        previous = read_config(out) if out is not None and out.is_dir() else None
        if previous is None:
            raise InputError(
                "give --task TASK (known: " + ", ".join(icpi.tasks.names()) + ") or "
                f"--preset ({' | '.join(presets.names())}), or --out DIR of a run to resume"
            )
        # resume with the folder's own settings; any option given must match them
        task_names = list(task_references(previous).values())
        method_names = method_names or list(previous["methods"])
        seeds = [int(s) for s in previous["instances"]]
        iterations = iterations or int(previous["iterations"])
        models = models or list(previous["models"])
        parsed = previous["options"] if not options else None
        constrain = constrain or previous["constrain"]
        system = system if system is not None else previous["system"]
        omit_params = list(omit_params) or list(previous["omit_params"])
        starts = previous["theta_0"] if not theta_0 else None
        datasets = locate_datasets(previous, out, datasets)
        if instances is not None and instances != len(seeds):
            raise InputError(f"--instances {instances} differs from the run's {len(seeds)}")
        resumed = out
        notify(f"resuming {out} with its settings")
    elif preset is not None:
        chosen = presets.get(preset)
        task_names = task_names or chosen.resolve_tasks()
        instances = instances or chosen.instances
        iterations = iterations or chosen.iterations
        method_names = method_names or chosen.resolve_methods()
        models = models or list(chosen.models)
    instances = instances or DEFAULT_INSTANCES
    if seeds is None:  # a range: never a list built from the user's numbers
        seeds = range(first_instance, first_instance + instances)
    if parsed is None:
        run_methods = method_names if method_names is not None else icpi.methods.names()
        parsed = icpi.methods.parse_options(list(options), run_methods)
        if chosen is not None:
            parsed = chosen.options_for(run_methods, parsed)
    if starts is None:
        starts = parse_starts(theta_0, task_names)
    models = list(models or [DEFAULT_MODEL])
    llm = model_options(
        constrain, cache, no_cache, request_timeout, request_retries, system, omit_params
    )
    if system is not None and not any(_api(m) == "chat" for m in models):
        raise InputError(
            f"--system is the system message of chat models (openai:MODEL); none of the models "
            f"({', '.join(models)}) is asked through chat"
        )
    return BenchmarkSettings(
        tasks=tuple(task_names),
        methods=tuple(method_names) if method_names is not None else None,
        seeds=seeds if isinstance(seeds, range) else tuple(seeds),
        iterations=iterations or DEFAULT_ITERATIONS,
        models=tuple(models),
        options=parsed,
        constrain=constrain,
        datasets=tuple(datasets),
        model_options=llm,
        resumed=resumed,
        theta_0=dict(starts),
    )


def locate_datasets(
    config: Mapping[str, Any], folder: Path, given: Sequence[Path] = ()
) -> list[Path]:
    """The dataset files to resume run `folder` (its `config`) with, from any directory.

    A file given (``--dataset``) is used for its task; for every other task that had a
    dataset, the recorded path (absolute; a relative one, written before paths were recorded
    absolute, from the current directory, then beside the run folder), then the task's
    default datasets (`icpi.data.default_path`), are tried, and the first whose sha256 is the
    recorded one is used. None: an InputError that names the file, its sha256 and the
    ``--dataset`` to pass."""
    from icpi.data import load, shipped_path, user_path

    chosen = [Path(p) for p in given]
    covered = {load(path).task for path in chosen}
    files, recorded = config.get("dataset_files") or {}, config.get("datasets") or {}
    for task, entry in recorded.items():
        if entry is None or task in covered or not entry.get("sha256"):
            continue
        sha, path = entry["sha256"], files.get(task)
        candidates: list[Path] = []
        if path:
            path = Path(path)
            candidates += [path] if path.is_absolute() else [path, folder.parent / path,
                                                             folder / path]  # fmt: skip
        candidates += [shipped_path(task), user_path(task)]
        changed = []
        for candidate in dict.fromkeys(candidates):
            if candidate.is_file():
                if file_sha256(candidate) == sha:
                    chosen.append(candidate.resolve())
                    break
                changed.append(str(candidate))
        else:
            where = f" ({', '.join(changed)} exist but hold other content)" if changed else ""
            raise InputError(
                f"cannot resume {folder}: its task {task!r} used the dataset {path} (sha256 "
                f"{sha[:16]}..., {entry.get('examples')} examples), which is not there now"
                f"{where}; pass --dataset FILE with that file (the same content) to resume"
            )
    return chosen


def _api(spec: str) -> str | None:
    from icpi.llm import LLMError, spec_api

    try:
        return spec_api(spec)
    except LLMError:
        return None


def model_options(
    constrain: str | None,
    cache: Path | None,
    no_cache: bool,
    timeout: float | None,
    retries: int | None,
    system: str | None = None,
    omit: Sequence[str] = (),
) -> dict[str, Any]:
    """`icpi.llm.make_model`'s keywords from the benchmark's model options (``--system``:
    a chat system message; ``--omit-param``: request parameters never sent)."""
    from icpi.llm import CONSTRAIN_MODES, DEFAULT_CONSTRAIN, OMITTABLE

    constrain = constrain if constrain is not None else DEFAULT_CONSTRAIN
    if constrain not in CONSTRAIN_MODES:
        raise InputError(
            f"--constrain must be one of {', '.join(CONSTRAIN_MODES)}, got {constrain!r}"
        )
    if no_cache and cache is not None:
        raise InputError("give --cache DIR or --no-cache, not both")
    if timeout is not None and not timeout > 0:
        raise InputError(f"--request-timeout must be a positive number of seconds, got {timeout}")
    check_count("--request-retries", retries, 0)
    cache_option = False if no_cache else (cache or True)
    chosen: dict[str, Any] = {"constrain": constrain, "cache": cache_option}
    if timeout is not None:
        chosen["timeout"] = timeout
    if retries is not None:
        chosen["retries"] = retries
    unknown = sorted(set(omit) - set(OMITTABLE))
    if unknown:
        raise InputError(
            f"--omit-param {unknown[0]!r} is not a parameter icpi sends; it may leave out "
            f"{', '.join(OMITTABLE)}"
        )
    if system is not None:
        chosen["system"] = str(system)
    if omit:
        chosen["omit"] = tuple(sorted(set(omit)))
    return chosen


def attach_executors(
    tasks: Sequence[Task], spec: str | None, timeout_s: float | None, pool: Pool | None = None
) -> None:
    """Give every real task (``deterministic = False``) the executor named by ``--executor``;
    refuse an executor without a real task, a real task without an executor, and a real
    task's executor with episodes run at once (`pool` other than serial: one robot)."""
    real = [t for t in tasks if not t.deterministic]
    if spec is None:
        if real:
            raise InputError(
                f'task {real[0].name!r} runs on a real system: give --executor "COMMAND" '
                "(the command that executes a rollout, see `icpi.tasks.real.executor`) or "
                "--executor manual"
            )
        if timeout_s is not None:
            raise InputError("--executor-timeout needs --executor")
        return
    if not real:
        raise InputError(
            "--executor is for real tasks (deterministic = False: roll-gc-real, or your own, "
            f"docs/real-systems.md); {', '.join(t.name for t in tasks)} are simulated"
        )
    for task in real:
        task.attach(spec, timeout_s=timeout_s)
    if pool is not None and not isinstance(pool, SerialPool):
        raise InputError(
            "a real task (--executor) runs one episode at a time in this process, on one "
            "robot: drop --workers, --concurrency and --ray"
        )
