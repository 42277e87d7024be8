"""A protocol-faithful fake of OpenAI's API on 127.0.0.1, for what only OpenAI does.

It answers as OpenAI does (the bodies and statuses below were seen from api.openai.com):

* ``GET /v1/models``: the model list, ``owned_by`` "system" (not a llama.cpp or vLLM server);
* ``POST /v1/chat/completions`` and ``POST /v1/completions`` with ``Authorization: Bearer``;
  no key: 401;
* a chat model (`CHAT_MODELS`) at ``/v1/completions``: HTTP 404 "This is a chat model and not
  supported in the v1/completions endpoint. Did you mean to use v1/chat/completions?"; a
  completion model (`COMPLETION_MODELS`) at ``/v1/chat/completions``: HTTP 404 "This is not a
  chat model and thus not supported in the v1/chat/completions endpoint. Did you mean to use
  v1/completions?"; an unknown model: 404 ``model_not_found``;
* a request argument the route does not know (llama.cpp's ``top_k``...): HTTP 400
  "Unrecognized request argument supplied: top_k";
* reasoning models (`REASONING_MODELS`) refuse ``max_tokens`` (HTTP 400 ``unsupported_parameter``,
  "Use 'max_completion_tokens' instead."), ``stop`` (``unsupported_parameter``) and a
  ``temperature`` other than 1 (``unsupported_value``), each naming the ``param``;
* `rate_limits` queued 429s with ``Retry-After`` (seconds) and OpenAI's rate-limit body;
  `quota_exhausted`: every request answered 429 ``insufficient_quota`` (no Retry-After);
* a reply: ``system_fingerprint`` ("fp_" + hex), ``usage`` counted with the model's own
  encoding (o200k_base / cl100k_base, OpenAI's chat rule: 3 tokens per message + role and
  content + 3), ``finish_reason`` "stop" (the stop string was met or the reply ended) or
  "length" (``max_completion_tokens`` / ``max_tokens`` reached); the text ends before the
  first stop string, which is not returned.

Replies: `reply(prompt, body)` when set, else a deterministic answer to an icpi prompt: as many
numbers as "OUTPUTS should be N values" asks (In-Weights: as many as the last line of
interactions has before its ";"), small values from a hash of the prompt and, when sampled
(temperature > 0), of the seed; a line break and chatter follow, so the stop matters.
"""

from __future__ import annotations

import hashlib
import json
import re
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

from icpi.llm import tokens

CHAT_MODELS = {
    "gpt-4o": "gpt-4o-2024-08-06",
    "gpt-4o-mini": "gpt-4o-mini-2024-07-18",
    "gpt-3.5-turbo": "gpt-3.5-turbo-0125",
}
REASONING_MODELS = {"o3-mini": "o3-mini-2025-01-31"}
COMPLETION_MODELS = {
    "gpt-3.5-turbo-instruct": "gpt-3.5-turbo-instruct",
    "davinci-002": "davinci-002",
}

CHAT_ARGUMENTS = frozenset(
    {"model", "messages", "max_tokens", "max_completion_tokens", "stop", "temperature", "top_p",
     "seed", "n", "logprobs", "top_logprobs", "frequency_penalty", "presence_penalty",
     "response_format", "user", "stream", "logit_bias", "reasoning_effort"}
)  # fmt: skip
COMPLETION_ARGUMENTS = frozenset(
    {"model", "prompt", "max_tokens", "stop", "temperature", "top_p", "seed", "n", "logprobs",
     "echo", "suffix", "best_of", "frequency_penalty", "presence_penalty", "user", "stream",
     "logit_bias"}
)  # fmt: skip

NOT_FOR_COMPLETIONS = (
    "This is a chat model and not supported in the v1/completions endpoint. Did you mean to "
    "use v1/chat/completions?"
)
NOT_FOR_CHAT = (
    "This is not a chat model and thus not supported in the v1/chat/completions endpoint. Did "
    "you mean to use v1/completions?"
)


def error(message, type_="invalid_request_error", param=None, code=None):
    return {"error": {"message": message, "type": type_, "param": param, "code": code}}


