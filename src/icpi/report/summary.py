"""What a benchmark run says, as plain data: episodes, cells and the summary of a run.

Both the tables (:mod:`icpi.report.tables`) and the plots (:mod:`icpi.report.plot`,
:mod:`icpi.report.qualitative`) read runs through this module, so neither imports the
other.

A cell is one method (with its model, for LLM methods) on one task: the final best cost --
the best cost of iterations 0..K (paper Sec. 5.1.2) -- of its instances, summarised as mean
and std, std the population standard deviation (numpy's default, ddof = 0).

Every episode is one of

* ``complete`` -- iteration K is recorded;
* ``failed`` -- a rollout failed and ended the episode (see :mod:`icpi.experiments.episodes`);
  its final best cost is the best before the failure and *is* included in the mean (a method
  that breaks the simulation keeps what it had reached), unless no rollout ever succeeded
  (theta_0 failed), in which case it has no cost and is only counted;
* ``incomplete`` -- the run stopped before the episode finished; it is counted and shown,
  never averaged.

Rows are grouped as the paper's Table 1 groups them, by the method registry's ``group``
("baseline" | "llm-baseline" | "icpi"); a method that is not registered in this process (a
run read elsewhere) goes to the group "other", shown between the LLM baselines and ICPI.
Units come from the run's config.json (``cost_units``) when it records them, else from the
task registry (``Task.cost_unit``), else they are unknown ("?", and the report says so).
"""

from __future__ import annotations

import warnings
from collections import Counter
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from icpi.experiments.episodes import episode_status
from icpi.experiments.store import (
    StoreError,
    group_episodes,
    read_config,
    read_results,
    results_path,
)
from icpi.tasks import numerics

#: the paper's column order; other tasks follow in the order first seen
TASK_ORDER = ("slide", "slide-gc", "rope-swing", "rope-swing-gc", "roll-gc", "roll-gc-real")

#: the groups of Table 1 in the paper's order, with the name printed for each; "other" holds
#: methods that the registry of this process does not know
GROUP_ORDER = ("baseline", "other", "llm-baseline", "icpi")
GROUP_TITLES = {
    "baseline": "Baselines",
    "llm-baseline": "LLM baselines",
    "other": "Other (not registered here)",
    "icpi": "ICPI",
}

#: shown for a task whose cost unit is not known
UNKNOWN_UNIT = "?"

#: decimals of the printed tables (the paper's); the best mean of a column is found at this
#: precision, so ties as printed are all marked (the paper's Table 1 marks two rows of
#: rope-swing)
DECIMALS = 3

#: (method registry name, model spec or None): one row of a table
Row = tuple[str, str | None]


@dataclass
class Episode:
    """The outcome of one (task, method, model, instance) episode."""

    task: str
    method: str
    model: str | None
    instance: int
    status: str  # "complete" | "failed" | "incomplete"
    #: best cost so far after iterations 0..len-1 (failed episodes: up to the failure)
    best: list[float | None]
    #: proposals that recorded a `fallback` flag (LLM methods), and how many fell back
    llm_proposals: int = 0
    fallbacks: int = 0

    @property
    def row(self) -> Row:
        return (self.method, self.model)

    @property
    def final_best(self) -> float | None:
        return self.best[-1] if self.best else None

    def curve(self, iterations: int) -> np.ndarray | None:
        """Best cost after each iteration 0..K; a failed episode keeps its last best."""
        if self.status == "incomplete" or self.final_best is None:
            return None
        values = [np.nan if b is None else float(b) for b in self.best]
        values += [values[-1]] * (iterations + 1 - len(values))
        return np.asarray(values[: iterations + 1])


@dataclass
class Cell:
    """One row on one task: statistics of the final best cost over instances."""

    values: list[float]
    failed: int = 0
    incomplete: int = 0
    no_result: int = 0
    llm_proposals: int = 0
    fallbacks: int = 0

    @property
    def n(self) -> int:
        return len(self.values)

    @property
    def mean(self) -> float | None:
        return float(np.mean(self.values)) if self.values else None

    @property
    def std(self) -> float | None:
        return float(np.std(self.values)) if self.values else None

    def text(self) -> str:
        """ "mean (std)" at the paper's precision, "-" without a result."""
        if self.mean is None:
            return "-"
        return f"{self.mean:.{DECIMALS}f} ({self.std:.{DECIMALS}f})"

    def counts(self) -> str:
        """n, and whatever else happened: failures, missing results, incomplete, fallbacks."""
        parts = [f"n={self.n}"]
        if self.failed:
            parts.append(f"{self.failed} failed")
        if self.no_result:
            parts.append(f"{self.no_result} without result")
        if self.incomplete:
            parts.append(f"{self.incomplete} incomplete")
        if self.llm_proposals:
            parts.append(f"{self.fallbacks}/{self.llm_proposals} LLM fallbacks")
        return ", ".join(parts)


