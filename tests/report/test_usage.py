"""The usage table: queries, cached replies, tokens and cost per LLM method and model."""

from __future__ import annotations

import pytest

from icpi.experiments.prices import Price
from icpi.report.usage import usage_notes, usage_rows


def record(method, model, proposal, api="chat"):
    return {"method": method, "model": model, "api": api, "proposal": proposal}


def proposal(queries, cached=0, prompt=100, completion=10):
    return {"usage": {"queries": queries, "cached": cached, "prompt_tokens": prompt,
                      "completion_tokens": completion}}  # fmt: skip


def test_rows_sum_queries_tokens_and_cost_per_method_and_model():
    records = [
        record("icpi", "openai:gpt-4o", None),  # iteration 0: no proposal
        record("icpi", "openai:gpt-4o", proposal(1)),
        record("icpi", "openai:gpt-4o", proposal(2, prompt=300, completion=20)),
        record(
            "icpi", "openai:gpt-4o-mini@http://h/v1", proposal(0, cached=1, prompt=0, completion=0)
        ),  # fmt: skip
        record("knn-5", None, {"something": 1}, api=None),
    ]
    rows = usage_rows(records, {"gpt-4o": Price(2.5, 10.0)})
    assert [(r.method, r.model) for r in rows] == [
        ("icpi", "openai:gpt-4o"), ("icpi", "openai:gpt-4o-mini@http://h/v1")
    ]  # fmt: skip
    gpt, mini = rows
    assert (gpt.proposals, gpt.queries, gpt.cached) == (2, 3, 0)
    assert (gpt.prompt_tokens, gpt.completion_tokens) == (400, 30)
    assert gpt.cost == pytest.approx((400 * 2.5 + 30 * 10.0) / 1e6)
    assert (mini.queries, mini.cached, mini.cost) == (0, 1, None)  # no price: no cost
    assert usage_notes(rows) == []  # the cached-only row asked nothing: it needs no price
    rows = usage_rows(records[:3])
    (note,) = usage_notes(rows)
    assert "--price MODEL=IN,OUT" in note and "for gpt-4o" in note


def test_old_records_count_their_attempts_and_say_their_tokens_are_unknown():
    records = [
        record("icpi", "embedded", {"attempts": [{"cached": False}, {"cached": True}]}),
        record("icpi", "embedded", {"attempts": 3}),
    ]
    (row,) = usage_rows(records, {"embedded": Price(0.0, 0.0)})
    assert (row.queries, row.cached, row.uncounted) == (4, 1, 4)
    assert row.cost is None
    notes = usage_notes([row])
    assert any("4 queries have no token counts" in n for n in notes)
