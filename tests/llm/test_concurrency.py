"""Backends called from several threads at once (the runner's --concurrency)."""

from __future__ import annotations

import time
from concurrent.futures import ThreadPoolExecutor

import pytest
from fake_server import FakeServer

from icpi.llm.base import Completion, CompletionRequest, LanguageModel
from icpi.llm.cache import CachedModel, ResponseCache
from icpi.llm.openai_compat import OpenAICompatible


def test_one_endpoint_model_serves_many_threads_at_once():
    server = FakeServer()
    server.reply = lambda body: body["prompt"][::-1]
    server.delay = 0.2
    try:
        model = OpenAICompatible("gemma", server.url, timeout=30, retries=0)
        prompts = [f"prompt {i}" for i in range(16)]
        with ThreadPoolExecutor(8) as pool:
            texts = list(pool.map(lambda p: model.generate(CompletionRequest(p)).text, prompts))
    finally:
        server.close()
    assert texts == [p[::-1] for p in prompts]  # every thread got its own reply
    assert server.peak >= 4  # and the requests were in flight together


class Slow(LanguageModel):
    name = "slow"

    def __init__(self):
        self.calls = 0

    def generate(self, request):
        time.sleep(0.01)
        self.calls += 1
        return Completion(f"{request.prompt}!")


def test_a_cached_model_serves_many_threads_at_once(tmp_path):
    model = CachedModel(Slow(), ResponseCache(tmp_path))
    prompts = [str(i % 20) for i in range(200)]
    with ThreadPoolExecutor(8) as pool:
        texts = list(pool.map(lambda p: model.generate(CompletionRequest(p)).text, prompts))
    assert texts == [f"{p}!" for p in prompts]
    assert model.cache.info().entries == 20


@pytest.mark.llm
def test_the_local_server_answers_from_several_slots_as_it_does_serially(local_llm_server):
    import json
    import urllib.request

    server = local_llm_server(2)
    with urllib.request.urlopen(server.url.removesuffix("/v1") + "/props", timeout=30) as r:
        assert json.load(r)["total_slots"] == 2
    model = OpenAICompatible("gemma", server.url, timeout=600, retries=0)
    requests = [CompletionRequest(f"{w} {w} {w} {w}", max_tokens=4) for w in ("a", "b", "c", "d")]
    serial = [model.generate(r).text for r in requests]
    with ThreadPoolExecutor(4) as pool:
        together = list(pool.map(lambda r: model.generate(r).text, requests))
    assert together == serial
