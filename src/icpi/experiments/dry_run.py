"""``icpi benchmark --dry-run``: the work a benchmark would do and its time, run nothing.

`estimate_run` estimates (:mod:`icpi.experiments.estimate`) what is left after what the run folder
already holds, and returns what to print: the table, where each time came from, the notes and
a one-line total.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from icpi.experiments.estimate import Estimate, estimate, format_seconds, rich_estimate, sources
from icpi.experiments.plans import TaskPlan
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


def estimate_run(
    plans: Sequence[TaskPlan],
    *,
    instances: Sequence[int],
    iterations: int,
    models: Sequence[str],
    out: Path | None = None,
) -> DryRun:
    """The work of running `plans` on `instances` for `iterations` with `models`, after what
    the run folder `out` (if any) holds, and its estimated time on this machine."""
    existing = read_results(out) if out is not None and (out / RESULTS_FILE).is_file() else []
    result = estimate(
        plans, instances=instances, iterations=iterations, models=models, existing=existing
    )
    summary = (
        f"dry run: {result.rollouts} rollouts, {result.llm_proposals} LLM proposals (about "
        f"{result.queries:.0f} queries), about {format_seconds(result.seconds)} on this machine "
        "when it runs nothing else; nothing was run"
    )
    return DryRun(result, rich_estimate(result), sources(result), list(result.notes), summary)
