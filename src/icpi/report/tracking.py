"""A run logged to MLflow: ``icpi report RUN --mlflow [URI]`` (or ``icpi benchmark ... --mlflow``).

Optional: ``pip install 'icpi[mlflow]'`` (mlflow-skinny, the tracking client without the
server, and SQLAlchemy + Alembic for its SQLite store). Everything is written locally: no
network, no account.

Where. Without a URI, into ``./mlruns/``: the store ``mlruns/mlflow.db`` (SQLite) and the
artifacts under ``mlruns/artifacts/``. A plain directory is used the same way; a URI with a
scheme (``sqlite:///...``, ``http://host:5000``, ...) is handed to MLflow as it is. To browse a
local store: ``pip install mlflow`` (the full package, with the UI), then ``mlflow ui
--backend-store-uri sqlite:///mlruns/mlflow.db``.

What. One MLflow run per icpi run folder, in experiment ``icpi`` (named after the folder,
tagged with its path and icpi's version), holding

* params: the run's config (tasks, task versions, methods, models, instances, K, method
  options, dataset hashes, constrained decoding), one param per key (lists and objects as
  JSON);
* metrics: per table row and task, ``best_cost_mean/TASK/METHOD[/MODEL]`` (registry names,
  the model spec for LLM methods) at steps 0..K (the convergence plot's curve) and Table 1's
  ``final_mean/...``, ``final_std/...``, ``final_n/...``; the LLM
  counts (``llm_proposals``, ``llm_replies``, ``llm_cached_replies``, ``llm_model_calls``);
* a nested run per episode (``TASK METHOD [MODEL] #INSTANCE``) with its ``best_cost`` and
  ``cost`` at every iteration (step = iteration), its params and its status as a tag;
* artifacts: config.json and the report's files that exist in the report folder (tables,
  plots in any format, report.html).

Logging the same folder again makes a new MLflow run (earlier ones are kept). MLflow's usage
telemetry is switched off (``MLFLOW_DISABLE_TELEMETRY=true`` unless set otherwise). Metric names
keep letters, digits, ``_ - . /`` and spaces; any other character becomes ``_``.
"""

from __future__ import annotations

import json
import logging
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from urllib.parse import urlparse
from urllib.request import url2pathname

from icpi.errors import InputError
from icpi.experiments.store import CONFIG_FILE, group_episodes
from icpi.report.plot import convergence_curves
from icpi.report.summary import load_run, summarise_run

EXPERIMENT = "icpi"
DEFAULT_STORE = Path("mlruns")
#: MLflow's longest param value (characters)
PARAM_LIMIT = 6000
#: the report files logged as artifacts when present (plots in any of the formats)
ARTIFACTS = (
    "table.md", "table.csv", "table.tex", "table2.md", "table2.tex", "usage.md", "usage.csv",
    "report.html",
    *(f"{name}.{fmt}" for name in ("convergence", "convergence_log")
      for fmt in ("png", "pdf", "svg")),
)  # fmt: skip


class TrackingError(InputError):
    """MLflow is missing, or the store cannot be used."""


@dataclass(frozen=True)
class Logged:
    """Where a run was logged."""

    tracking_uri: str
    experiment_id: str
    run_id: str
    episodes: int
    artifacts: int

    @property
    def summary(self) -> str:
        return (
            f"MLflow: run {self.run_id} in experiment {EXPERIMENT!r} at {self.tracking_uri} "
            f"({self.episodes} episodes as nested runs, {self.artifacts} artifacts)"
        )


def _mlflow() -> Any:
    # MLflow 3 reports usage to its developers unless told not to: nothing leaves the machine
    os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")
    try:
        import mlflow
    except ImportError:
        raise TrackingError("--mlflow needs MLflow: pip install 'icpi[mlflow]'") from None
    return mlflow


def store_location(uri: str | Path | None) -> tuple[str, str | None]:
    """(tracking URI, artifact root or None) for `uri`: a local folder (default ./mlruns, or a
    ``file:`` URI) becomes its SQLite store and its artifacts folder; a URI with another scheme
    stays as it is."""
    text = "" if uri is None else str(uri).strip()
    if text.startswith("file:"):
        # MLflow refuses its file store now (maintenance mode): a file: URI is a local folder
        text = url2pathname(urlparse(text).path) or "."
    elif re.match(r"^[A-Za-z][A-Za-z0-9+.-]*:", text) and not re.match(r"^[A-Za-z]:[\\/]", text):
        return text, None
    folder = (Path(text) if text else DEFAULT_STORE).expanduser().resolve()
    folder.mkdir(parents=True, exist_ok=True)
    return f"sqlite:///{folder / 'mlflow.db'}", (folder / "artifacts").as_uri()


def metric_name(*parts: str) -> str:
    """MLflow-safe metric name of `parts` joined by "/"."""
    return "/".join(re.sub(r"[^\w.\- ]", "_", p) for p in parts)


def _param(value: Any) -> str:
    text = value if isinstance(value, str) else json.dumps(value, sort_keys=True)
    return text if len(text) <= PARAM_LIMIT else text[: PARAM_LIMIT - 4] + " ..."


