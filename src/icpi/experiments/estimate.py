"""What a benchmark will cost before it starts: rollouts, LLM queries and wall time.

``icpi benchmark ... --dry-run`` prints this instead of running. The count is exact: every
(task, method, model, instance) episode executes theta_0 and K proposals (a failed rollout
ends an episode early, so the count is an upper bound); an LLM method makes one query per
proposal, plus one per retry after an unusable reply. Resuming into a folder that already
holds records counts only what is left, plus the re-execution of the recorded rollouts of
each unfinished episode (resume replays them to check them).

The wall time is the sum over episodes of rollouts x seconds per rollout of the task plus
proposals x seconds per proposal of the method, one episode after another (the serial
runner), for a machine that runs nothing else. Each number comes from the best source at
hand, named in the printout:

* ``recorded`` -- the median of the run folder's own ``rollout_s`` / ``propose_s`` for that
  task / (task, method, model), when resuming (wall times, as that run experienced them);
  its queries per proposal are then the run's own too;
* ``measured now`` (rollouts) -- the median CPU time of two rollouts of ``theta_0`` on the
  first instance, timed while estimating (after the instance is built);
* ``measured here`` (proposals of methods without a model) -- median CPU seconds per
  proposal measured on this project's 2-core development machine by
  ``benchmarks/proposal_times.py`` (`MEASURED_PROPOSE_S`);
* ``embedded model`` -- LLM proposals on the embedded model: queries per proposal (1 + the
  retries after unusable replies, measured from the records of runs' ``proposal.attempts``:
  about 1.3 with grammar-constrained replies, the default, 1 when repeats are not resampled
  (``resample_repeats=false``, the paper presets), 2 with ``--constrain off``)
  x `EMBEDDED_QUERY_S`, the measured seconds of one embedded-model answer to a ~1,080-token
  prompt on 2 idle cores (docs/language-models.md);
* ``guess`` -- an LLM method on an endpoint model (``openai:...``): `ENDPOINT_QUERY_S` seconds
  per query, a guess of a hosted model's latency for a ~1,000-token prompt and a one-line
  reply; network and queueing time is not measured;
* ``unknown`` -- a method measured nowhere: its proposals count as 0 s (said in a note).

CPU time stands for wall time because on a shared machine (this one runs several jobs at
once) wall times of the same work vary several-fold while CPU times hardly move; on a busy
machine expect the run to take longer than estimated.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

#: median CPU seconds per proposal measured here, by method: `benchmarks/proposal_times.py
#: --task slide --task slide-gc --task rope-swing --task rope-swing-gc --instances 2
#: --iterations 10` (80 proposals each over the four simulated tasks)
MEASURED_PROPOSE_S: dict[str, float] = {
    "random-shooting": 0.0002,
    "bayes-opt": 0.31,
    "knn-5": 0.0004,
    "lin-knn-20": 0.0005,
}

#: seconds of one embedded-model answer to a ~1,080-token prompt on 2 idle cores
#: (Gemma-3-270M Q4_K_M through xllamacpp, greedy; docs/language-models.md)
EMBEDDED_QUERY_S = 3.8

#: queries per proposal (1 + retries, mean over proposals) by LLM method, for methods whose
#: own rate was measured; others count `DEFAULT_QUERIES_PER_PROPOSAL`
QUERIES_PER_PROPOSAL: dict[str, float] = {}

#: queries per proposal of an LLM method whose replies are free text (``--constrain off``, or
#: an endpoint that takes no grammar), strictly parsed with up to 3 retries: ICPI on the
#: embedded model made 19 queries for 9 proposals on slide (K=10, this project's 2-core
#: machine), and 116 for 60 in an earlier quickstart run (the records' ``proposal.attempts``)
DEFAULT_QUERIES_PER_PROPOSAL = 2.0
#: the same with grammar-constrained replies (the embedded model's default, ``--constrain
#: auto``): every reply parses; ICPI made 13 queries for 10 proposals on slide (K=10), the
#: retries all resampling replies that repeated an executed policy
CONSTRAINED_QUERIES_PER_PROPOSAL = 1.3
#: the same without resampling repeats (``resample_repeats=false``, the paper presets): every
#: constrained reply parses and is used, so each proposal asks once
CONSTRAINED_QUERIES_NO_RESAMPLE = 1.0

#: seconds per query assumed for an endpoint model (a guess, see above)
ENDPOINT_QUERY_S = 1.5


@dataclass
class Line:
    """The work of one (task, method, model) over its instances."""

    task: str
    method: str
    model: str | None
    episodes: int
    rollouts: int
    proposals: int
    #: expected LLM queries (proposals x queries per proposal), 0 for other methods
    queries: float
    seconds: float
    rollout_source: str
    propose_source: str


@dataclass
class Estimate:
    lines: list[Line]
    notes: list[str] = field(default_factory=list)

    @property
    def rollouts(self) -> int:
        return sum(line.rollouts for line in self.lines)

    @property
    def llm_proposals(self) -> int:
        return sum(line.proposals for line in self.lines if line.model is not None)

    @property
    def queries(self) -> float:
        return sum(line.queries for line in self.lines)

    @property
    def seconds(self) -> float:
        return sum(line.seconds for line in self.lines)


def rollout_seconds(records: Iterable[Mapping[str, Any]]) -> dict[str, float]:
    """Median ``rollout_s`` per task of a run's records."""
    times: dict[str, list[float]] = {}
    for r in records:
        if isinstance(r.get("rollout_s"), (int, float)):
            times.setdefault(str(r["task"]), []).append(float(r["rollout_s"]))
    return {task: statistics.median(values) for task, values in times.items()}


