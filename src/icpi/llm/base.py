"""The language-model backend interface used by the LLM methods.

A backend turns a prompt into a raw completion (no chat template: docs/language-models.md; we
found raw completion with stop at newline parsed reliably where chat templates did not).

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


@dataclass(frozen=True)
class Completion:
    """A model's reply to one request."""

    text: str
    #: True when the reply came from a response cache, not from the model
    cached: bool = False
    #: the backend's own timings of this call when it reports them (llama.cpp: ``prompt_n``,
    #: ``prompt_ms``, ``predicted_n``, ``predicted_ms``, ``cache_n``); None for a cached reply
    timings: Mapping[str, float] | None = None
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
    """A raw-completion backend; subclasses implement `complete` or `generate` (or both)."""

    #: a short description recorded with every result, e.g. "embedded:gemma-3-270m-q4_k_m"
    name: str
    #: whether `generate` constrains a reply with `CompletionRequest.grammar`; a method passes
    #: its reply grammar only to a model that accepts one (others refuse a grammar)
    accepts_grammar: bool = False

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
