"""Any OpenAI-compatible raw-completions endpoint (``/v1/completions``: a llama.cpp or vLLM
server, OpenAI's completion models); the chat API is :mod:`icpi.llm.openai_chat`, which shares
everything here but the request and the reply.

Raw completion: the prompt is continued as it is (spec ``openai-text:MODEL[@URL]``). Greedy
calls send temperature 0; to servers other than api.openai.com they also send ``top_k 1`` and
``repeat_penalty 1.0`` in the request body, because llama.cpp's server applies a repeat penalty
of 1.1 by default and would then disagree with the in-process model (docs/language-models.md),
and ``cache_prompt false`` (unless `prompt_cache`), because a llama.cpp server's greedy reply
otherwise depends on the prompt it answered before (:mod:`icpi.llm.embedded`).

An exhausted quota (OpenAI's HTTP 429 with code ``insufficient_quota``, "You exceeded your
current quota") is not a rate limit: it is not retried, and the run stops at once, resumable.

Refused parameters (`omit`). icpi never changes how a model decodes without being told: a
server that refuses a parameter icpi sends (HTTP 400 naming it, as OpenAI's reasoning models
do for ``temperature`` or ``stop``) stops the run with one error that names the parameter and
the option that leaves it out (``--omit-param NAME``, `omit`); an omitted parameter is then
not sent at all (the server's default applies), the run's config.json records it and every
attempt's recorded request shows it missing. `OMITTABLE` lists what may be omitted.

The wrong API. A chat-only model asked through ``/completions`` (OpenAI answers HTTP 404 "This
is a chat model and not supported in the v1/completions endpoint") gives an error that also
says how to select the chat API (``--model openai:MODEL``), and the chat backend says the
converse (``--model openai-text:MODEL``).

Grammars (`constrain`). A request's GBNF grammar is sent where the server is known to apply
one: a llama.cpp server takes it as ``grammar``; vLLM as ``structured_outputs.grammar``
(``guided_grammar`` before vLLM 0.10.2, removed in 0.12). The server kind is read once from
``GET {base_url}/models`` (``owned_by`` is ``llamacpp`` or ``vllm``; vLLM's version from
``GET /version``). ``constrain="auto"`` accepts grammars for those two kinds and not for
others (OpenAI's completions API has no grammar field); ``"on"`` refuses, with an `LLMError`,
a server that is neither; ``"off"`` never sends one. Replies are parsed strictly either way
(a vLLM that ignored the field would answer HTTP 200 unconstrained).

Faults (`retries`, `timeout`, `backoff`). Connection errors, timeouts (no answer within
`timeout` seconds), HTTP 408, 409, 429 and 5xx, and a 200 whose body is not a completion
(malformed JSON, a body cut off) are retried up to `retries` times, waiting
``backoff * 2**n`` seconds (at most `max_backoff`, with 50-100 % jitter so that parallel
clients spread out) before retry n + 1, or what the server's ``Retry-After`` asks (up to
`max_retry_after`; a longer wait is refused at once). Other statuses (400, 401, 404, ...) are
not retried. The final `LLMError` names the URL, the number of attempts and the last status.
Defaults: `DEFAULT_TIMEOUT`, `DEFAULT_RETRIES`, `DEFAULT_BACKOFF`, `DEFAULT_MAX_BACKOFF`,
`DEFAULT_MAX_RETRY_AFTER`.

One instance may be called from several threads at once (the SDK's HTTP client is
thread-safe; the server-kind probe runs once, under a lock).
"""

from __future__ import annotations

import email.utils
import json
import math
import os
import random
import threading
import time
import urllib.error
import urllib.request
from urllib.parse import urlparse, urlunparse

import openai

from icpi.llm.base import OMITTABLE, Completion, CompletionRequest, LanguageModel, LLMError