def proposal_seconds(
    records: Iterable[Mapping[str, Any]],
) -> dict[tuple[str, str, str | None], float]:
    """Median ``propose_s`` per (task, method, model) of a run's records (iterations >= 1)."""
    times: dict[tuple[str, str, str | None], list[float]] = {}
    for r in records:
        if int(r.get("iteration", 0)) >= 1 and isinstance(r.get("propose_s"), (int, float)):
            key = (str(r["task"]), str(r["method"]), r.get("model"))
            times.setdefault(key, []).append(float(r["propose_s"]))
    return {key: statistics.median(values) for key, values in times.items()}


def queries_per_proposal(records: Iterable[Mapping[str, Any]]) -> dict[str, float]:
    """Mean number of model queries per LLM proposal by method: ``proposal.attempts``, a
    list of the attempts (or, in older records, their number)."""
    counts: dict[str, list[int]] = {}
    for r in records:
        info = r.get("proposal")
        attempts = info.get("attempts") if isinstance(info, Mapping) else None
        if isinstance(attempts, list):
            attempts = len(attempts)
        if isinstance(attempts, int) and not isinstance(attempts, bool):
            counts.setdefault(str(r["method"]), []).append(attempts)
    return {method: statistics.fmean(values) for method, values in counts.items()}


def measure_rollout(task: Any, seed: int) -> float:
    """Median CPU time (s) of two rollouts of theta_0 on instance `seed` of `task`."""
    instance = task.sample(seed)
    times = []
    for _ in range(2):
        start = time.process_time()
        instance.rollout(task.theta_0)
        times.append(time.process_time() - start)
    return statistics.median(times)


def _work_left(records: Sequence[Mapping[str, Any]], iterations: int) -> tuple[int, int]:
    """(rollouts, proposals) still to run for an episode with `records` so far."""
    if not records:
        return iterations + 1, iterations
    last = records[-1]
    if last.get("failed") or int(last["iteration"]) >= iterations:
        return 0, 0
    # resume re-executes the recorded rollouts (to check them), then runs the rest
    return iterations + 1, iterations + 1 - len(records)


