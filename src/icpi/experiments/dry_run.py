"""``icpi benchmark --dry-run``: the work a benchmark would do and its time, run nothing.

`estimate_run` estimates (:mod:`icpi.experiments.estimate`) what is left after what the run folder
already holds, and returns what to print: the table, the LLM methods' totals (queries, tokens,
cost), where each time came from, the notes and a one-line total.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from icpi.experiments.estimate import (
    Estimate,
    estimate,
    rate_note,
    rich_estimate,
    rich_method_totals,
    sources,
    summary_text,
)
from icpi.experiments.plans import TaskPlan
from icpi.experiments.prices import Price
from icpi.experiments.store import RESULTS_FILE, read_results


@dataclass(frozen=True)
class DryRun:
    """An estimate and its printout."""

    estimate: Estimate
    #: the terminal table (rich), one row per (task, method, model) and the totals
    table: Any
    #: where the times came from, one line per kind
    sources: list[str]
    notes: list[str]
    #: the one-line total
    summary: str
    #: the LLM methods per model over every task (rich), None without LLM methods
    method_table: Any = None


def estimate_run(
    plans: Sequence[TaskPlan],
    *,
    instances: Sequence[int],
    iterations: int,
    models: Sequence[str],
    out: Path | None = None,
    prices: Mapping[str, Price] | None = None,
    query_latency: float | None = None,
    concurrency: int = 1,
) -> DryRun:
    """The work of running `plans` on `instances` for `iterations` with `models`, after what
    the run folder `out` (if any) holds: rollouts, LLM queries, tokens, the cost at `prices`
    (dollars per million tokens by model) and the time on this machine, also with
    `concurrency` episodes in flight and `query_latency` seconds per endpoint query."""
    existing = read_results(out) if out is not None and (out / RESULTS_FILE).is_file() else []
    result = estimate(
        plans, instances=instances, iterations=iterations, models=models, existing=existing,
        prices=prices, query_latency=query_latency,
    )  # fmt: skip
    notes = list(result.notes)
    if any(line.model is not None for line in result.lines):
        method_table = rich_method_totals(result)
        if prices is None or not any(line.price for line in result.lines if line.model):
            notes.append(
                "no cost without prices: give --price MODEL=IN,OUT (dollars per million input "
                "and output tokens, e.g. --price gpt-4o=2.50,10.00) or --prices FILE"
            )
        rate = rate_note(result, max(concurrency, 1))
        if rate is not None:
            notes.append(rate)
    else:
        method_table = None
    return DryRun(
        result, rich_estimate(result, concurrency), sources(result), notes,
        summary_text(result, concurrency), method_table,
    )  # fmt: skip
