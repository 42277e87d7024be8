"""What a benchmark will cost before it starts: rollouts, LLM queries and wall time.

``icpi benchmark ... --dry-run`` prints this instead of running. The count is exact: every
(task, method, model, instance) episode executes theta_0 and K proposals (a failed rollout
ends an episode early, so the count is an upper bound); an LLM method makes one query per
proposal, plus one per retry after an unusable reply and, when it resamples repeats
(``resample_repeats``, the default outside the paper presets), one per reply whose policy was
already executed. One rule gives the queries per proposal of a line: the run folder's own
rate when resuming; else 1 for a method that does not resample repeats (the paper presets:
the paper's loop, a repeat is executed again); else the measured rate of a resampling method
(1.7 with grammar-constrained replies, 2 with free text; :func:`assumed_queries`).
Resuming into a folder that already holds records counts only what is left, plus the
re-execution of the recorded rollouts of each unfinished episode (resume replays them to
check them).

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
  retries, by the rule above) x `EMBEDDED_QUERY_S`, the measured seconds of one
  embedded-model answer to a ~1,080-token prompt on 2 idle cores (docs/language-models.md);
* ``guess`` -- an LLM method on an endpoint model (``openai:...``): `ENDPOINT_QUERY_S` seconds
  per query, a guess of a hosted model's latency for a ~1,000-token prompt and a one-line
  reply; network and queueing time is not measured;
* ``unknown`` -- a method measured nowhere: its proposals count as 0 s (said in a note).

CPU time stands for wall time because on a shared machine (this one runs several jobs at
once) wall times of the same work vary several-fold while CPU times hardly move; on a busy
machine expect the run to take longer than estimated.

With ``--concurrency N`` episodes in flight (threads of one process), the waits of an
endpoint model overlap: the time is the rest of the work one after another plus the endpoint
queries' time divided by N (an upper bound, since the waits also overlap with the rollouts).
The embedded model answers one query at a time in process, so its time is not divided. The
per-query time of an endpoint is `ENDPOINT_QUERY_S` unless stated (``--query-latency S``).

Tokens and money. The input tokens of an LLM line are the tokens of the prompts its method
will send, built by the method itself on real rollouts of the task for every proposal still
to run (:mod:`icpi.experiments.prompt_sizes`: the prompts of ICSI and In-Weights grow with the
history, ICPI's do not), counted for the line's model (:mod:`icpi.llm.tokens`: exactly for
OpenAI's models, approximately for others; chat adds OpenAI's per-message tokens and any
system message), times the queries per proposal (a retry sends the same prompt again). The
output tokens are those of a typical one-line reply. The cost is at the prices given
(:mod:`icpi.experiments.prices`), never at built-in ones; a model without a price has none.
Queries per proposal are at least 1 and at most ``(retries + 1) x samples`` (the method's
options): `Line.queries_low` and `Line.queries_high` bound the queries, tokens and cost.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from icpi.experiments.prices import Price, price_for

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
#: auto``): every reply parses, and every retry resamples a reply that repeated an executed
#: policy: ICPI, ICSI and In-Weights made 1,030 queries for 600 proposals on slide and
#: rope-swing (N = 10, K = 10; 1.45-1.98 per method and task: docs/methods.md, "Repeated
#: replies")
CONSTRAINED_QUERIES_PER_PROPOSAL = 1.7
#: queries per proposal of an LLM method that does not resample repeats
#: (``resample_repeats=false``, the paper presets: the paper's loop): a reply that parses is
#: used even when it repeats an executed policy, so a proposal asks once; only an unusable
#: reply is asked again. Exact with grammar-constrained replies (every reply parses: 1.00 query
#: per proposal for ICPI, ICSI and In-Weights on slide and rope-swing, docs/methods.md,
#: "Repeated replies"); for free text it assumes a model that writes the requested line (the
#: replies of the paper's appendix are such lines), and `Line.queries_high` bounds the rest
QUERIES_NO_RESAMPLE = 1.0

#: seconds per query assumed for an endpoint model (a guess, see above)
ENDPOINT_QUERY_S = 1.5


def assumed_queries(plan: Any, method: str, constrained: bool) -> float:
    """Queries per proposal of an LLM `method` of `plan` that no record has measured: one when
    it does not resample repeats (`QUERIES_NO_RESAMPLE`), else the measured rate of its kind
    of reply (`CONSTRAINED_QUERIES_PER_PROPOSAL` / `DEFAULT_QUERIES_PER_PROPOSAL`)."""
    options = getattr(plan, "options", {}).get(method, {})
    if not options.get("resample_repeats", True):
        return QUERIES_NO_RESAMPLE
    return CONSTRAINED_QUERIES_PER_PROPOSAL if constrained else DEFAULT_QUERIES_PER_PROPOSAL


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
    #: the least and most queries (1 and (retries + 1) x samples per proposal)
    queries_low: float = 0.0
    queries_high: float = 0.0
    #: expected input (prompt) and output (completion) tokens; None when not counted
    input_tokens: float | None = None
    output_tokens: float | None = None
    #: input tokens of one query of each proposal (the prompt), summed over proposals
    prompt_tokens: float | None = None
    #: how the tokens were counted ("exact (o200k_base)", ...)
    token_source: str = "-"
    #: dollars per million input and output tokens, when given
    price: Price | None = None
    #: of `seconds`, the part spent waiting on an endpoint model (overlaps across episodes)
    wait_seconds: float = 0.0

    def cost(self, queries: float | None = None) -> float | None:
        """Dollars at `price` for `queries` queries (default: the expected number)."""
        if self.price is None or self.prompt_tokens is None:
            return None
        if not self.proposals:
            return 0.0
        scale = (self.queries if queries is None else queries) / self.proposals
        reply = (self.output_tokens or 0.0) / self.queries if self.queries else 0.0
        return self.price.cost(self.prompt_tokens * scale, reply * self.proposals * scale)

    def seconds_at(self, concurrency: int) -> float:
        """Wall time with `concurrency` episodes in flight (module docstring)."""
        return self.seconds - self.wait_seconds + self.wait_seconds / max(1, concurrency)


@dataclass
class Estimate:
    lines: list[Line]
    notes: list[str] = field(default_factory=list)
    #: seconds per endpoint query assumed
    query_latency: float = 0.0

    @property
    def input_tokens(self) -> float:
        return sum(line.input_tokens or 0.0 for line in self.lines)

    @property
    def output_tokens(self) -> float:
        return sum(line.output_tokens or 0.0 for line in self.lines)

    def cost(self, bound: str = "expected") -> float | None:
        """Dollars of the priced lines ("expected", "low" or "high" queries); None when no
        LLM line has a price."""
        costs = []
        for line in self.lines:
            queries = {"expected": None, "low": line.queries_low, "high": line.queries_high}
            value = line.cost(queries[bound])
            if value is not None:
                costs.append(value)
        return sum(costs) if costs else None

    def seconds_at(self, concurrency: int) -> float:
        return sum(line.seconds_at(concurrency) for line in self.lines)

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
    """(rollouts, proposals) still to run for an episode with `records` so far; the proposals
    left are the last ones, iterations K - proposals + 1 .. K."""
    if not records:
        return iterations + 1, iterations
    last = records[-1]
    if last.get("failed") or int(last["iteration"]) >= iterations:
        return 0, 0
    # resume re-executes the recorded rollouts (to check them), then runs the rest
    return iterations + 1, iterations + 1 - len(records)


@dataclass(frozen=True)
class _Tokens:
    """Per-proposal token counts of one (task, method) on one model."""

    #: prompt tokens of proposal i (index i - 1)
    prompt: list[float]
    reply: float
    source: str


def _token_counts(
    plan: Any,
    method: str,
    model: str,
    iterations: int,
    prompts: dict[tuple[str, str], Any],
) -> _Tokens | None:
    """The prompt tokens of each proposal 1..K and a reply's, counted for `model`; None when
    the method's prompts cannot be built (a method the registry does not know)."""
    from icpi.experiments.prompt_sizes import method_prompts
    from icpi.llm import LLMError, spec_api, spec_model_name
    from icpi.llm.tokens import TokenCounter

    try:
        api, name = spec_api(model), spec_model_name(model)
    except LLMError:
        api, name = "completions", model
    key = (plan.task.name, method)
    if key not in prompts:
        try:
            prompts[key] = method_prompts(plan, method, iterations, api=api)
        except Exception:  # noqa: BLE001 - a method of a test registry, a custom factory
            prompts[key] = None
    sample = prompts[key]
    if sample is None or not all(sample.prompts):
        return None
    counter = TokenCounter.for_model(name, api)
    system = getattr(plan, "model_options", {}).get("system")
    per_proposal = [
        statistics.fmean(counter.prompt(p, system, method) for p in texts)
        for texts in sample.prompts
    ]
    reply = statistics.fmean(counter.reply(r, method) for r in sample.replies)
    return _Tokens(per_proposal, reply, counter.method)