#: environment variables read when the arguments are not given
BASE_URL_ENV = "OPENAI_BASE_URL"
API_KEY_ENV = "OPENAI_API_KEY"
DEFAULT_BASE_URL = "https://api.openai.com/v1"
#: seconds one HTTP request may take before it is abandoned (and retried)
DEFAULT_TIMEOUT = 60.0
#: retries of a failed request (connection errors, timeouts, 408/409/429/5xx, bad bodies)
DEFAULT_RETRIES = 4
#: seconds before the first retry; doubled for each further one, capped at DEFAULT_MAX_BACKOFF
DEFAULT_BACKOFF = 0.5
DEFAULT_MAX_BACKOFF = 30.0
#: the longest Retry-After (seconds) honoured; a server asking for more fails at once
DEFAULT_MAX_RETRY_AFTER = 120.0
#: key sent when none is configured (local servers ignore it; the SDK insists on one)
PLACEHOLDER_KEY = "no-key"
#: accepted values of `constrain`
CONSTRAIN_MODES = ("auto", "on", "off")
#: server kinds that apply a grammar, by the ``owned_by`` of their ``/models`` entries
GRAMMAR_SERVERS = {"llamacpp": "llama.cpp", "vllm": "vllm"}
#: HTTP statuses worth retrying: request timeout, conflict/lock, rate limit, server errors
RETRY_STATUSES = frozenset({408, 409, 429})
#: vLLM versions before this take ``guided_grammar`` instead of ``structured_outputs``
VLLM_STRUCTURED_OUTPUTS = (0, 10, 2)
#: OpenAI's error codes of a refused request parameter
REFUSED_PARAMETER_CODES = frozenset({"unsupported_parameter", "unsupported_value"})

_JITTER = random.Random()


