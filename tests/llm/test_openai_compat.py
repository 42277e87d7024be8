"""The OpenAI-compatible backend against a tiny local /v1/completions server."""

from __future__ import annotations

import socket

import pytest
from fake_server import FakeServer

from icpi.llm import make_model
from icpi.llm.base import LLMError
from icpi.llm.openai_compat import OpenAICompatible


@pytest.fixture
def server():
    s = FakeServer()
    yield s
    s.close()


def test_a_greedy_completion_sends_llama_cpp_parity_settings(server):
    model = OpenAICompatible("gemma", server.url, timeout=5, retries=0)
    assert model.complete("INPUTS;", ("\n",), 32) == " 0.004 -0.011 -0.060"
    (request,) = server.requests
    assert request["path"] == "/v1/completions"
    assert request["model"] == "gemma" and request["prompt"] == "INPUTS;"
    assert request["temperature"] == 0.0 and request["max_tokens"] == 32
    assert request["stop"] == ["\n"]
    assert request["top_k"] == 1 and request["repeat_penalty"] == 1.0
    assert model.name == f"openai:gemma@{server.url}"


def test_a_sampled_completion_sends_its_temperature_and_seed(server):
    model = OpenAICompatible("gemma", server.url, timeout=5, retries=0)
    model.complete("x", temperature=0.7, seed=123)
    request = server.requests[0]
    assert request["temperature"] == 0.7 and request["seed"] == 123
    assert request["top_k"] != 1


def test_openai_itself_gets_no_llama_cpp_fields():
    assert OpenAICompatible("gpt-4o", "https://api.openai.com/v1").llama_extras is False


def test_base_url_and_key_come_from_the_environment(server, monkeypatch):
    monkeypatch.setenv("OPENAI_BASE_URL", server.url)
    monkeypatch.setenv("OPENAI_API_KEY", "sk-test")
    model = make_model("openai:gemma")
    assert model.complete("x") == " 0.004 -0.011 -0.060"
    assert server.requests[0]["model"] == "gemma"
    assert server.requests[0]["auth"] == "Bearer sk-test"


def test_make_model_takes_the_url_after_the_at_sign(server):
    model = make_model(f"openai:my-model@{server.url}")
    assert isinstance(model, OpenAICompatible)
    assert model.base_url == server.url and model.model == "my-model"


def closed_port_url() -> str:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    return f"http://127.0.0.1:{port}/v1"


def test_an_endpoint_that_is_down_raises_llm_error_naming_the_url():
    url = closed_port_url()
    model = OpenAICompatible("gemma", url, timeout=2, retries=1)
    with pytest.raises(LLMError, match=f"{url}/completions.*connection failed.*refused"):
        model.complete("x")


def test_a_server_error_raises_llm_error_with_the_status(server):
    server.status = 500
    server.body = {"error": {"message": "model exploded", "type": "server_error"}}
    model = OpenAICompatible("gemma", server.url, timeout=5, retries=0)
    with pytest.raises(LLMError, match="HTTP 500.*model exploded"):
        model.complete("x")


@pytest.mark.parametrize("body", [{"choices": []}, {"nothing": 1}, "not json at all"])
def test_an_answer_without_a_completion_raises_llm_error(server, body):
    server.body = body
    model = OpenAICompatible("gemma", server.url, timeout=5, retries=0)
    with pytest.raises(LLMError, match="completion"):
        model.complete("x")


@pytest.mark.parametrize("spec", ["", "gpt-4o", "openai:", "openai:m@", "llama:x", "embedded:x"])
def test_an_unknown_spec_lists_the_accepted_forms(spec):
    with pytest.raises(LLMError, match="openai:MODEL@BASE_URL"):
        make_model(spec)


def test_a_bad_url_is_refused():
    with pytest.raises(LLMError, match="not an http"):
        OpenAICompatible("m", "127.0.0.1:8080")


@pytest.mark.llm
def test_a_real_llama_cpp_server_gives_the_in_process_greedy_answer():
    # xllamacpp's in-process server also listens on a local HTTP port: a real llama.cpp
    # server, which must accept the extra sampling fields and answer the same greedy text
    from icpi.llm.embedded import EmbeddedGemma

    embedded = EmbeddedGemma()
    url = str(embedded._server.listening_address).rstrip("/")
    if not url.startswith("http"):
        url = f"http://{url}"
    remote = OpenAICompatible("gemma", f"{url}/v1", timeout=120, retries=0)
    prompt = "a b c a b c a b c a b"
    assert remote.complete(prompt, max_tokens=16) == embedded.complete(prompt, max_tokens=16)