@dataclass(frozen=True)
class LlmUsage:
    """How the LLM proposals of some records were answered."""

    #: proposals that asked a model (their info records ``attempts``)
    proposals: int = 0
    #: requests those proposals made (one reply each)
    replies: int = 0
    #: replies served by the response cache (no model call)
    cached: int = 0
    #: proposals that fell back (no usable reply)
    fallbacks: int = 0

    @property
    def model_calls(self) -> int:
        """Replies the model computed: requests not served by the cache."""
        return self.replies - self.cached

    def text(self) -> str:
        """One line, e.g. "LLM: 12 proposals, 14 replies: 14 from the response cache, 0
        model calls"; "" without LLM proposals."""
        if not self.proposals:
            return ""
        text = (
            f"LLM: {self.proposals} proposal{'' if self.proposals == 1 else 's'}, "
            f"{self.replies} repl{'y' if self.replies == 1 else 'ies'}: {self.cached} from the "
            f"response cache, {self.model_calls} model call{'' if self.model_calls == 1 else 's'}"
        )
        if self.fallbacks:
            text += f"; {self.fallbacks} fell back"
        return text


def llm_usage(records: Iterable[Mapping[str, Any]]) -> LlmUsage:
    """The LLM proposals of `records`, their replies, how many the response cache served, and
    the fallbacks: the usage table's totals (`icpi.report.usage.usage_rows`, one count)."""
    from icpi.report.usage import usage_rows

    records = list(records)
    rows = usage_rows(records)
    fallbacks = sum(
        bool(r["proposal"].get("fallback"))
        for r in records
        if r.get("model") is not None and isinstance(r.get("proposal"), Mapping)
    )
    return LlmUsage(
        proposals=sum(r.proposals for r in rows),
        replies=sum(r.queries + r.cached for r in rows),
        cached=sum(r.cached for r in rows),
        fallbacks=fallbacks,
    )


@dataclass
class Summary:
    """Every cell of one run: rows (method, model), columns tasks, and the episodes behind it."""

    tasks: list[str]
    rows: list[Row]
    cells: dict[tuple[Row, str], Cell]
    episodes: list[Episode]
    iterations: int
    #: cost unit per task ("m", "px", or UNKNOWN_UNIT)
    units: dict[str, str] = field(default_factory=dict)
    #: the run's models in the order given (the first is the one Table 2 compares against)
    models: list[str] = field(default_factory=list)
    #: how the run's LLM proposals were answered (cache hits, model calls)
    llm: LlmUsage = field(default_factory=LlmUsage)
    #: LLM queries, tokens and cost per (method, model) (`icpi.report.usage.UsageRow`), filled
    #: by `icpi.report.write_report`
    usage: list = field(default_factory=list)

    def cell(self, row: Row, task: str) -> Cell | None:
        return self.cells.get((row, task))

    def unit(self, task: str) -> str:
        return self.units.get(task, UNKNOWN_UNIT)

    def best_rows(self, task: str, rows: Iterable[Row] | None = None) -> set[Row]:
        """The rows (of `rows`, default all) whose mean on `task` is lowest as printed
        (`DECIMALS` places), so rows that tie in the table are all marked; empty when no row
        has a result."""
        means = {}
        for row in self.rows if rows is None else rows:
            cell = self.cell(row, task)
            if cell is not None and cell.mean is not None:
                means[row] = round(cell.mean, DECIMALS)
        if not means:
            return set()
        low = min(means.values())
        return {row for row, mean in means.items() if mean == low}

    def groups(self) -> list[tuple[str, list[Row]]]:
        """The rows by Table 1 group, in the paper's order; empty groups left out."""
        grouped: dict[str, list[Row]] = {}
        for row in self.rows:
            grouped.setdefault(method_group(row[0]), []).append(row)
        return [(g, grouped[g]) for g in GROUP_ORDER if g in grouped]

    def name(self, row: Row) -> str:
        """The row's display name: the method's label, with its inputs when another method
        of the run has the same label (``icpi`` and ``icpi-state-goal`` are both "ICPI"),
        and the model for LLM methods, e.g. "ICPI [theta, s_t, tau_g] (gpt-4o)"."""
        label, inputs, model = self.name_parts(row)
        if inputs is not None:
            label += f" [{inputs}]"
        return f"{label} ({model})" if model else label

    def name_parts(self, row: Row) -> tuple[str, str | None, str | None]:
        """(label, inputs where labels clash else None, short model name or None)."""
        method, model = row
        label = method_label(method)
        clash = {m for m, _ in self.rows if m != method and method_label(m) == label}
        inputs = (method_inputs(method) or method) if clash else None
        return label, inputs, model_label(model, self.models) if model else None

    @property
    def primary_model(self) -> str | None:
        """The run's first model: Table 1's setting, the last row of Table 2."""
        return self.models[0] if self.models else None