class OpenAICompatible(LanguageModel):
    """A model behind an OpenAI-compatible raw-completions endpoint (module docstring).

    `base_url` defaults to ``$OPENAI_BASE_URL`` and then to OpenAI's; `api_key` to
    ``$OPENAI_API_KEY`` and then to a placeholder (fine for local servers). `llama_extras`
    controls the non-OpenAI sampling fields (``top_k``, ``repeat_penalty``, ``min_p``); by
    default they are sent to every host except api.openai.com. `constrain`: "auto", "on" or
    "off" (grammars, module docstring). `prompt_cache`: let a llama.cpp server reuse the
    previous prompt's prefix (faster; replies then depend on the previous prompt). `timeout`
    (seconds per request), `retries`, `backoff`, `max_backoff`, `max_retry_after` (seconds):
    fault handling, module docstring. `omit`: request parameters never sent (`OMITTABLE`).
    """

    api = "completions"
    #: the spec prefix that selects this API (``openai-text:MODEL@URL``)
    spec_prefix = "openai-text"
    #: the route under the base URL
    route = "completions"
    #: the parameter that bounds the reply's length
    length_field = "max_tokens"
    #: the request keys the SDK's ``create`` takes as arguments; others go in ``extra_body``
    sdk_fields = frozenset(
        {"model", "prompt", "max_tokens", "stop", "temperature", "top_p", "seed"}
    )

    def __init__(
        self,
        model: str,
        base_url: str | None = None,
        api_key: str | None = None,
        *,
        timeout: float = DEFAULT_TIMEOUT,
        retries: int = DEFAULT_RETRIES,
        backoff: float = DEFAULT_BACKOFF,
        max_backoff: float = DEFAULT_MAX_BACKOFF,
        max_retry_after: float = DEFAULT_MAX_RETRY_AFTER,
        llama_extras: bool | None = None,
        constrain: str = "auto",
        prompt_cache: bool = False,
        omit: tuple[str, ...] | list[str] | frozenset[str] = (),
    ) -> None:
        if not model:
            raise LLMError("an OpenAI-compatible model needs a model name, e.g. 'gpt-4o'")
        if constrain not in CONSTRAIN_MODES:
            raise LLMError(
                f"constrain must be one of {', '.join(CONSTRAIN_MODES)}, got {constrain!r}"
            )
        if not (isinstance(timeout, (int, float)) and math.isfinite(timeout) and timeout > 0):
            raise LLMError(f"request timeout must be a positive number of seconds, got {timeout!r}")
        if isinstance(retries, bool) or not isinstance(retries, int) or retries < 0:
            raise LLMError(f"retries must be an integer >= 0, got {retries!r}")
        if not (backoff >= 0 and max_backoff >= 0 and max_retry_after >= 0):
            raise LLMError(
                f"backoff, max_backoff and max_retry_after must be >= 0 seconds, got {backoff}, "
                f"{max_backoff} and {max_retry_after}"
            )
        unknown = sorted(set(omit) - set(OMITTABLE))
        if unknown:
            raise LLMError(
                f"cannot omit {', '.join(map(repr, unknown))}: the parameters that may be left "
                f"out are {', '.join(OMITTABLE)}"
            )
        self.omit = frozenset(omit)
        self.model = model
        self.base_url = (base_url or os.environ.get(BASE_URL_ENV) or DEFAULT_BASE_URL).rstrip("/")
        parsed = urlparse(self.base_url)
        if parsed.scheme not in ("http", "https") or not parsed.netloc:
            raise LLMError(
                f"base URL {self.base_url!r} is not an http(s) URL, e.g. http://127.0.0.1:8080/v1"
            )
        self.is_openai = parsed.hostname == "api.openai.com"
        self.llama_extras = self._default_llama_extras() if llama_extras is None else llama_extras
        self.prompt_cache = bool(prompt_cache)
        #: the URL without user name, password, query or fragment: what messages and records show
        self.public_url = _public_url(self.base_url)
        self.name = f"{self.spec_prefix}:{model}@{self.public_url}"
        self.constrain = constrain
        self.timeout = float(timeout)
        self.retries = int(retries)
        self.backoff = float(backoff)
        self.max_backoff = float(max_backoff)
        self.max_retry_after = float(max_retry_after)
        self._api_key = api_key or os.environ.get(API_KEY_ENV) or PLACEHOLDER_KEY
        self._client = openai.OpenAI(
            api_key=self._api_key, base_url=self.base_url, timeout=self.timeout, max_retries=0
        )
        self._probe_lock = threading.Lock()
        self._server_kind: str | None = None
        self._grammar_field: str | None = None
        if self.is_openai or not self._needs_probe():
            self._server_kind = "openai" if self.is_openai else "unprobed"
            if constrain == "on":
                raise LLMError(
                    f"constrain is on, but {self.public_url} (OpenAI's API) takes no grammar; "
                    "use constrain auto or off"
                )

    def _default_llama_extras(self) -> bool | None:
        """Whether to send llama.cpp's sampling fields when not told: raw completion sends them
        to every host but api.openai.com (servers that do not know them ignore them)."""
        return not self.is_openai

    def _needs_probe(self) -> bool:
        """Whether the server kind is worth asking for: only for grammars."""
        return self.constrain != "off"

    # ------------------------------------------------------------------ grammar support

    @property
    def server_kind(self) -> str:
        """ "llama.cpp", "vllm", "openai", "unknown" (read from the server once) or "unprobed"
        (constrain off: never asked)."""
        with self._probe_lock:
            if self._server_kind is None:
                self._server_kind, self._grammar_field = self._probe()
            return self._server_kind

    @property
    def accepts_grammar(self) -> bool:  # type: ignore[override]
        if self.constrain == "off":
            return False
        kind = self.server_kind
        if kind in GRAMMAR_SERVERS.values():
            return True
        if self.constrain == "on":
            raise LLMError(
                f"constrain is on, but the server at {self.public_url} is not a llama.cpp or "
                f"vLLM server (its /models listing says {kind!r}); icpi sends grammars only to "
                "those; use constrain auto (grammar where supported) or off"
            )
        return False

    def _probe(self) -> tuple[str, str | None]:
        """(server kind, the request field a grammar goes in) from GET /models (and /version)."""
        listing = self._get_json(f"{self.base_url}/models")
        owners = set()
        if isinstance(listing, dict) and isinstance(listing.get("data"), list):
            owners = {m.get("owned_by") for m in listing["data"] if isinstance(m, dict)}
        if "llamacpp" in owners:
            return "llama.cpp", "grammar"
        if "vllm" in owners:
            root = self.base_url[: -len("/v1")] if self.base_url.endswith("/v1") else self.base_url
            version = self._get_json(f"{root}/version")
            number = _version_tuple(version.get("version") if isinstance(version, dict) else None)
            if number is not None and number < VLLM_STRUCTURED_OUTPUTS:
                return "vllm", "guided_grammar"
            return "vllm", "structured_outputs"
        return "unknown", None

    def _get_json(self, url: str) -> object:
        """A GET through the same fault handling; None when the server does not serve the page
        (or not to us: a 4xx other than 408, 409, 429)."""
        headers = {"Authorization": f"Bearer {self._api_key}", "Accept": "application/json"}

        def attempt() -> object:
            request = urllib.request.Request(url, headers=headers)
            try:
                with urllib.request.urlopen(request, timeout=self.timeout) as response:
                    body = response.read()
            except urllib.error.HTTPError as exc:
                if _retryable_status(exc.code) and exc.code != 501:
                    raise _Retryable.from_status(exc.code, exc.reason, exc.headers) from exc
                return None  # no such page (404, 405, 501) or not for us (401, 403): unknown
            except (urllib.error.URLError, OSError) as exc:
                raise _Retryable(f"connection failed ({_reason(exc)})") from exc
            try:
                return json.loads(body)
            except ValueError as exc:
                raise _Retryable("answered with a body that is not JSON") from exc

        return self._with_retries(_public_url(url), attempt)

    # ------------------------------------------------------------------ completions

    def _sends_llama_extras(self) -> bool:
        return bool(self.llama_extras)

    def _prompt_fields(self, request: CompletionRequest) -> dict:
        """The part of the body that carries the prompt (raw: ``prompt``)."""
        return {"prompt": request.prompt}

    def request_body(self, request: CompletionRequest) -> dict:
        """The exact JSON body `generate` sends for `request` (omitted parameters left out)."""
        greedy = request.temperature <= 0
        body: dict = {"model": self.model, **self._prompt_fields(request)}
        body[self.length_field] = int(request.max_tokens)
        if request.stop:
            body["stop"] = list(request.stop)
        body["temperature"] = 0.0 if greedy else float(request.temperature)
        body["top_p"] = 1.0
        body["seed"] = int(request.seed) % 2**31
        if self._sends_llama_extras():
            body.update({"repeat_penalty": 1.0, "cache_prompt": self.prompt_cache})
            body.update({"top_k": 1} if greedy else {"top_k": 40, "min_p": 0.0})
        if request.grammar is not None:
            if not self.accepts_grammar:
                raise LLMError(
                    f"model {self.name!r} does not take a grammar (constrain {self.constrain}, "
                    f"server {self.server_kind})"
                )
            if self._grammar_field == "structured_outputs":
                body["structured_outputs"] = {"grammar": request.grammar}
            else:
                body[self._grammar_field or "grammar"] = request.grammar
        return {k: v for k, v in body.items() if k not in self.omit}

    def _create(self, body: dict) -> object:
        """Send `body` through the SDK: its own fields as arguments, the rest as extra_body
        (the SDK sends exactly the union)."""
        fields = {k: v for k, v in body.items() if k in self.sdk_fields}
        extra = {k: v for k, v in body.items() if k not in self.sdk_fields}
        return self._client.completions.create(**fields, extra_body=extra or None)

    def _text(self, response: object) -> tuple[object, object]:
        """(reply text, the choice it came from) of a response; raises on a bad shape."""
        choice = response.choices[0]  # type: ignore[attr-defined]
        return choice.text, choice

    def generate(self, request: CompletionRequest) -> Completion:
        body = self.request_body(request)
        where = f"{self.public_url}/{self.route} (model {self.model!r})"

        def attempt() -> Completion:
            try:
                response = self._create(body)
            except openai.APIStatusError as exc:
                message = _status_message(exc)
                if exc.status_code == 429 and _error_code(exc) == "insufficient_quota":
                    raise LLMError(  # OpenAI's 429 for an exhausted quota: waiting won't help
                        f"{where} answered HTTP 429: {message} (the account's quota is used "
                        "up; not retried)"
                    ) from exc
                if _retryable_status(exc.status_code):
                    raise _Retryable.from_status(
                        exc.status_code, message, exc.response.headers
                    ) from exc
                raise LLMError(
                    f"{where} answered HTTP {exc.status_code}: {message}"
                    + self._advice(exc, message, body)
                ) from exc
            except openai.APITimeoutError as exc:
                raise _Retryable(f"no answer within {self.timeout:g} s (timeout)") from exc
            except openai.APIConnectionError as exc:
                raise _Retryable(f"connection failed ({_reason(exc)})") from exc
            except openai.OpenAIError as exc:
                raise _Retryable(f"failed: {exc}") from exc
            except ValueError as exc:  # the SDK lets a body that is not JSON through as-is
                raise _Retryable(f"answered with a body that is not JSON ({exc})") from exc
            try:
                text, choice = self._text(response)
            except (AttributeError, IndexError, TypeError) as exc:
                raise _Retryable(
                    f"answered with something that is not a completion: {_clip(response)}"
                ) from exc
            if not isinstance(text, str):
                raise _Retryable(f"returned a completion that is not text: {_clip(text)}")
            timings = getattr(response, "timings", None)  # llama.cpp's extra field
            finish = getattr(choice, "finish_reason", None)
            fingerprint = getattr(response, "system_fingerprint", None)
            return Completion(
                text=text,
                timings=timings if isinstance(timings, dict) else None,
                finish_reason=finish if isinstance(finish, str) else None,
                usage=_usage(getattr(response, "usage", None)),
                system_fingerprint=fingerprint if isinstance(fingerprint, str) else None,
                api=self.api,
                request=body,
            )

        return self._with_retries(where, attempt)

    def _advice(self, exc: openai.APIStatusError, message: str, body: dict) -> str:
        """What to do about a request the server refused (appended to the error)."""
        status = exc.status_code
        error = exc.body.get("error", exc.body) if isinstance(exc.body, dict) else None
        error = error if isinstance(error, dict) else {}
        param, code = error.get("param"), error.get("code")
        if (
            status == 400
            and isinstance(param, str)
            and param in body
            and (code in REFUSED_PARAMETER_CODES or message.lower().startswith("unsupported"))
        ):
            return (
                f"; the model refused the request parameter {param!r}, which icpi sent as "
                f"{body[param]!r}. icpi does not change decoding silently: to send no "
                f"{param!r} (the server's default then applies, recorded in config.json), rerun "
                f"with --omit-param {param} (Python: make_model(..., omit=[{param!r}])); or "
                "choose another model"
            )
        if "grammar" in body or "structured_outputs" in body or "guided_grammar" in body:
            if status in (400, 422):
                return (
                    "; the request carried a grammar, which this server may not support: try "
                    "constrain off"
                )
        if self._wrong_api(status, message, code):
            return "; " + self._other_api_hint()
        return ""

    def _wrong_api(self, status: int, message: str, code: object) -> bool:
        """Whether a refusal says that this model is not served through this API."""
        if "chat" in message.lower():
            return True
        return status in (404, 405) and code != "model_not_found"

    def _spec_for(self, prefix: str) -> str:
        at = "" if self.base_url == DEFAULT_BASE_URL else f"@{self.public_url}"
        return f"{prefix}:{self.model}{at}"

    def _other_api_hint(self) -> str:
        return (
            f"if {self.model!r} is a chat model, select the chat API (/chat/completions) with "
            f"--model {self._spec_for('openai')} (openai-text: is raw completion)"
        )

    def cache_identity(self) -> dict:
        identity = {
            "backend": "openai-compatible",
            "model": self.model,
            "url": self.public_url,
            "llama_extras": self.llama_extras,
            "prompt_cache": self.prompt_cache,
        }
        if self.omit:  # absent when empty: keys of replies cached before `omit` stay valid
            identity["omit"] = sorted(self.omit)
        return identity

    # ------------------------------------------------------------------ faults

    def _with_retries(self, where: str, attempt):  # noqa: ANN001, ANN202 - internal
        started = time.monotonic()
        tries = self.retries + 1
        for n in range(tries):
            try:
                return attempt()
            except _Retryable as exc:
                last = exc
            if n + 1 == tries:
                break
            if last.retry_after is not None and last.retry_after > self.max_retry_after:
                raise LLMError(
                    f"{where} asked to wait {last.retry_after:g} s before retrying (more than "
                    f"the {self.max_retry_after:g} s icpi waits); last: {last}"
                ) from last
            time.sleep(self._delay(n, last.retry_after))
        raise LLMError(
            f"{where} failed after {tries} attempt{'s' if tries > 1 else ''} in "
            f"{time.monotonic() - started:.1f} s; last: {last}"
        ) from last

    def _delay(self, n: int, retry_after: float | None) -> float:
        """Seconds to wait before retry n + 1 (n = 0, 1, ...)."""
        if retry_after is not None and retry_after > 0:
            return retry_after * (1.0 + 0.1 * _JITTER.random())
        base = min(self.max_backoff, self.backoff * 2.0 ** min(n, 60))
        return base * (0.5 + 0.5 * _JITTER.random())

    def __repr__(self) -> str:
        return f"OpenAICompatible(model={self.model!r}, base_url={self.public_url!r})"