def log_to_mlflow(
    results: str | Path, uri: str | Path | None = None, *, out: str | Path | None = None
) -> Logged:
    """Log a run folder to MLflow (module docstring); `out` is the folder holding the
    report's files when they were written elsewhere (``icpi report --out``)."""
    mlflow = _mlflow()
    # its INFO lines (creating the store's tables) say nothing the summary does not
    logging.getLogger("mlflow").setLevel(logging.WARNING)
    from mlflow.tracking import MlflowClient

    run = load_run(results)
    summary = summarise_run(run)
    tracking_uri, artifact_root = store_location(uri)
    try:
        return _log(MlflowClient(tracking_uri=tracking_uri), run, summary, artifact_root, out)
    except (mlflow.exceptions.MlflowException, OSError, *_store_errors()) as exc:
        message = " ".join(str(exc).split()) or type(exc).__name__
        raise TrackingError(f"MLflow store {tracking_uri} cannot be used: {message}") from None


def _store_errors() -> tuple[type[BaseException], ...]:
    """The errors of MLflow's SQL store (SQLAlchemy's), when it is installed."""
    try:
        from sqlalchemy.exc import SQLAlchemyError
    except ImportError:
        return ()
    return (SQLAlchemyError,)


def _log(client: Any, run: Any, summary: Any, artifact_root: str | None,
         out: str | Path | None) -> Logged:  # fmt: skip
    """Log `run` through `client` (`log_to_mlflow`, which turns MLflow's errors into one
    line)."""
    from mlflow.entities import Metric, Param, RunTag

    tracking_uri = client.tracking_uri
    experiment = client.get_experiment_by_name(EXPERIMENT)
    experiment_id = (
        experiment.experiment_id
        if experiment is not None
        else client.create_experiment(EXPERIMENT, artifact_location=artifact_root)
    )
    config = run.config or {}
    folder = run.folder.resolve()
    parent = client.create_run(
        experiment_id,
        run_name=run.folder.name,
        tags={"icpi.run_folder": str(folder), "icpi.version": str(config.get("icpi_version"))},
    )
    parent_id = parent.info.run_id
    params = [Param(k, _param(v)) for k, v in sorted(config.items()) if k != "created"]
    client.log_batch(parent_id, params=params)

    metrics = []
    for task in summary.tasks:
        for row in summary.rows:
            name = metric_name(task, row[0], *([row[1]] if row[1] is not None else []))
            stats = convergence_curves(summary, task, row)
            if stats is not None:
                for step, value in enumerate(stats[0]):
                    metrics.append(Metric(f"best_cost_mean/{name}", float(value), 0, step))
            cell = summary.cell(row, task)
            if cell is not None and cell.mean is not None:
                for key, value in (("final_mean", cell.mean), ("final_std", cell.std),
                                   ("final_n", cell.n)):  # fmt: skip
                    metrics.append(Metric(f"{key}/{name}", float(value), 0, 0))
    usage = summary.llm
    if usage.proposals:
        for key, value in (("llm_proposals", usage.proposals), ("llm_replies", usage.replies),
                           ("llm_cached_replies", usage.cached),
                           ("llm_model_calls", usage.model_calls)):  # fmt: skip
            metrics.append(Metric(key, float(value), 0, 0))
    for start in range(0, len(metrics), 1000):  # MLflow takes at most 1000 metrics a batch
        client.log_batch(parent_id, metrics=metrics[start : start + 1000])

    status = {(e.task, e.method, e.model, e.instance): e.status for e in summary.episodes}
    episodes = group_episodes(run.records)
    for key, records in episodes.items():
        task, method, model, instance = key
        label = f"{task} {method}{f' [{model}]' if model else ''} #{instance}"
        child = client.create_run(
            experiment_id,
            run_name=label,
            tags={"mlflow.parentRunId": parent_id, "icpi.status": status[key]},
        )
        steps = []
        for r in records:
            step = int(r["iteration"])
            if r.get("best_cost") is not None:
                steps.append(Metric("best_cost", float(r["best_cost"]), 0, step))
            if r.get("cost") is not None:
                steps.append(Metric("cost", float(r["cost"]), 0, step))
        tau = records[0].get("tau") or {}
        child_params = [Param("task", task), Param("method", method),
                        Param("model", str(model)), Param("instance", str(instance)),
                        *(Param(f"tau.{k}", repr(v)) for k, v in tau.items())]  # fmt: skip
        client.log_batch(child.info.run_id, metrics=steps, params=child_params,
                         tags=[RunTag("icpi.task", task)])  # fmt: skip
        client.set_terminated(child.info.run_id)

    report_folder = Path(out) if out is not None else run.folder
    files = [run.folder / CONFIG_FILE] if (run.folder / CONFIG_FILE).is_file() else []
    files += [report_folder / name for name in ARTIFACTS if (report_folder / name).is_file()]
    for path in files:
        client.log_artifact(parent_id, str(path))
    client.set_terminated(parent_id)
    return Logged(tracking_uri, str(experiment_id), parent_id, len(episodes), len(files))


def logged_metrics(logged: Logged) -> Mapping[str, list[tuple[int, float]]]:
    """Every metric history of a logged parent run, {name: [(step, value), ...]} (for checks
    and notebooks)."""
    _mlflow()
    from mlflow.tracking import MlflowClient

    client = MlflowClient(tracking_uri=logged.tracking_uri)
    names = client.get_run(logged.run_id).data.metrics
    return {
        name: sorted((m.step, m.value) for m in client.get_metric_history(logged.run_id, name))
        for name in names
    }