def estimate(
    plans: Sequence[Any],
    *,
    instances: Sequence[int],
    iterations: int,
    models: Sequence[str],
    existing: Sequence[Mapping[str, Any]] = (),
    measure: bool = True,
    prices: Mapping[str, Price] | None = None,
    query_latency: float | None = None,
    tokens: bool = True,
) -> Estimate:
    """The work, tokens, cost and wall time of running `plans` (``TaskPlan``s) on
    `instances` for K = `iterations`, LLM methods once per model of `models`, after the
    `existing` records of the run folder (resume). `prices`: dollars per million tokens by
    model (:mod:`icpi.experiments.prices`); `query_latency`: seconds per endpoint query
    (default `ENDPOINT_QUERY_S`); `tokens`: count the prompts' tokens (module docstring)."""
    latency = ENDPOINT_QUERY_S if query_latency is None else float(query_latency)
    episodes: dict[tuple[str, str, str | None, int], list[Mapping[str, Any]]] = {}
    for r in existing:
        key = (str(r["task"]), str(r["method"]), r.get("model"), int(r["instance"]))
        episodes.setdefault(key, []).append(r)
    for recs in episodes.values():
        recs.sort(key=lambda r: int(r["iteration"]))
    recorded_rollout = rollout_seconds(existing)
    recorded_propose = proposal_seconds(existing)
    recorded_queries = queries_per_proposal(existing)
    result = Estimate(lines=[], query_latency=latency)
    unknown: list[str] = []
    uncounted: list[str] = []
    prompts: dict[tuple[str, str], Any] = {}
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
            left: list[int] = []  # proposals left per episode
            for seed in instances:
                r, p = _work_left(episodes.get((task.name, name, model, int(seed)), []),
                                  iterations)  # fmt: skip
                rollouts, proposals = rollouts + r, proposals + p
                left.append(p)
            key = (task.name, name, model)
            per_query = 0.0
            if llm:
                constrained = model == "embedded" and constrain != "off"
                per_query = recorded_queries.get(
                    name, QUERIES_PER_PROPOSAL.get(name, assumed_queries(plan, name, constrained))
                )
            endpoint = llm and model != "embedded"
            if key in recorded_propose:
                per_proposal, source = recorded_propose[key], "recorded"
            elif llm and model == "embedded":
                per_proposal, source = per_query * EMBEDDED_QUERY_S, "embedded model"
            elif llm:
                per_proposal = per_query * latency
                source = "guess" if query_latency is None else "stated"
            elif name in MEASURED_PROPOSE_S:
                per_proposal, source = MEASURED_PROPOSE_S[name], "measured here"
            else:
                per_proposal, source = 0.0, "unknown"
                unknown.append(name)
            queries = proposals * per_query
            line = Line(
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
                wait_seconds=proposals * per_proposal if endpoint else 0.0,
            )
            if llm:
                options = dict(getattr(plan, "options", {}).get(name, {}))
                samples = int(options.get("samples", 1))
                line.queries_low = float(proposals * samples)
                line.queries_high = float(
                    proposals * samples * (int(options.get("retries", 3)) + 1)
                )
                line.price = price_for(prices or {}, model)
                counts = _token_counts(plan, name, model, iterations, prompts) if tokens else None
                if counts is None:
                    if tokens:
                        uncounted.append(name)
                else:
                    # an episode with p proposals left runs proposals K - p + 1 .. K
                    prompt = sum(sum(counts.prompt[iterations - p :]) for p in left)
                    line.prompt_tokens = prompt
                    line.input_tokens = prompt * per_query
                    line.output_tokens = counts.reply * queries
                    line.token_source = counts.source
            result.lines.append(line)
    if unknown:
        result.notes.append(
            f"no proposal time known for {', '.join(dict.fromkeys(unknown))}: counted as 0 s"
        )
    if uncounted:
        result.notes.append(
            f"no tokens counted for {', '.join(dict.fromkeys(uncounted))} (its prompts cannot "
            "be built outside a run)"
        )
    if any(line.propose_source == "guess" for line in result.lines):
        result.notes.append(
            f"endpoint models: {ENDPOINT_QUERY_S:g} s per query is a guess (--query-latency S "
            "states your own); network and queueing time are not measured"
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


def _tokens(value: float | None) -> str:
    return "-" if value is None else f"{value:,.0f}"


def _dollars(value: float | None) -> str:
    return "-" if value is None else f"{value:,.2f}"


def rich_estimate(result: Estimate, concurrency: int = 1) -> Any:
    """The estimate as a terminal table: one row per (task, method, model), then totals;
    with `concurrency` > 1 also the time at that many episodes in flight."""
    from rich.markup import escape
    from rich.table import Table

    table = Table(title="Dry run: work left, tokens, cost and estimated wall time")
    columns = ["task", "method", "model", "rollouts", "LLM proposals", "LLM queries",
               "input tokens", "output tokens", "cost $", "time (serial)"]  # fmt: skip
    if concurrency > 1:
        columns.append(f"time at --concurrency {concurrency}")
    for column in columns:
        table.add_column(
            column,
            justify="left" if column in ("task", "method", "model") else "right",
            no_wrap=column in ("task", "method"),
        )
    for line in result.lines:
        llm = line.model is not None
        row = [
            line.task,
            line.method,
            escape(line.model or "-"),
            str(line.rollouts),
            str(line.proposals) if llm else "-",
            f"{line.queries:,.0f}" if llm else "-",
            _tokens(line.input_tokens) if llm else "-",
            _tokens(line.output_tokens) if llm else "-",
            _dollars(line.cost()) if llm else "-",
            format_seconds(line.seconds),
        ]
        if concurrency > 1:
            row.append(format_seconds(line.seconds_at(concurrency)))
        table.add_row(*row)
    table.add_section()
    total = [
        "total", "", "", str(result.rollouts), str(result.llm_proposals),
        f"{result.queries:,.0f}", _tokens(result.input_tokens), _tokens(result.output_tokens),
        _dollars(result.cost()), format_seconds(result.seconds),
    ]  # fmt: skip
    if concurrency > 1:
        total.append(format_seconds(result.seconds_at(concurrency)))
    table.add_row(*total)
    return table


@dataclass
class MethodTotal:
    """The LLM work of one (method, model) over every task."""

    method: str
    model: str
    proposals: int = 0
    queries: float = 0.0
    queries_low: float = 0.0
    queries_high: float = 0.0
    input_tokens: float | None = 0.0
    output_tokens: float | None = 0.0
    cost: float | None = None
    cost_low: float | None = None
    cost_high: float | None = None
    token_source: str = "-"


def method_totals(result: Estimate) -> list[MethodTotal]:
    """The LLM lines summed over tasks, per (method, model), in first-seen order."""
    totals: dict[tuple[str, str], MethodTotal] = {}
    for line in result.lines:
        if line.model is None:
            continue
        key = (line.method, line.model)
        if key not in totals:
            totals[key] = MethodTotal(line.method, line.model, token_source=line.token_source)
        total = totals[key]
        total.proposals += line.proposals
        total.queries += line.queries
        total.queries_low += line.queries_low
        total.queries_high += line.queries_high
        for name in ("input_tokens", "output_tokens"):
            value, have = getattr(line, name), getattr(total, name)
            setattr(total, name, None if value is None or have is None else have + value)
        for name, queries in (("cost", None), ("cost_low", line.queries_low),
                              ("cost_high", line.queries_high)):  # fmt: skip
            value, have = line.cost(queries), getattr(total, name)
            if value is not None:
                setattr(total, name, value + (have or 0.0))
    return list(totals.values())


def rich_method_totals(result: Estimate) -> Any:
    """Per LLM method and model over every task: proposals, queries (with their bounds),
    input and output tokens and the cost (with its bounds)."""
    from rich.markup import escape
    from rich.table import Table

    table = Table(title="Dry run per LLM method and model (all tasks)")
    columns = ["method", "model", "LLM proposals", "LLM queries (least..most)", "input tokens",
               "output tokens", "tokens counted", "cost $ (least..most)"]  # fmt: skip
    for column in columns:
        table.add_column(column, justify="left" if column in ("method", "model",
                         "tokens counted") else "right", no_wrap=column == "method")  # fmt: skip
    for total in method_totals(result):
        bounds = f"{total.queries:,.0f} ({total.queries_low:,.0f}..{total.queries_high:,.0f})"
        cost = _dollars(total.cost)
        if total.cost is not None:
            cost += f" ({_dollars(total.cost_low)}..{_dollars(total.cost_high)})"
        table.add_row(
            total.method, escape(total.model), f"{total.proposals:,}", bounds,
            _tokens(total.input_tokens), _tokens(total.output_tokens), total.token_source, cost,
        )  # fmt: skip
    return table


def summary_text(result: Estimate, concurrency: int = 1) -> str:
    """The one-line total of a dry run."""
    text = (
        f"dry run: {result.rollouts} rollouts, {result.llm_proposals} LLM proposals (about "
        f"{result.queries:,.0f} queries), about {result.input_tokens:,.0f} input and "
        f"{result.output_tokens:,.0f} output tokens"
    )
    cost = result.cost()
    if cost is not None:
        text += (
            f", ${cost:,.2f} at the given prices (${result.cost('low'):,.2f} if every reply "
            f"parses at once, ${result.cost('high'):,.2f} if every proposal uses all retries)"
        )
    text += f"; about {format_seconds(result.seconds)} one episode at a time"
    if concurrency > 1:
        text += f", {format_seconds(result.seconds_at(concurrency))} at --concurrency {concurrency}"
    if any(line.wait_seconds for line in result.lines):
        text += f" ({result.query_latency:g} s per endpoint query)"
    return text + "; nothing was run"


def rate_note(result: Estimate, concurrency: int) -> str | None:
    """Queries and tokens per minute the run asks of its endpoints, to compare with an
    account's rate limits (None without endpoint queries)."""
    wait = [line for line in result.lines if line.wait_seconds]
    if not wait:
        return None
    minutes = sum(line.seconds_at(concurrency) for line in wait) / 60.0
    if minutes <= 0:
        return None
    queries = sum(line.queries for line in wait)
    tokens = sum((line.input_tokens or 0.0) + (line.output_tokens or 0.0) for line in wait)
    return (
        f"at --concurrency {concurrency} and {result.query_latency:g} s per query, the "
        f"endpoint episodes ask about {queries / minutes:,.0f} requests and "
        f"{tokens / minutes:,.0f} tokens per minute; an account whose rate limits are lower "
        "is answered HTTP 429, icpi waits as asked (Retry-After) and the run takes longer"
    )