class _Retryable(Exception):
    """A fault worth another attempt; its text is the 'last status' of the final error."""

    def __init__(self, message: str, retry_after: float | None = None) -> None:
        super().__init__(message)
        self.retry_after = retry_after

    @classmethod
    def from_status(cls, status: int, message: object, headers: object) -> _Retryable:
        return cls(f"HTTP {status}: {_clip(message)}", retry_after=_retry_after(headers))


def _retryable_status(status: int) -> bool:
    return status in RETRY_STATUSES or status >= 500


def _status_message(exc: openai.APIStatusError) -> str:
    """The server's own error message (the SDK's `message` prefixes "Error code: N - ")."""
    body = exc.body
    if isinstance(body, dict):
        inner = body.get("error", body)
        if isinstance(inner, dict) and isinstance(inner.get("message"), str):
            return inner["message"]
        if isinstance(inner, str):
            return inner
    return str(exc.message)


def _error_code(exc: openai.APIStatusError) -> object:
    """The ``code`` of an OpenAI-style error body (None when there is none)."""
    body = exc.body
    inner = body.get("error", body) if isinstance(body, dict) else None
    return inner.get("code") if isinstance(inner, dict) else None


def _usage(usage: object) -> dict | None:
    """A response's ``usage`` as a plain dict (token counts; None when not reported)."""
    if usage is None:
        return None
    dump = getattr(usage, "model_dump", None)
    data = dump(exclude_none=True) if dump is not None else usage
    return dict(data) if isinstance(data, dict) else None