def estimate(
    plans: Sequence[Any],
    *,
    instances: Sequence[int],
    iterations: int,
    models: Sequence[str],
    existing: Sequence[Mapping[str, Any]] = (),
    measure: bool = True,
) -> Estimate:
    """The work and wall time of running `plans` (``TaskPlan``s) on `instances` for K =
    `iterations`, LLM methods once per model of `models`, after the `existing` records of
    the run folder (resume)."""
    episodes: dict[tuple[str, str, str | None, int], list[Mapping[str, Any]]] = {}
    for r in existing:
        key = (str(r["task"]), str(r["method"]), r.get("model"), int(r["instance"]))
        episodes.setdefault(key, []).append(r)
    for recs in episodes.values():
        recs.sort(key=lambda r: int(r["iteration"]))
    recorded_rollout = rollout_seconds(existing)
    recorded_propose = proposal_seconds(existing)
    recorded_queries = queries_per_proposal(existing)
    result = Estimate(lines=[])
    unknown: list[str] = []
    for plan in plans:
        task = plan.task
        constrain = str(getattr(plan, "model_options", {}).get("constrain", "auto"))
        if task.name in recorded_rollout:
            per_rollout, rollout_source = recorded_rollout[task.name], "recorded"
        elif measure:
            per_rollout, rollout_source = measure_rollout(task, int(instances[0])), "measured now"
        else:
            per_rollout, rollout_source = 0.0, "not measured"
        for (name, planned), method in plan.methods.items():
            llm = bool(getattr(method, "uses_llm", False))
            model = planned  # the plan holds each LLM method once per model
            rollouts = proposals = 0
            for seed in instances:
                r, p = _work_left(episodes.get((task.name, name, model, int(seed)), []),
                                  iterations)  # fmt: skip
                rollouts, proposals = rollouts + r, proposals + p
            key = (task.name, name, model)
            per_query = 0.0
            if llm:
                constrained = model == "embedded" and constrain != "off"
                resample = getattr(plan, "options", {}).get(name, {}).get("resample_repeats", True)
                if constrained:
                    assumed = (
                        CONSTRAINED_QUERIES_PER_PROPOSAL if resample
                        else CONSTRAINED_QUERIES_NO_RESAMPLE
                    )  # fmt: skip
                else:
                    assumed = DEFAULT_QUERIES_PER_PROPOSAL
                per_query = recorded_queries.get(name, QUERIES_PER_PROPOSAL.get(name, assumed))
            if key in recorded_propose:
                per_proposal, source = recorded_propose[key], "recorded"
            elif llm and model == "embedded":
                per_proposal, source = per_query * EMBEDDED_QUERY_S, "embedded model"
            elif llm:
                per_proposal, source = per_query * ENDPOINT_QUERY_S, "guess"
            elif name in MEASURED_PROPOSE_S:
                per_proposal, source = MEASURED_PROPOSE_S[name], "measured here"
            else:
                per_proposal, source = 0.0, "unknown"
                unknown.append(name)
            queries = proposals * per_query
            result.lines.append(
                Line(
                    task=task.name,
                    method=name,
                    model=model,
                    episodes=len(instances),
                    rollouts=rollouts,
                    proposals=proposals,
                    queries=queries,
                    seconds=rollouts * per_rollout + proposals * per_proposal,
                    rollout_source=rollout_source,
                    propose_source=source,
                )
            )
    if unknown:
        result.notes.append(
            f"no proposal time known for {', '.join(dict.fromkeys(unknown))}: counted as 0 s"
        )
    if any(line.propose_source == "guess" for line in result.lines):
        result.notes.append(
            f"endpoint models: {ENDPOINT_QUERY_S:g} s per query is a guess; network and "
            "queueing time are not measured"
        )
    return result


def format_seconds(seconds: float) -> str:
    """ "3 h 05 min", "12 min 30 s", "40 s"."""
    seconds = round(seconds)
    hours, rest = divmod(seconds, 3600)
    minutes, secs = divmod(rest, 60)
    if hours:
        return f"{hours} h {minutes:02d} min"
    if minutes:
        return f"{minutes} min {secs:02d} s"
    return f"{secs} s"


def sources(result: Estimate) -> list[str]:
    """Where the times came from, one line per kind (rollouts, proposals)."""
    lines = []
    for kind, attribute, subject in (
        ("rollout", "rollout_source", lambda line: line.task),
        ("proposal", "propose_source", lambda line: f"{line.method} ({line.model})"
         if line.model else line.method),
    ):  # fmt: skip
        by_source: dict[str, list[str]] = {}
        for line in result.lines:
            names = by_source.setdefault(getattr(line, attribute), [])
            if subject(line) not in names:
                names.append(subject(line))
        parts = [f"{source}: {', '.join(names)}" for source, names in by_source.items()]
        lines.append(f"{kind} times -- " + "; ".join(parts))
    return lines


def rich_estimate(result: Estimate) -> Any:
    """The estimate as a terminal table: one row per (task, method, model), then totals."""
    from rich.markup import escape
    from rich.table import Table

    table = Table(title="Dry run: work left and estimated wall time (serial)")
    for column in ("task", "method", "model", "rollouts", "LLM proposals", "LLM queries", "time"):
        table.add_column(
            column, justify="left" if column in ("task", "method", "model") else "right"
        )
    for line in result.lines:
        table.add_row(
            line.task,
            line.method,
            escape(line.model or "-"),
            str(line.rollouts),
            str(line.proposals) if line.model else "-",
            f"{line.queries:.0f}" if line.model else "-",
            format_seconds(line.seconds),
        )
    table.add_section()
    table.add_row(
        "total", "", "", str(result.rollouts), str(result.llm_proposals),
        f"{result.queries:.0f}", format_seconds(result.seconds),
    )  # fmt: skip
    return table
