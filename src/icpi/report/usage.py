"""What a run's language models were asked, and what it cost: per LLM method and model, the
proposals, the queries the model answered, the replies served from the response cache, the
input (prompt) and output (completion) tokens of the queries, and the cost at given prices.

Read from the records: every proposal of an LLM method records ``proposal.usage`` (queries,
cached, prompt_tokens, completion_tokens; `icpi.methods.llm_attempts`). Records written before
icpi recorded usage hold only their ``attempts``: their queries are counted from them and their
tokens are unknown (a row then says how many queries lack counts, and shows no cost). A reply
from the cache cost nothing: its tokens are not counted. Cost = input tokens x input price +
output tokens x output price, prices in dollars per million tokens given by the user
(:mod:`icpi.experiments.prices`); a model without a price has no cost.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from icpi.experiments.prices import Price, price_for


@dataclass
class UsageRow:
    """The LLM usage of one (method, model) over a run's records."""

    method: str
    model: str
    api: str | None
    proposals: int = 0
    queries: int = 0
    cached: int = 0
    prompt_tokens: int = 0
    completion_tokens: int = 0
    #: queries whose token counts are unknown (old records, a backend that reports none)
    uncounted: int = 0
    price: Price | None = None

    @property
    def cost(self) -> float | None:
        """Dollars at the row's price; None without a price or with uncounted queries."""
        if self.price is None or self.uncounted:
            return None
        return self.price.cost(self.prompt_tokens, self.completion_tokens)


def _count(value: Any) -> int | None:
    return value if isinstance(value, int) and not isinstance(value, bool) else None


def usage_rows(
    records: Iterable[Mapping[str, Any]], prices: Mapping[str, Price] | None = None
) -> list[UsageRow]:
    """One row per (method, model) of the LLM proposals in `records`, in first-seen order."""
    rows: dict[tuple[str, str], UsageRow] = {}
    for record in records:
        model, info = record.get("model"), record.get("proposal")
        if model is None or not isinstance(info, Mapping):
            continue
        key = (str(record["method"]), str(model))
        row = rows.get(key)
        if row is None:
            row = rows[key] = UsageRow(
                key[0], key[1], record.get("api"), price=price_for(prices or {}, key[1])
            )
        row.proposals += 1
        usage = info.get("usage")
        attempts = info.get("attempts")
        if isinstance(usage, Mapping) and _count(usage.get("queries")) is not None:
            queries = int(usage["queries"])
            row.queries += queries
            row.cached += _count(usage.get("cached")) or 0
            prompt, completion = (
                _count(usage.get("prompt_tokens")), _count(usage.get("completion_tokens"))
            )  # fmt: skip
            if prompt is None or completion is None:
                row.uncounted += queries
            else:
                row.prompt_tokens += prompt
                row.completion_tokens += completion
        elif isinstance(attempts, list):  # before usage was recorded: count the attempts
            fresh = [a for a in attempts if not (isinstance(a, Mapping) and a.get("cached"))]
            row.queries += len(fresh)
            row.cached += len(attempts) - len(fresh)
            row.uncounted += len(fresh)
        elif _count(attempts) is not None:  # the oldest records: a number of attempts
            row.queries += int(attempts)
            row.uncounted += int(attempts)
    return list(rows.values())


def usage_notes(rows: Iterable[UsageRow]) -> list[str]:
    """What a reader of the usage table must know (missing prices, uncounted tokens)."""
    notes = []
    rows = list(rows)
    unpriced = sorted({r.model for r in rows if r.price is None and r.queries})
    if unpriced:
        from icpi.llm import LLMError, spec_model_name

        names = []
        for spec in unpriced:
            try:
                names.append(spec_model_name(spec))
            except LLMError:
                names.append(spec)
        notes.append(
            "no cost without a price: give --price MODEL=IN,OUT (dollars per million input and "
            f"output tokens) or --prices FILE for {', '.join(dict.fromkeys(names))}"
        )
    uncounted = sum(r.uncounted for r in rows)
    if uncounted:
        notes.append(
            f"{uncounted} queries have no token counts (records written before icpi recorded "
            "usage, or a backend that reports none): their rows show the tokens counted and no "
            "cost"
        )
    return notes


USAGE_COLUMNS = ("method", "model", "API", "proposals", "queries", "cached", "input tokens",
                 "output tokens", "cost $")  # fmt: skip


def _cells(row: UsageRow) -> list[str]:
    uncounted = f" (+{row.uncounted} uncounted)" if row.uncounted else ""
    return [
        row.method,
        row.model,
        row.api or "-",
        f"{row.proposals:,}",
        f"{row.queries:,}",
        f"{row.cached:,}",
        f"{row.prompt_tokens:,}{uncounted}",
        f"{row.completion_tokens:,}{uncounted}",
        "-" if row.cost is None else f"{row.cost:,.4f}",
    ]


def _total(rows: list[UsageRow]) -> list[str]:
    costs = [r.cost for r in rows if r.queries]
    cost = "-" if not costs or None in costs else f"{sum(costs):,.4f}"
    return ["total", "", "", f"{sum(r.proposals for r in rows):,}",
            f"{sum(r.queries for r in rows):,}", f"{sum(r.cached for r in rows):,}",
            f"{sum(r.prompt_tokens for r in rows):,}",
            f"{sum(r.completion_tokens for r in rows):,}", cost]  # fmt: skip


def usage_markdown(rows: list[UsageRow]) -> str:
    """The usage table as markdown, with a legend."""
    lines = [
        "LLM queries and tokens per method and model. queries: requests the model answered; "
        "cached: replies served from the response cache (no request, no cost); input and "
        "output tokens of the queries as the servers reported them; cost at the given prices "
        "(dollars per million tokens).",
        "",
        "| " + " | ".join(USAGE_COLUMNS) + " |",
        "|" + "|".join("---" for _ in USAGE_COLUMNS) + "|",
    ]
    lines += ["| " + " | ".join(_cells(r)) + " |" for r in rows]
    lines.append("| " + " | ".join(_total(rows)) + " |")
    return "\n".join(lines) + "\n"


def usage_csv(rows: list[UsageRow]) -> str:
    """The usage table as CSV (plain numbers; cost empty when unknown)."""
    import csv
    import io

    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(["method", "model", "api", "proposals", "queries", "cached",
                     "input_tokens", "output_tokens", "uncounted_queries", "cost_usd"])  # fmt: skip
    for r in rows:
        writer.writerow([r.method, r.model, r.api or "", r.proposals, r.queries, r.cached,
                         r.prompt_tokens, r.completion_tokens, r.uncounted,
                         "" if r.cost is None else repr(r.cost)])  # fmt: skip
    return buffer.getvalue()


def rich_usage(rows: list[UsageRow]) -> Any:
    """The usage table for the terminal."""
    from rich.markup import escape
    from rich.table import Table

    table = Table(title="LLM queries, tokens and cost per method and model")
    for column in USAGE_COLUMNS:
        table.add_column(column, justify="left" if column in ("method", "model", "API")
                         else "right", no_wrap=column == "method")  # fmt: skip
    for row in rows:
        table.add_row(*map(escape, _cells(row)))
    table.add_section()
    table.add_row(*_total(rows))
    return table
