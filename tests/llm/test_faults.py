"""Endpoint faults against a real local llama.cpp server behind a fault-injecting proxy.

The documented behaviour (icpi.llm.openai_compat): connection errors, timeouts, 429, 5xx and
bodies that are not a completion are retried with backoff (Retry-After honoured); other
statuses are not; the final LLMError names the URL, the attempts and the last status.
"""

from __future__ import annotations

import json
import re
import time

import pytest
from fault_proxy import FaultProxy

from icpi.llm.base import CompletionRequest, LLMError
from icpi.llm.openai_compat import OpenAICompatible

pytestmark = pytest.mark.llm

REQUEST = CompletionRequest("a b c a b c a b c a b", max_tokens=6)


@pytest.fixture(scope="module")
def upstream(local_llm_server):
    """(server, its reply to REQUEST, seconds that reply took)."""
    server = local_llm_server(1)
    started = time.monotonic()
    reference = OpenAICompatible("gemma", server.url, retries=0).generate(REQUEST).text
    return server, reference, time.monotonic() - started


@pytest.fixture
def proxy(upstream):
    p = FaultProxy(upstream[0].url)
    yield p
    p.close()


def client(proxy, **options):
    settings = {"timeout": 60.0, "retries": 3, "backoff": 0.01, "max_backoff": 0.05}
    return OpenAICompatible("gemma", proxy.url, **(settings | options))


def posts(proxy):
    return [fault for method, _, fault in proxy.seen if method == "POST"]


@pytest.mark.parametrize("fault", ["reset", "500", "503", "429:0.2", "malformed", "cut"])
def test_a_transient_fault_is_retried_and_gives_the_real_reply(upstream, proxy, fault):
    proxy.start().faults = [fault]
    assert client(proxy).generate(REQUEST).text == upstream[1]
    assert posts(proxy) == [fault, "forward"] and proxy.forwarded == 1


def test_a_hanging_server_times_out_and_the_retry_gets_the_reply(upstream, proxy):
    proxy.start().faults = ["hang"]
    # room for the real answer on a busy machine, below the 120 s after which the proxy's
    # hang gives up and closes the connection (which would end the wait early)
    timeout = min(max(3.0, 10 * upstream[2]), 100.0)
    started = time.monotonic()
    assert client(proxy, timeout=timeout).generate(REQUEST).text == upstream[1]
    assert time.monotonic() - started >= timeout and posts(proxy) == ["hang", "forward"]


def test_a_refused_connection_is_retried_until_the_server_listens(upstream, proxy):
    proxy.start_after(0.4)
    model = client(proxy, retries=8, backoff=0.1, max_backoff=0.2)
    assert model.generate(REQUEST).text == upstream[1]
    assert posts(proxy) == ["forward"]  # the refused attempts never reached the proxy


def test_retry_after_is_honoured(upstream, proxy):
    proxy.start().faults = ["429:1"]
    started = time.monotonic()
    assert client(proxy).generate(REQUEST).text == upstream[1]
    assert time.monotonic() - started >= 1.0  # the backoff alone would be 0.05 s


def test_a_retry_after_beyond_the_limit_fails_at_once(proxy):
    proxy.start().faults = ["429:999"]
    started = time.monotonic()
    with pytest.raises(LLMError, match=r"asked to wait 999 s.*HTTP 429"):
        client(proxy, max_retry_after=30).generate(REQUEST)
    assert time.monotonic() - started < 10 and posts(proxy) == ["429:999"]


@pytest.mark.parametrize(
    "fault, last",
    [
        ("reset", "connection failed"),
        ("500", "HTTP 500: injected 500"),
        ("429:0", "HTTP 429"),
        ("malformed", "answered with a body that is not JSON"),
        ("cut", "connection failed"),
        ("hang", r"no answer within 0.5 s \(timeout\)"),
    ],
)
def test_a_lasting_fault_ends_in_an_llm_error_naming_url_attempts_and_status(proxy, fault, last):
    proxy.start().always = fault
    with pytest.raises(LLMError) as caught:
        client(proxy, retries=2, timeout=0.5 if fault == "hang" else 60).generate(REQUEST)
    message = str(caught.value)
    assert f"{proxy.url}/completions (model 'gemma') failed after 3 attempts" in message
    assert re.search(f"last: {last}", message), message
    assert posts(proxy) == [fault] * 3


def test_a_refused_connection_that_lasts_names_the_url(proxy):
    with pytest.raises(LLMError, match=f"{proxy.url}/completions.*3 attempts.*refused"):
        client(proxy, retries=2).generate(REQUEST)


@pytest.mark.parametrize("status", ["400", "401", "404"])
def test_a_client_error_is_not_retried(proxy, status):
    proxy.start().always = status
    with pytest.raises(LLMError, match=f"answered HTTP {status}: injected {status}"):
        client(proxy).generate(REQUEST)
    assert posts(proxy) == [status]


def test_the_server_kind_is_read_through_the_proxy_and_the_grammar_applies(upstream, proxy):
    proxy.start()
    model = client(proxy, constrain="on")
    assert model.server_kind == "llama.cpp" and model.accepts_grammar
    grammar = 'root ::= [0-9] " " [0-9]'
    reply = model.generate(CompletionRequest("digits: 1 2 3 4 5 6", max_tokens=16, grammar=grammar))
    assert len(reply.text) == 3 and reply.text[0].isdigit() and reply.text[2].isdigit()


def test_a_run_stopped_by_a_fault_resumes_to_the_records_of_an_undisturbed_run(
    upstream, proxy, tmp_path
):
    from icpi.experiments import build_plans, run_benchmark

    proxy.start()
    spec = f"openai-text:gemma@{proxy.url}"
    settings = {"retries": 1, "timeout": 600, "cache": False}  # no reply from a cache

    def run(out):
        plans = build_plans(["slide"], ["icpi"], models=[spec], model_options=settings)
        run_benchmark(plans, instances=[1000], iterations=2, out=out)
        return out / "results.jsonl"

    def records(path):  # every field but the timings
        rows = [json.loads(line) for line in path.read_text().splitlines()]
        for row in rows:
            for key in ("propose_s", "rollout_s", "time"):
                row.pop(key)
            row["rollout_info"].pop("wall_time_s", None)
        return rows

    undisturbed = records(run(tmp_path / "a"))
    proxy.always, proxy.after = "500", proxy.forwarded + 1  # the 2nd request on fails
    with pytest.raises(LLMError, match="HTTP 500"):
        run(tmp_path / "b")
    stopped = records(tmp_path / "b" / "results.jsonl")
    assert 1 <= len(stopped) < len(undisturbed)
    proxy.always = None
    assert records(run(tmp_path / "b")) == undisturbed