# ----------------------------------------------------------------------- the method registry


def method_spec(method: str) -> Any:
    """The registration of `method`, or None when this process does not register it."""
    import icpi.methods

    try:
        return icpi.methods.spec(method)
    except (icpi.methods.MethodError, AttributeError):
        return None


def method_label(method: str) -> str:
    """The registered display label of a method (its name when not registered here)."""
    entry = method_spec(method)
    return entry.label if entry is not None else method


def method_group(method: str) -> str:
    """The Table 1 group of a method ("other" when not registered here)."""
    entry = method_spec(method)
    return entry.group if entry is not None and entry.group in GROUP_ORDER else "other"


def method_inputs(method: str) -> str | None:
    """Table 2's Inputs of a method (e.g. "theta, e"), None when it declares none."""
    entry = method_spec(method)
    return getattr(entry, "inputs", None) if entry is not None else None


def model_label(model: str, models: Iterable[str] = ()) -> str:
    """A short name for a model spec: "openai:gpt-4o@https://..." -> "gpt-4o"; the full
    spec where two of `models` would get the same short name."""

    def short(spec: str) -> str:
        name = spec.split(":", 1)[1] if spec.startswith("openai:") else spec
        return name.split("@", 1)[0] or spec

    clash = [m for m in models if m != model and short(m) == short(model)]
    return model if clash else short(model)


def display_name(method: str, model: str | None = None, models: Iterable[str] = ()) -> str:
    """The registered label of a method, with the model for LLM methods, e.g.
    "ICPI (embedded)"."""
    name = method_label(method)
    return f"{name} ({model_label(model, models)})" if model else name


def _row_order(row: Row, models: Sequence[str]) -> tuple[int, float, str, int, str]:
    """Groups in the paper's order; within a group the registry's table order (methods not
    registered here by name); then the run's model order."""
    import icpi.methods

    method, model = row
    try:
        order = list(icpi.methods.names())
    except AttributeError:  # pragma: no cover - an install without the method registry
        order = []
    rank = order.index(method) if method in order else len(order)
    model_rank = models.index(model) if model in models else len(models)
    return (GROUP_ORDER.index(method_group(method)), rank, method, model_rank, model or "")


def _task_order(tasks: Iterable[str]) -> list[str]:
    seen = list(dict.fromkeys(tasks))
    known = [t for t in TASK_ORDER if t in seen]
    return known + [t for t in seen if t not in TASK_ORDER]


# ------------------------------------------------------------------------------- records


def _by_model(records: Sequence[Mapping[str, Any]]) -> dict[str | None, list[Mapping]]:
    parts: dict[str | None, list[Mapping]] = {}
    for record in records:
        parts.setdefault(record.get("model"), []).append(record)
    return parts


def episodes_of(records: Sequence[Mapping[str, Any]], iterations: int) -> list[Episode]:
    """Classify every episode of the records as complete, failed or incomplete."""
    episodes = []
    for model, part in _by_model(records).items():
        grouped = group_episodes(part, iterations=iterations)
        for (task, method, _, instance), recs in grouped.items():
            status = episode_status(recs, iterations)
            episodes.append(
                Episode(
                    task=task,
                    method=method,
                    model=model,
                    instance=instance,
                    status=status,
                    best=[r.get("best_cost") for r in recs[: iterations + 1]],
                    **_fallback_counts(recs),
                )
            )
    return episodes


def _fallback_counts(records: Sequence[Mapping[str, Any]]) -> dict[str, int]:
    """LLM proposals (those whose info has a `fallback` flag) and how many fell back."""
    flags = [
        bool(r["proposal"]["fallback"])
        for r in records
        if isinstance(r.get("proposal"), Mapping) and "fallback" in r["proposal"]
    ]
    return {"llm_proposals": len(flags), "fallbacks": sum(flags)}


def run_models(records: Sequence[Mapping[str, Any]], config: Mapping[str, Any] | None) -> list[str]:
    """The models of a run in the order given: config.json's ``models`` (or ``model``), then
    any other model the records name."""
    given: list[str] = []
    if config:
        listed = config.get("models")
        if isinstance(listed, list):
            given = [str(m) for m in listed]
        elif isinstance(config.get("model"), str):
            given = [config["model"]]
    seen = [r.get("model") for r in records if r.get("model")]
    return list(dict.fromkeys([*given, *seen]))


