"""The OpenAI-compatible backend against a tiny local /v1/completions server."""

from __future__ import annotations

import socket

import pytest
from fake_server import FakeServer

from icpi.llm import make_model
from icpi.llm.base import CompletionRequest, LLMError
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
    assert model.name == f"openai-text:gemma@{server.url}"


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
    model = make_model("openai-text:gemma")
    assert model.complete("x") == " 0.004 -0.011 -0.060"
    assert server.requests[0]["model"] == "gemma"
    assert server.requests[0]["auth"] == "Bearer sk-test"


def test_make_model_takes_the_url_after_the_at_sign(server):
    model = make_model(f"openai-text:my-model@{server.url}")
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


GRAMMAR = 'root ::= "1"'


def serve_models(server, owner, version=None):
    server.pages["/v1/models"] = {"object": "list", "data": [{"id": "m", "owned_by": owner}]}
    if version is not None:
        server.pages["/version"] = {"version": version}


@pytest.mark.parametrize(
    "owner, version, field",
    [
        ("llamacpp", None, "grammar"),
        ("vllm", "0.11.0", "structured_outputs"),
        ("vllm", "0.24.1", "structured_outputs"),
        ("vllm", None, "structured_outputs"),
        ("vllm", "0.8.5", "guided_grammar"),
    ],
)
def test_the_grammar_goes_where_the_server_kind_takes_it(server, owner, version, field):
    serve_models(server, owner, version)
    model = OpenAICompatible("m", server.url, timeout=5, retries=0)
    assert model.accepts_grammar and model.server_kind == {"llamacpp": "llama.cpp"}.get(
        owner, owner
    )
    model.generate(CompletionRequest("x", grammar=GRAMMAR))
    body = server.requests[-1]
    expected = {"grammar": GRAMMAR} if field == "structured_outputs" else GRAMMAR
    assert body[field] == expected
    assert not {"grammar", "structured_outputs", "guided_grammar"} - {field} & set(body)
    model.generate(CompletionRequest("x"))  # no grammar asked: none sent
    assert not {"grammar", "structured_outputs", "guided_grammar"} & set(server.requests[-1])
    assert server.requests[-1]["cache_prompt"] is False


def test_auto_sends_no_grammar_to_a_server_of_unknown_kind_and_on_refuses_it(server):
    serve_models(server, "ollama")
    model = make_model(f"openai-text:m@{server.url}")  # auto
    assert model.accepts_grammar is False and model.server_kind == "unknown"
    with pytest.raises(LLMError, match="does not take a grammar"):
        model.generate(CompletionRequest("x", grammar=GRAMMAR))
    with pytest.raises(LLMError, match="constrain is on.*not a llama.cpp or vLLM server"):
        make_model(f"openai-text:m@{server.url}", constrain="on")
    del server.pages["/v1/models"]  # no /models page at all: unknown too
    assert OpenAICompatible("m", server.url, timeout=5, retries=0).accepts_grammar is False


def test_constrain_off_never_asks_the_server_what_it_is(server):
    model = make_model(f"openai-text:m@{server.url}", constrain="off")
    assert model.accepts_grammar is False and model.server_kind == "unprobed"
    assert server.requests == []


def test_openai_itself_takes_no_grammar():
    model = OpenAICompatible("gpt-4o", "https://api.openai.com/v1", constrain="auto")
    assert model.accepts_grammar is False  # decided without a request
    with pytest.raises(LLMError, match="constrain is on.*OpenAI"):
        OpenAICompatible("gpt-4o", "https://api.openai.com/v1", constrain="on")


def test_a_server_rejecting_the_grammar_says_to_try_constrain_off(server):
    serve_models(server, "llamacpp")
    server.status = 400
    server.body = {"error": {"message": "failed to parse grammar", "type": "invalid_request"}}
    model = OpenAICompatible("m", server.url, timeout=5, retries=3)
    with pytest.raises(LLMError, match="HTTP 400: failed to parse grammar.*constrain off"):
        model.generate(CompletionRequest("x", grammar="root ::= ((("))
    assert len([r for r in server.requests if r.get("method") != "GET"]) == 1  # not retried


def test_bad_options_are_refused():
    with pytest.raises(LLMError, match="constrain must be one of auto, on, off"):
        OpenAICompatible("m", "http://127.0.0.1:1/v1", constrain="yes")
    with pytest.raises(LLMError, match="timeout must be a positive"):
        OpenAICompatible("m", "http://127.0.0.1:1/v1", timeout=0)
    with pytest.raises(LLMError, match="retries must be an integer >= 0"):
        OpenAICompatible("m", "http://127.0.0.1:1/v1", retries=-1)
    with pytest.raises(LLMError, match="constrain must be one of"):
        make_model("embedded", constrain="maybe")
