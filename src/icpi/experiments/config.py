"""The config of a run: what was asked for, and whether a folder may be resumed with it.

:func:`make_config` writes down everything that determines a run's records (tasks, their
versions and where they came from, methods, models, method options, start policies given,
seeds, K, the sha256 and absolute path of every dataset file);
:func:`prepare_folder` creates a run folder with it, or checks that an existing folder was
started with the same config and names the keys that differ otherwise. The file itself is
read and written by :mod:`icpi.experiments.store`.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping, Sequence
from importlib import metadata
from pathlib import Path
from typing import Any

from icpi.errors import storage_error
from icpi.experiments.plans import RunnerError, TaskPlan
from icpi.experiments.store import (
    COMPARED_WHEN_RECORDED,
    FORMAT,
    INFORMATIVE_CONFIG_KEYS,
    RESULTS_FILE,
    read_config,
    to_jsonable,
    utc_now,
    write_config,
)


def icpi_version() -> str:
    try:
        return metadata.version("icpi")
    except metadata.PackageNotFoundError:  # pragma: no cover - source tree without install
        return "unknown"


def file_sha256(path: str | Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()


def make_config(
    plans: Sequence[TaskPlan], instances: Sequence[int], iterations: int
) -> dict[str, Any]:
    """The config.json of a run: everything that must match for a resume to be valid
    (format: :data:`icpi.experiments.store.CONFIG_SCHEMA`)."""
    methods: list[str] = []
    models: list[str] = []
    options: dict[str, dict[str, Any]] = {}
    for plan in plans:
        methods.extend(m for m in plan.method_names if m not in methods)
        models.extend(m for m in plan.models if m not in models)
        for method, values in plan.options.items():
            options.setdefault(method, {}).update(values)
    datasets: dict[str, Any] = {}
    for plan in plans:
        if plan.dataset is None:
            datasets[plan.task.name] = None
        else:
            datasets[plan.task.name] = {
                "sha256": file_sha256(plan.dataset_file) if plan.dataset_file else None,
                "examples": len(plan.dataset),
                "training_instances": len(plan.dataset.training_seeds),
            }
    return {
        "tasks": [plan.task.name for plan in plans],
        "task_versions": {plan.task.name: str(plan.task.version) for plan in plans},
        "methods": methods,
        "models": models,
        "options": options,
        "constrain": _constrain(plans),
        "system": _shared_option(plans, "system", None),
        "omit_params": sorted(_shared_option(plans, "omit", ()) or ()),
        "theta_0": {
            plan.task.name: [float(v) for v in plan.theta_0]
            for plan in plans
            if plan.theta_0 is not None
        },
        "instances": [int(s) for s in instances],
        "iterations": int(iterations),
        "icpi_version": icpi_version(),
        "datasets": datasets,
        "dataset_files": {
            plan.task.name: str(Path(plan.dataset_file).resolve()) if plan.dataset_file else None
            for plan in plans
        },
        "task_sources": {
            plan.task.name: plan.source.as_json() if plan.source is not None else None
            for plan in plans
        },
        "cost_units": {plan.task.name: str(plan.task.cost_unit) for plan in plans},
        "cache": _cache_dir(plans),
        "created": utc_now(),
        "format": FORMAT,
    }


def _cache_dir(plans: Sequence[TaskPlan]) -> str | None:
    """The response cache directory the run's models use (None: no model, or no cache)."""
    from icpi.llm import default_cache_dir

    if not any(m.uses_llm for p in plans for m in p.methods.values()):
        return None
    option = next((p.model_options.get("cache") for p in plans if p.model_options), None)
    if option is False or option is None:
        return None
    return str(default_cache_dir() if option is True else Path(option))


def _constrain(plans: Sequence[TaskPlan]) -> str:
    """The run's ``--constrain`` (``make_model``'s default when the plans do not say);
    "off" when no method queries a model (nothing to constrain)."""
    from icpi.llm import DEFAULT_CONSTRAIN

    if not any(m.uses_llm for p in plans for m in p.methods.values()):
        return "off"
    values = {str(p.model_options.get("constrain", DEFAULT_CONSTRAIN)) for p in plans}
    if len(values) != 1:
        raise RunnerError(f"the plans of one run disagree on constrain: {sorted(values)}")
    return values.pop()


def _shared_option(plans: Sequence[TaskPlan], name: str, default: Any) -> Any:
    """A ``make_model`` option every plan shares (`default` when none gives it)."""
    values = {
        repr(p.model_options.get(name, default)): p.model_options.get(name, default) for p in plans
    }
    if len(values) > 1:
        raise RunnerError(f"the plans of one run disagree on {name}: {sorted(values)}")
    value = next(iter(values.values()), default)
    return list(value) if isinstance(value, tuple | list | set | frozenset) else value


def config_differences(old: Mapping[str, Any], new: Mapping[str, Any]) -> list[str]:
    """Keys whose values differ between two configs (ignoring informative-only keys, and
    keys that `old` was written before: `COMPARED_WHEN_RECORDED`)."""
    old_j, new_j = to_jsonable(old), to_jsonable(new)
    keys = (set(old_j) | set(new_j)) - INFORMATIVE_CONFIG_KEYS
    keys -= {k for k in COMPARED_WHEN_RECORDED if k not in old_j}
    return sorted(k for k in keys if old_j.get(k) != new_j.get(k))


def task_reference(name: str, source: Mapping[str, Any] | None) -> str:
    """What `icpi.tasks.make` takes to find a run's task again from its recorded source
    (config.json's ``task_sources``): "MODULE:NAME" for a task of a module named on the
    command line, else the name (built-in and plugin tasks are registered by name in every
    process)."""
    if source and source.get("kind") == "module" and source.get("module"):
        return f"{source['module']}:{name}"
    return name


def task_references(config: Mapping[str, Any]) -> dict[str, str]:
    """Task name -> `task_reference` of every task of a run's config."""
    sources = config.get("task_sources") or {}
    return {name: task_reference(name, sources.get(name)) for name in config["tasks"]}


def _short(value: Any, limit: int = 120) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 5] + " ...]"


def prepare_folder(out: str | Path, config: Mapping[str, Any]) -> Path:
    """Create the run folder and its config, or check that an existing one matches."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise RunnerError(f"--out {out} exists and is not a folder")
    old = read_config(out) if out.is_dir() else None
    if old is None:
        if out.is_dir() and (out / RESULTS_FILE).exists():
            raise RunnerError(
                f"{out} holds {RESULTS_FILE} but no config.json; refusing to append to results "
                "of unknown settings; choose another --out"
            )
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise storage_error(exc, out, "nothing was written") from None
        write_config(out, config)
        return out
    differing = config_differences(old, config)
    if differing:
        details = "; ".join(
            f"{key}: folder has {_short(old.get(key))}, now {_short(config.get(key))}"
            for key in differing
        )
        raise RunnerError(
            f"cannot resume into {out}: its config differs in {', '.join(differing)} "
            f"({details}); rerun with the same settings or choose another --out"
        )
    return out