def icpi_reply(prompt: str, temperature: float, seed: int) -> str:
    """A deterministic reply of the shape an icpi prompt asks for (module docstring)."""
    asked = re.search(r"OUTPUTS should be (\d+) values", prompt)
    if asked:
        n = int(asked.group(1))
    else:  # In-Weights: an action of as many values as the last interaction's
        last = [line for line in prompt.splitlines() if ";" in line]
        n = len(last[-1].split(";")[0].split()) if last else 3
    key = prompt if temperature <= 0 else f"{prompt}\x00{seed}"
    digest = hashlib.sha256(key.encode()).digest()
    values = [(digest[i] - 128) / 4000 for i in range(n)]
    return " ".join(f"{v:.3f}" for v in values) + "\nThese values follow the pattern."


class FakeOpenAI:
    """OpenAI's API on 127.0.0.1 (module docstring); `requests` holds every request seen."""

    def __init__(self) -> None:
        self.requests: list[dict] = []
        #: (retry-after seconds) of queued 429 answers, taken one per POST
        self.rate_limits: list[float] = []
        #: answer every POST with OpenAI's 429 for an exhausted quota while True
        self.quota_exhausted = False
        #: reply(prompt text, request body) -> reply text; None: `icpi_reply`
        self.reply = None
        self._lock = threading.Lock()
        outer = self

        class Handler(BaseHTTPRequestHandler):
            def _send(self, status, body, headers=None):
                data = json.dumps(body).encode()
                self.send_response(status)
                self.send_header("Content-Type", "application/json")
                self.send_header("Content-Length", str(len(data)))
                for key, value in (headers or {}).items():
                    self.send_header(key, value)
                self.end_headers()
                self.wfile.write(data)

            def do_GET(self):  # noqa: N802 - http.server's name
                with outer._lock:
                    outer.requests.append({"method": "GET", "path": self.path})
                if self.path != "/v1/models":
                    self._send(404, error(f"Invalid URL (GET {self.path})"))
                    return
                every = {**CHAT_MODELS, **REASONING_MODELS, **COMPLETION_MODELS}
                data = [
                    {"id": m, "object": "model", "created": 1715367049, "owned_by": "system"}
                    for m in every
                ]
                self._send(200, {"object": "list", "data": data})

            def do_POST(self):  # noqa: N802
                length = int(self.headers.get("Content-Length", 0))
                body = json.loads(self.rfile.read(length))
                with outer._lock:
                    outer.requests.append({"method": "POST", "path": self.path, "body": body})
                    limited = outer.rate_limits.pop(0) if outer.rate_limits else None
                status, answer, headers = outer.answer(
                    self.path, body, self.headers.get("Authorization"), limited
                )
                self._send(status, answer, headers)

            def log_message(self, *args):
                pass

        self.httpd = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.url = f"http://127.0.0.1:{self.httpd.server_address[1]}/v1"
        threading.Thread(target=self.httpd.serve_forever, args=(0.05,), daemon=True).start()

    def posts(self, path: str | None = None) -> list[dict]:
        """The bodies of the POSTs seen (to `path` only, when given)."""
        return [r["body"] for r in self.requests
                if r["method"] == "POST" and (path is None or r["path"] == path)]  # fmt: skip

    def answer(self, path, body, auth, limited):  # noqa: C901 - one branch per rule
        if not auth or not auth.startswith("Bearer ") or auth == "Bearer ":
            return 401, error("You didn't provide an API key.", code="missing_api_key"), None
        if self.quota_exhausted:
            message = (
                "You exceeded your current quota, please check your plan and billing details. "
                "For more information on this error, read the docs: "
                "https://platform.openai.com/docs/guides/error-codes/api-errors."
            )
            return 429, error(message, "insufficient_quota", code="insufficient_quota"), None
        if limited is not None:
            message = (
                f"Rate limit reached for {body.get('model')} in organization org-fake on tokens "
                f"per min (TPM): Limit 30000, Used 29500, Requested 1100. Please try again in "
                f"{limited:g}s."
            )
            return (
                429,
                error(message, "tokens", code="rate_limit_exceeded"),
                {"Retry-After": f"{limited:g}"},
            )
        chat = path == "/v1/chat/completions"
        if path not in ("/v1/chat/completions", "/v1/completions"):
            return 404, error(f"Invalid URL (POST {path})"), None
        model = body.get("model")
        known = {**CHAT_MODELS, **REASONING_MODELS, **COMPLETION_MODELS}
        if model not in known:
            message = f"The model `{model}` does not exist or you do not have access to it."
            return 404, error(message, code="model_not_found"), None
        if not chat and model not in COMPLETION_MODELS:
            return 404, error(NOT_FOR_COMPLETIONS, param="model"), None
        if chat and model in COMPLETION_MODELS:
            return 404, error(NOT_FOR_CHAT, param="model"), None
        allowed = CHAT_ARGUMENTS if chat else COMPLETION_ARGUMENTS
        for key in body:
            if key not in allowed:
                return 400, error(f"Unrecognized request argument supplied: {key}"), None
        if model in REASONING_MODELS:
            if "max_tokens" in body:
                message = (
                    "Unsupported parameter: 'max_tokens' is not supported with this model. Use "
                    "'max_completion_tokens' instead."
                )
                return 400, error(message, param="max_tokens", code="unsupported_parameter"), None
            if "stop" in body:
                message = "Unsupported parameter: 'stop' is not supported with this model."
                return 400, error(message, param="stop", code="unsupported_parameter"), None
            if body.get("temperature", 1) != 1:
                message = (
                    f"Unsupported value: 'temperature' does not support {body['temperature']} "
                    "with this model. Only the default (1) value is supported."
                )
                return 400, error(message, param="temperature", code="unsupported_value"), None
        return 200, self.completion(chat, model, known[model], body), None

    def completion(self, chat, model, dated, body):
        name = tokens.encoding_name(model) or "o200k_base"
        if chat:
            prompt = body["messages"][-1]["content"]
            prompt_tokens = tokens.chat_prompt_tokens(body["messages"], name)
        else:
            prompt = body["prompt"]
            prompt_tokens = tokens.count(prompt, name)
        temperature = float(body.get("temperature", 1.0))
        seed = int(body.get("seed", 0))
        text = self.reply(prompt, body) if self.reply else icpi_reply(prompt, temperature, seed)
        finish = "stop"
        for stop in body.get("stop") or []:
            if stop in text:
                text = text[: text.index(stop)]
        limit = body.get("max_completion_tokens", body.get("max_tokens"))
        ids = tokens.encoding(name).encode(text)
        if limit is not None and len(ids) > limit:
            ids = ids[:limit]
            text = tokens.encoding(name).decode(ids)
            finish = "length"
        completion_tokens = len(ids) + (1 if finish == "stop" else 0)
        fingerprint = "fp_" + hashlib.sha256(dated.encode()).hexdigest()[:10]
        usage = {
            "prompt_tokens": prompt_tokens,
            "completion_tokens": completion_tokens,
            "total_tokens": prompt_tokens + completion_tokens,
        }
        if chat:
            usage["prompt_tokens_details"] = {"cached_tokens": 0, "audio_tokens": 0}
            usage["completion_tokens_details"] = {"reasoning_tokens": 0, "audio_tokens": 0}
            choice = {
                "index": 0,
                "message": {"role": "assistant", "content": text, "refusal": None,
                            "annotations": []},
                "logprobs": None,
                "finish_reason": finish,
            }  # fmt: skip
        else:
            choice = {"text": text, "index": 0, "logprobs": None, "finish_reason": finish}
        return {
            "id": ("chatcmpl-" if chat else "cmpl-")
            + hashlib.sha256(repr(body).encode()).hexdigest()[:24],
            "object": "chat.completion" if chat else "text_completion",
            "created": int(time.time()),
            "model": dated,
            "choices": [choice],
            "usage": usage,
            "service_tier": "default",
            "system_fingerprint": fingerprint,
        }

    def close(self) -> None:
        self.httpd.shutdown()
        self.httpd.server_close()
