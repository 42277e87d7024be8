"""The chat backend through the real openai SDK against a fake of what only OpenAI does:
the chat-only 404, refused parameters, 429 with Retry-After, fingerprints and usage."""

from __future__ import annotations

import time

import numpy as np
import pytest
from fake_openai import NOT_FOR_CHAT, NOT_FOR_COMPLETIONS, FakeOpenAI

from icpi.llm import make_model, spec_api, spec_model_name, tokens
from icpi.llm.base import CompletionRequest, LLMError
from icpi.llm.openai_chat import OpenAIChat
from icpi.llm.openai_compat import OpenAICompatible

PROMPT = "Patterns are provided per-line as: INPUTS;OUTPUTS\n\n0.1 0.2;0.3\n\n0.5 0.6;"


@pytest.fixture
def api():
    fake = FakeOpenAI()
    yield fake
    fake.close()


def chat(api, model="gpt-4o", **options):
    return make_model(f"openai:{model}@{api.url}", retries=options.pop("retries", 0), **options)


def test_the_spec_selects_the_api():
    assert spec_api("openai:gpt-4o") == "chat" and spec_api("openai:gpt-4o@http://h/v1") == "chat"
    assert spec_api("openai-text:gemma@http://h/v1") == "completions"
    assert spec_api("embedded") == "completions"
    assert spec_model_name("openai:gpt-4o-mini@http://h:1/v1") == "gpt-4o-mini"
    assert spec_model_name("openai-text:gemma") == "gemma"
    assert isinstance(make_model("openai:gpt-4o@http://127.0.0.1:9/v1"), OpenAIChat)
    raw = make_model("openai-text:gpt-4o@http://127.0.0.1:9/v1", constrain="off")
    assert type(raw) is OpenAICompatible and raw.api == "completions"
    with pytest.raises(LLMError, match="openai-text:MODEL@BASE_URL"):
        spec_api("chat:gpt-4o")


def test_the_prompt_is_one_user_message_byte_for_byte_and_decoding_is_greedy(api, monkeypatch):
    monkeypatch.setenv("OPENAI_API_KEY", "sk-test")
    model = chat(api)
    completion = model.generate(CompletionRequest(PROMPT, ("\n",), 48, 0.0, seed=7))
    (sent,) = api.posts("/v1/chat/completions")
    assert sent == completion.request == model.request_body(CompletionRequest(PROMPT, seed=7))
    assert sent == {
        "model": "gpt-4o",
        "messages": [{"role": "user", "content": PROMPT}],
        "max_completion_tokens": 48,
        "stop": ["\n"],
        "temperature": 0.0,
        "top_p": 1.0,
        "seed": 7,
    }  # no max_tokens, no llama.cpp field, no grammar: OpenAI is not a llama.cpp server
    # the fake answers the two values the last line asks for, then a line of chatter
    assert len(completion.text.split()) == 2 and "\n" not in completion.text
    assert completion.api == "chat" and completion.finish_reason == "stop"
    assert completion.system_fingerprint.startswith("fp_")
    expected = tokens.chat_prompt_tokens([{"role": "user", "content": PROMPT}], "o200k_base")
    assert completion.usage["prompt_tokens"] == expected
    assert completion.usage["completion_tokens"] >= 1 and completion.cached is False


def test_the_reply_stops_at_the_newline_and_max_completion_tokens_bounds_it(api):
    model = chat(api)
    reply = model.generate(CompletionRequest("OUTPUTS should be 3 values\n\n1 2;")).text
    assert len(reply.split()) == 3 and "\n" not in reply  # the chatter after the line is cut
    short = model.generate(CompletionRequest("OUTPUTS should be 3 values\n\n1 2;", max_tokens=2))
    assert short.finish_reason == "length" and short.usage["completion_tokens"] == 2


def test_a_system_message_goes_first_only_when_asked(api):
    model = chat(api, system="You are precise.")
    model.generate(CompletionRequest(PROMPT))
    assert api.posts()[-1]["messages"] == [
        {"role": "system", "content": "You are precise."},
        {"role": "user", "content": PROMPT},
    ]


