"""Any OpenAI-compatible chat endpoint (``/v1/chat/completions``): OpenAI's chat models (the
paper's gpt-4o, gpt-4o-mini, gpt-3.5-turbo), vLLM, Ollama, a llama.cpp server, gateways.

Spec ``openai:MODEL[@URL]``. Everything but the request and the reply is
:class:`~icpi.llm.openai_compat.OpenAICompatible`'s: base URL and key, fault handling and
retries, grammars, refused parameters (``--omit-param``), the hint for the wrong API.

The request. The method's prompt is sent byte for byte as the content of one user message,
after a system message only when one is given (`system`): the paper shows one prompt per
method (its appendix), not a conversation, so icpi adds no roles or words of its own
(docs/language-models.md). The body holds ``model``, ``messages``,
``max_completion_tokens`` (never ``max_tokens``: OpenAI deprecated it for chat and its
reasoning models refuse it; llama.cpp and vLLM take ``max_completion_tokens`` too),
``stop`` (the newline, for one reply line), ``temperature`` (0: greedy), ``top_p 1``
and ``seed``. Parameters named in `omit` are left out.

Servers. The server kind is read from ``GET {URL}/models`` (as for grammars). A llama.cpp
server also gets ``top_k 1`` (greedy) / ``top_k 40, min_p 0`` (sampled), ``repeat_penalty 1``
and ``cache_prompt false`` (greedy parity with the in-process model, replies independent of the
previous prompt), and the method's grammar as ``grammar``; a vLLM server the grammar as
``structured_outputs.grammar`` (``guided_grammar`` before vLLM 0.10.2). Any other server
(OpenAI, Ollama, gateways, which may refuse unknown fields) gets the OpenAI fields only and no
grammar: OpenAI's chat API constrains replies only by a JSON schema, which would turn the
paper's reply line ``0.004 -0.011 -0.060`` into a JSON object and so change what the model is
asked for.

The reply. ``choices[0].message.content`` is the reply text (a refusal's text when the content
is empty: it is parsed, fails and is recorded like any bad reply); ``finish_reason``,
``system_fingerprint`` and ``usage`` are kept with it (`Completion`).
"""

from __future__ import annotations

from icpi.llm.base import CompletionRequest
from icpi.llm.openai_compat import OpenAICompatible


class OpenAIChat(OpenAICompatible):
    """A model behind an OpenAI-compatible chat endpoint (module docstring).

    Takes `OpenAICompatible`'s arguments and `system`: the text of a system message sent
    before the prompt (None: no system message). `llama_extras` None sends llama.cpp's
    sampling fields only to a server that says it is llama.cpp.
    """

    api = "chat"
    spec_prefix = "openai"
    route = "chat/completions"
    length_field = "max_completion_tokens"
    sdk_fields = frozenset(
        {"model", "messages", "max_completion_tokens", "stop", "temperature", "top_p", "seed"}
    )

    def __init__(self, *args: object, system: str | None = None, **kwargs: object) -> None:
        if system is not None and not isinstance(system, str):
            raise TypeError(f"system must be text or None, got {type(system).__name__}")
        self.system = system
        super().__init__(*args, **kwargs)  # type: ignore[arg-type]

    def _default_llama_extras(self) -> bool | None:
        return False if self.is_openai else None  # None: decided by the server kind

    def _needs_probe(self) -> bool:
        return True  # llama.cpp's fields go only to llama.cpp servers, whatever constrain says

    def _sends_llama_extras(self) -> bool:
        if self.llama_extras is None:
            return self.server_kind == "llama.cpp"
        return bool(self.llama_extras)

    def messages(self, request: CompletionRequest) -> list[dict[str, str]]:
        head = [] if self.system is None else [{"role": "system", "content": self.system}]
        return [*head, {"role": "user", "content": request.prompt}]

    def _prompt_fields(self, request: CompletionRequest) -> dict:
        return {"messages": self.messages(request)}

    def _create(self, body: dict) -> object:
        fields = {k: v for k, v in body.items() if k in self.sdk_fields}
        extra = {k: v for k, v in body.items() if k not in self.sdk_fields}
        return self._client.chat.completions.create(**fields, extra_body=extra or None)

    def _text(self, response: object) -> tuple[object, object]:
        choice = response.choices[0]  # type: ignore[attr-defined]
        message = choice.message
        text = message.content
        if text is None:
            text = getattr(message, "refusal", None) or ""
        return text, choice

    def _other_api_hint(self) -> str:
        return (
            f"if {self.model!r} is a raw-completion model (no chat template), select raw "
            f"completion (/completions) with --model {self._spec_for('openai-text')} "
            "(openai: is the chat API)"
        )

    def cache_identity(self) -> dict:
        identity = {
            "backend": "openai-chat",
            "model": self.model,
            "url": self.public_url,
            "llama_extras": "auto" if self.llama_extras is None else self.llama_extras,
            "prompt_cache": self.prompt_cache,
            "omit": sorted(self.omit),
        }
        return identity

    def __repr__(self) -> str:
        return f"OpenAIChat(model={self.model!r}, base_url={self.public_url!r})"