def cost_units(tasks: Iterable[str], config: Mapping[str, Any] | None = None) -> dict[str, str]:
    """Cost unit of each task: config.json's ``cost_units``, else the registered task's
    ``cost_unit`` (`Task.cost_unit`: "m" unless the task declares another), else
    `UNKNOWN_UNIT`."""
    import icpi.tasks

    recorded = (config or {}).get("cost_units")
    recorded = recorded if isinstance(recorded, Mapping) else {}
    units = {}
    for task in tasks:
        if isinstance(recorded.get(task), str):
            units[task] = recorded[task]
        elif task in icpi.tasks.names():
            units[task] = str(icpi.tasks.make(task).cost_unit)
        else:
            units[task] = UNKNOWN_UNIT
    return units


def summarise(
    records: Sequence[Mapping[str, Any]],
    iterations: int,
    config: Mapping[str, Any] | None = None,
) -> Summary:
    """Table statistics of the records of a run with K = `iterations` (config.json, when
    given, supplies the model order and the cost units)."""
    episodes = episodes_of(records, iterations)
    models = run_models(records, config)
    tasks = _task_order(e.task for e in episodes)
    rows = sorted({e.row for e in episodes}, key=lambda row: _row_order(row, models))
    cells: dict[tuple[Row, str], Cell] = {}
    for e in episodes:
        cell = cells.setdefault((e.row, e.task), Cell(values=[]))
        cell.llm_proposals += e.llm_proposals
        cell.fallbacks += e.fallbacks
        if e.status == "incomplete":
            cell.incomplete += 1
            continue
        if e.status == "failed":
            cell.failed += 1
        if e.final_best is None:
            cell.no_result += 1
        else:
            cell.values.append(float(e.final_best))
    return Summary(
        tasks=tasks,
        rows=rows,
        cells=cells,
        episodes=episodes,
        iterations=iterations,
        units=cost_units(tasks, config),
        models=models,
        llm=llm_usage(records),
    )


# ----------------------------------------------------------------------------- run folders


@dataclass
class Run:
    """A run folder as read: its records, K, its config (None without one) and notes."""

    folder: Path
    records: list[dict]
    iterations: int
    config: dict | None
    notes: list[str]


def load_run(results: str | Path) -> Run:
    """Read a run folder or a results .jsonl file.

    K comes from the folder's config.json; without one it is the highest recorded iteration
    (noted, since incomplete episodes cannot then be told from complete ones).
    """
    path = results_path(results)
    notes: list[str] = []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        records = read_results(path)
    notes += [str(w.message) for w in caught]
    if not records:
        raise StoreError(f"{path} holds no records yet")
    notes += numerics_notes(records)
    folder = path.parent
    config = read_config(folder)
    if config is not None and isinstance(config.get("iterations"), int):
        iterations = int(config["iterations"])
    else:
        iterations = max(int(r["iteration"]) for r in records)
        notes.append(
            f"no config.json beside {path.name}: assuming K = {iterations} (the highest "
            "iteration recorded)"
        )
    return Run(folder=folder, records=records, iterations=iterations, config=config, notes=notes)


def numerics_notes(records: Sequence[Mapping[str, Any]]) -> list[str]:
    """A note when the records come from more than one set of numerics (a run resumed on
    another CPU or other library versions): such a run agrees within each task's tolerance,
    not bit for bit, and a report must not pass it off as one exact run."""
    older = "unknown (an older icpi)"
    counts = Counter(
        r["numerics"]["id"] if numerics.is_fingerprint(r.get("numerics")) else older
        for r in records
    )
    if len(counts) < 2:
        return []
    sets = ", ".join(f"{key}: {n} records" for key, n in counts.most_common())
    return [
        f"the records come from {len(counts)} sets of numerics ({sets}): they agree within "
        "each task's tolerance, not bit for bit (docs/reproducibility.md); each record's "
        "'numerics' names its set"
    ]


def summarise_run(run: Run) -> Summary:
    """The summary of a loaded run; notes any task whose unit is unknown."""
    summary = summarise(run.records, run.iterations, run.config)
    unknown = [t for t in summary.tasks if summary.unit(t) == UNKNOWN_UNIT]
    if unknown:
        run.notes.append(
            f"cost unit of {', '.join(unknown)} unknown: the run's config.json does not record "
            "it and no such task is registered here (shown as '?')"
        )
    return summary