def test_a_chat_model_asked_through_raw_completion_names_the_chat_spec(api):
    raw = make_model(f"openai-text:gpt-4o@{api.url}", retries=3, constrain="off")
    with pytest.raises(LLMError) as caught:
        raw.generate(CompletionRequest(PROMPT))
    message = str(caught.value)
    assert "\n" not in message and "HTTP 404" in message and NOT_FOR_COMPLETIONS in message
    assert f"--model openai:gpt-4o@{api.url}" in message
    assert len(api.posts()) == 1  # not retried


def test_a_raw_only_model_asked_through_chat_names_the_raw_spec(api):
    with pytest.raises(LLMError) as caught:
        chat(api, "gpt-3.5-turbo-instruct", retries=3).generate(CompletionRequest(PROMPT))
    message = str(caught.value)
    assert NOT_FOR_CHAT in message and f"--model openai-text:gpt-3.5-turbo-instruct@{api.url}" in (
        message
    )
    assert len(api.posts()) == 1


def test_an_unknown_model_is_not_called_the_wrong_api(api):
    with pytest.raises(LLMError, match="does not exist") as caught:
        chat(api, "gpt-5o").generate(CompletionRequest(PROMPT))
    assert "--model" not in str(caught.value)


def test_a_refused_parameter_is_named_with_the_option_that_omits_it(api):
    # a reasoning model refuses stop, then temperature: each is one error naming the option;
    # never a silent change of decoding
    with pytest.raises(LLMError) as caught:
        chat(api, "o3-mini", retries=3).generate(CompletionRequest(PROMPT))
    message = str(caught.value)
    assert "HTTP 400: Unsupported parameter: 'stop'" in message
    assert "--omit-param stop" in message and "\n" not in message
    assert len(api.posts()) == 1  # not retried
    with pytest.raises(LLMError, match="'temperature' does not support 0.0.*--omit-param temp"):
        chat(api, "o3-mini", omit=["stop"]).generate(CompletionRequest(PROMPT))
    model = chat(api, "o3-mini", omit=["temperature", "stop"])
    completion = model.generate(CompletionRequest(PROMPT))
    sent = api.posts()[-1]
    assert "temperature" not in sent and "stop" not in sent and "max_tokens" not in sent
    assert sent["max_completion_tokens"] == 48 and completion.request == sent
    # what is omitted is part of the cache identity: another request, another reply
    assert model.cache_identity()["omit"] == ["stop", "temperature"]
    with pytest.raises(LLMError, match="may be left out are temperature"):
        chat(api, omit=["grammar"])


def test_a_429_with_retry_after_is_waited_for_and_retried(api):
    api.rate_limits = [0.6]
    started = time.monotonic()
    completion = chat(api, retries=2).generate(CompletionRequest(PROMPT))
    assert time.monotonic() - started >= 0.6 and completion.text
    assert len(api.posts()) == 2
    api.rate_limits = [500.0]
    with pytest.raises(LLMError, match=r"asked to wait 500 s.*HTTP 429.*Rate limit reached"):
        chat(api, retries=2).generate(CompletionRequest(PROMPT))


def test_icpi_over_chat_records_messages_requests_and_what_it_cost(api):
    import icpi.methods
    import icpi.tasks
    from icpi.data import dataset as data

    task = icpi.tasks.make("slide")
    dataset = data.load_for("slide", str(task.version), data.shipped_path("slide"))
    model = chat(api, "gpt-4o-mini")
    method = icpi.methods.make("icpi", task, dataset=dataset, model=model)
    history = [task.sample(3).rollout(task.theta_0)]
    info = method.propose(task, history, seed=0).info
    sent = api.posts("/v1/chat/completions")
    assert info["messages"] == [{"role": "user", "content": info["prompt"]}]
    assert [s["messages"] for s in sent] == [info["messages"]] * len(sent)
    for attempt, body in zip(info["attempts"], sent, strict=True):
        assert attempt["api"] == "chat" and "messages" not in attempt["request"]
        assert {**attempt["request"], "messages": info["messages"]} == body  # exact request
        assert attempt["system_fingerprint"].startswith("fp_")
        assert attempt["finish_reason"] == "stop" and attempt["usage"]["prompt_tokens"] > 700
    assert info["usage"]["queries"] == len(sent) and info["usage"]["cached"] == 0
    assert info["usage"]["prompt_tokens"] == sum(
        tokens.chat_prompt_tokens(s["messages"], "o200k_base") for s in sent
    )
    assert np.all(np.isfinite(info["attempts"][0]["value"]))
