"""ICPI, ICSI and In-Weights through the chat API of a real llama.cpp server (the embedded
model behind `icpi.llm.local_server`): records, resume, the response cache and concurrency.

The 270M base model answers chat poorly (docs/language-models.md); what it answered, and
every fallback, is recorded all the same, and that is what these tests look at.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "llm"))
from fault_proxy import FaultProxy  # noqa: E402

from icpi.experiments import (  # noqa: E402
    ThreadPool,
    build_plans,
    read_results,
    run_benchmark,
)
from icpi.llm.base import LLMError  # noqa: E402

pytestmark = pytest.mark.llm

METHODS = ["icpi", "icsi", "in-weights"]
TIMING = ("propose_s", "rollout_s", "time")


@pytest.fixture(scope="module")
def proxy(local_llm_server):
    """The local chat server (2 slots) behind a proxy that counts the chat requests it
    forwards (and injects faults when told)."""
    p = FaultProxy(local_llm_server(2).url).start()
    yield p
    p.close()


def run(url, out, *, cache=False, pool=None, retries=0):
    options = {"cache": cache, "retries": retries, "timeout": 600}
    plans = build_plans(["slide"], METHODS, models=[f"openai:gemma@{url}"], model_options=options)
    run_benchmark(plans, instances=[1000], iterations=1, out=out, pool=pool)
    return read_results(out)


def comparable(records, *, costs=True):
    """Records without timings, in a fixed order (threads write in any order); without the
    cached flags and the proposals' costs too when `costs` is False."""
    rows = []
    for record in json.loads(json.dumps(records)):
        row = {k: v for k, v in record.items() if k not in TIMING}
        row["rollout_info"] = {
            k: v for k, v in (row["rollout_info"] or {}).items() if k != "wall_time_s"
        }
        if not costs and row["proposal"]:
            row["proposal"].pop("usage")
            for attempt in row["proposal"]["attempts"]:
                attempt.pop("cached")
        rows.append(row)
    return sorted(rows, key=lambda r: (r["method"], r["iteration"]))


@pytest.fixture(scope="module")
def first(proxy, tmp_path_factory):
    cache = tmp_path_factory.mktemp("cache")
    before = proxy.forwarded
    records = run(proxy.url, tmp_path_factory.mktemp("run") / "a", cache=cache)
    return records, cache, proxy.forwarded - before


def test_records_hold_messages_replies_usage_and_fingerprint(first):
    records, _, calls = first
    assert {r["method"] for r in records} == set(METHODS) and len(records) == 6
    queries = 0
    for record in records:
        assert record["api"] == "chat" and record["model"].startswith("openai:gemma@")
        if record["iteration"] == 0:
            continue
        info = record["proposal"]
        assert info["messages"] == [{"role": "user", "content": info["prompt"]}]
        assert info["usage"]["queries"] == len(info["attempts"]) >= 1
        queries += info["usage"]["queries"]
        for attempt in info["attempts"]:
            assert attempt["api"] == "chat" and isinstance(attempt["reply"], str)
            sent = attempt["request"]
            assert sent["max_completion_tokens"] == 48 and sent["stop"][0] == "\n"
            assert "messages" not in sent and "max_tokens" not in sent
            # a llama.cpp server: greedy parity fields and the method's grammar
            assert sent["top_k"] in (1, 40) and sent["cache_prompt"] is False and sent["grammar"]
            assert attempt["finish_reason"] in ("stop", "length")
            assert attempt["system_fingerprint"]  # llama.cpp's build
            usage = attempt["usage"]
            assert usage["prompt_tokens"] > 50 and usage["completion_tokens"] >= 1
        assert info["usage"]["prompt_tokens"] == sum(
            a["usage"]["prompt_tokens"] for a in info["attempts"]
        )
        # parsed or fell back: either way it is written down
        assert isinstance(info["fallback"], bool)
    assert queries == calls  # every chat request the server answered is in the records


def test_a_rerun_is_served_from_the_cache(proxy, first, tmp_path):
    records, cache, _ = first
    before = proxy.forwarded
    again = run(proxy.url, tmp_path / "b", cache=cache)
    assert proxy.forwarded == before  # no chat request reached the server
    attempts = [a for r in again if r["proposal"] for a in r["proposal"]["attempts"]]
    assert attempts and all(a["cached"] for a in attempts)
    assert {r["proposal"]["usage"]["queries"] for r in again if r["proposal"]} == {0}
    # the same records, replies, usage and fingerprints but for the cached flags and costs
    assert comparable(again, costs=False) == comparable(records, costs=False)


def test_a_run_stopped_by_a_fault_resumes_and_concurrency_changes_nothing(proxy, first, tmp_path):
    records, _, _ = first
    try:
        proxy.always, proxy.after = "500", proxy.forwarded + 2  # the 3rd chat request on fails
        with pytest.raises(LLMError, match="HTTP 500"):
            run(proxy.url, tmp_path / "c")
        stopped = read_results(tmp_path / "c")
        assert 1 <= len(stopped) < len(records)
    finally:
        proxy.always = None
    resumed = run(proxy.url, tmp_path / "c")
    assert comparable(resumed) == comparable(records)  # resumed: the serial run bit for bit
    before = proxy.forwarded
    together = run(proxy.url, tmp_path / "d", pool=ThreadPool(3))
    # 3 episodes in flight on 2 slots: every record is there and complete, the questions of
    # iteration 1 are the serial run's (same history); the replies may differ, since llama.cpp
    # batches prompts evaluated at the same moment (docs/language-models.md)
    assert [(r["method"], r["iteration"]) for r in comparable(together)] == [
        (r["method"], r["iteration"]) for r in comparable(records)
    ]
    first_prompts = {r["method"]: r["proposal"]["messages"] for r in records
                     if r["iteration"] == 1}  # fmt: skip
    for record in together:
        if record["iteration"] == 1:
            assert record["proposal"]["messages"] == first_prompts[record["method"]]
        if record["proposal"]:
            assert all(a["usage"]["prompt_tokens"] > 0 for a in record["proposal"]["attempts"])
    asked = sum(r["proposal"]["usage"]["queries"] for r in together if r["proposal"])
    assert asked == proxy.forwarded - before
