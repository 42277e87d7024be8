"""The language-model backend interface used by the LLM methods.

A backend answers a prompt through one of two APIs (`LanguageModel.api`):

* ``"completions"`` -- raw completion: the prompt is continued as it is, no chat template
  (the embedded model, ``openai-text:`` endpoints; on small base models raw completion with
  a stop at the newline parsed reliably where chat templates did not);
* ``"chat"`` -- chat completions: the prompt is sent byte for byte as one user message (after
  an optional system message), which is how chat-only models such as the paper's gpt-4o are
  reached (``openai:`` endpoints; docs/language-models.md says why one user message).

Two ways in, one behaviour:

* ``generate(CompletionRequest) -> Completion`` -- what the methods call. The request holds
  everything that determines a reply (prompt, stop strings, max_tokens, temperature, seed,
  an optional grammar), so it is also the key of a response cache; the completion says
  whether it was served from one.
* ``complete(prompt, stop, max_tokens, *, temperature, seed) -> str`` -- the plain text, for
  interactive use. A backend implements at least one of ``complete`` and ``generate``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

from icpi.errors import IcpiError


class LLMError(IcpiError, RuntimeError):
    """The model could not answer: endpoint down, model missing, server error."""


@dataclass(frozen=True)
class CompletionRequest:
    """Everything that determines a raw completion (and so keys a cache)."""

    prompt: str
    stop: tuple[str, ...] = ("\n",)
    max_tokens: int = 48
    #: 0 is greedy decoding; a positive temperature samples with `seed`
    temperature: float = 0.0
    seed: int = 0
    #: a GBNF grammar the reply must match (llama.cpp's grammar sampler), or None
    grammar: str | None = None


#: the two APIs a backend answers through (module docstring)
APIS = ("completions", "chat")
#: request parameters an endpoint backend can be told never to send (``omit``: for models that
#: refuse them; :mod:`icpi.llm.openai_compat`)
OMITTABLE = ("temperature", "top_p", "seed", "stop", "max_tokens", "max_completion_tokens")


@dataclass(frozen=True)
class Completion:
    """A model's reply to one request, and what the backend said about it.

    Only `text` is required; a backend fills in what it knows. A reply served from a response
    cache carries the `finish_reason`, `usage` and `system_fingerprint` stored with it (of the
    call that first produced it) and the `request` it answers.
    """

    text: str
    #: True when the reply came from a response cache, not from the model
    cached: bool = False
    #: the backend's own timings of this call when it reports them (llama.cpp: ``prompt_n``,
    #: ``prompt_ms``, ``predicted_n``, ``predicted_ms``, ``cache_n``); None for a cached reply
    timings: Mapping[str, float] | None = None
    #: why generation stopped, as the server says: "stop" (a stop string or end of text),
    #: "length" (max tokens), ...; None when not reported
    finish_reason: str | None = None
    #: token counts as the server reports them, at least ``prompt_tokens`` and
    #: ``completion_tokens`` (llama.cpp's own counts for the embedded model); None when not
    #: reported
    usage: Mapping[str, Any] | None = None
    #: the server's ``system_fingerprint`` (OpenAI: the backend configuration that answered;
    #: llama.cpp: its build), None when not reported
    system_fingerprint: str | None = None
    #: the API that answered ("completions" or "chat"), None when the backend does not say
    api: str | None = None
    #: the exact JSON body the backend sent for this reply (for a cached reply: the body it
    #: would send), None when the backend does not say
    request: Mapping[str, Any] | None = None
    #: the reply's length in characters before it was cut to `MAX_REPLY_CHARS`, None when
    #: it was not cut (`bounded`)
    truncated_from: int | None = None


#: the longest reply kept, characters: a reply is d numbers on one line (48 tokens by default,
#: well under 1,000 characters); anything longer is cut here before it is cached, parsed or
#: recorded, so a runaway endpoint cannot fill a cache or a results file
MAX_REPLY_CHARS = 16_384


def bounded(completion: Completion) -> Completion:
    """`completion` with its text cut to `MAX_REPLY_CHARS` (saying so in `truncated_from`);
    anything that is not a Completion with text is returned as it is (a method records it
    as malformed)."""
    text = getattr(completion, "text", None)
    if not isinstance(text, str) or len(text) <= MAX_REPLY_CHARS:
        return completion
    return replace(completion, text=text[:MAX_REPLY_CHARS], truncated_from=len(text))


class LanguageModel:
    """A backend; subclasses implement `complete` or `generate` (or both)."""

    #: a short description recorded with every result, e.g. "embedded:gemma-3-270m-q4_k_m"
    name: str
    #: whether `generate` constrains a reply with `CompletionRequest.grammar`; a method passes
    #: its reply grammar only to a model that accepts one (others refuse a grammar)
    accepts_grammar: bool = False
    #: the API the backend answers through: "completions" (raw) or "chat" (`APIS`)
    api: str = "completions"

    def messages(self, request: CompletionRequest) -> list[dict[str, str]] | None:
        """The chat messages `request` is sent as (a chat backend), None for raw completion.

        A response cache keys a chat request on these (they hold any system message)."""
        return None

    def request_body(self, request: CompletionRequest) -> dict[str, Any] | None:
        """The exact JSON body this backend sends for `request`, None when it cannot say."""
        return None

    def generate(self, request: CompletionRequest) -> Completion:
        """Answer `request`. Raises LLMError when the model cannot answer.

        The default implementation calls `complete`; it cannot constrain the reply, so it
        refuses a request with a grammar (a backend that supports grammars overrides this).
        """
        if request.grammar is not None:
            raise LLMError(f"model {self.name!r} cannot constrain its replies with a grammar")
        text = self.complete(
            request.prompt,
            request.stop,
            request.max_tokens,
            temperature=request.temperature,
            seed=request.seed,
        )
        return Completion(text=text)

    def cache_identity(self) -> dict:
        """What, besides the request, determines this backend's replies (a cache key part).

        Backends add their decoding settings; never a secret (API keys, headers)."""
        return {"backend": type(self).__qualname__, "name": self.name}

    def complete(
        self,
        prompt: str,
        stop: Sequence[str] = ("\n",),
        max_tokens: int = 48,
        *,
        temperature: float = 0.0,
        seed: int = 0,
    ) -> str:
        """Continue `prompt`; stop before any string in `stop` or after `max_tokens` tokens.

        temperature 0 is greedy decoding (deterministic); a positive temperature samples with
        the given `seed`. Raises LLMError when the model cannot answer.
        """
        if type(self).generate is LanguageModel.generate:
            raise NotImplementedError(
                f"{type(self).__name__} implements neither complete nor generate"
            )
        request = CompletionRequest(prompt, tuple(stop), int(max_tokens), float(temperature), seed)
        return self.generate(request).text