def _retry_after(headers: object) -> float | None:
    """Seconds from ``Retry-After`` (seconds or an HTTP date) or ``retry-after-ms``."""
    if headers is None:
        return None
    get = getattr(headers, "get", None)
    if get is None:
        return None
    millis = get("retry-after-ms")
    if millis is not None:
        try:
            return max(0.0, float(millis) / 1000.0)
        except ValueError:
            pass
    value = get("retry-after")
    if value is None:
        return None
    try:
        seconds = float(value)
    except ValueError:
        try:
            when = email.utils.parsedate_to_datetime(value)
        except (TypeError, ValueError):
            return None
        seconds = when.timestamp() - time.time()
    return max(0.0, seconds) if math.isfinite(seconds) else None


def _public_url(url: str) -> str:
    """`url` without credentials, query or fragment (safe to print, record and key on)."""
    parsed = urlparse(url)
    host = parsed.hostname or ""
    if ":" in host:
        host = f"[{host}]"
    netloc = f"{host}:{parsed.port}" if parsed.port else host
    return urlunparse((parsed.scheme, netloc, parsed.path, "", "", "")).rstrip("/")


def _version_tuple(text: object) -> tuple[int, ...] | None:
    if not isinstance(text, str):
        return None
    parts = []
    for piece in text.split("+")[0].split(".")[:3]:
        digits = "".join(ch for ch in piece if ch.isdigit())
        if not digits:
            break
        parts.append(int(digits))
    return tuple(parts) or None


def _reason(exc: BaseException) -> str:
    cause = exc.__cause__ or exc.__context__ or exc
    text = str(cause) or type(cause).__name__
    return f"{type(cause).__name__}: {text}" if str(cause) else text


def _clip(value: object, limit: int = 200) -> str:
    text = value if isinstance(value, str) else repr(value)
    return text if len(text) <= limit else text[:limit] + "..."
