"""Language-model backends for the LLM methods, chosen by a spec string.

=====================================  ===================================================
spec                                   backend
=====================================  ===================================================
``embedded`` (default)                 Gemma-3-270M in process, raw completion
                                       (`EmbeddedGemma`)
``openai:MODEL``                       the chat API (``/chat/completions``) of an
                                       OpenAI-compatible endpoint at ``$OPENAI_BASE_URL``
                                       (else OpenAI's), key from ``$OPENAI_API_KEY``: the
                                       paper's models by their names, ``openai:gpt-4o``
``openai:MODEL@BASE_URL``              the same at BASE_URL, e.g.
                                       ``openai:qwen2.5@http://127.0.0.1:8000/v1``
``openai-text:MODEL[@BASE_URL]``       raw completion (``/completions``) at the same
                                       endpoints, e.g. a base model on a llama.cpp server:
                                       ``openai-text:gemma@http://127.0.0.1:8080/v1``
=====================================  ===================================================

The model name ends at the first ``@``. Chat is the plain ``openai:`` because the models the
paper used, and most hosted models, are served only through chat; raw completion keeps the
prompt exactly as the model continues it, which small base models need. A run folder made
before chat existed (config format 2 or older), whose ``openai:`` models were raw completion,
reads them as ``openai-text:`` (:mod:`icpi.experiments.store`), so it resumes with the API it
used.

`make_model` also takes the options that shape how the backend is called: grammar-constrained
decoding (`constrain`), the persistent response cache (`cache`, :mod:`icpi.llm.cache`), a chat
system message (`system`), parameters never to send (`omit`) and, for endpoints, the request
timeout and retries (:mod:`icpi.llm.openai_compat`). docs/language-models.md describes them
for users.
"""

from __future__ import annotations

import os

from icpi.llm.base import (
    APIS,
    OMITTABLE,
    Completion,
    CompletionRequest,
    LanguageModel,
    LLMError,
)
from icpi.llm.cache import CACHE_FILE, cache_info, clear_cache, default_cache_dir
from icpi.llm.lazy import LazyModel

__all__ = [
    "APIS",
    "CACHE_FILE",
    "CONSTRAIN_MODES",
    "DEFAULT_CONSTRAIN",
    "DEFAULT_SPEC",
    "Completion",
    "CompletionRequest",
    "LLMError",
    "LanguageModel",
    "LazyModel",
    "OMITTABLE",
    "SPEC_FORMS",
    "cache_info",
    "clear_cache",
    "default_cache_dir",
    "make_model",
    "spec_api",
    "spec_model_name",
]

DEFAULT_SPEC = "embedded"
SPEC_FORMS = (
    "embedded",
    "openai:MODEL",
    "openai:MODEL@BASE_URL",
    "openai-text:MODEL",
    "openai-text:MODEL@BASE_URL",
)
#: spec prefix -> the API it selects
SPEC_PREFIXES = {"openai:": "chat", "openai-text:": "completions"}


def _split_spec(spec: str) -> tuple[str, str, str | None]:
    """(prefix, model name, base URL or None) of an endpoint spec; LLMError otherwise."""
    accepted = ", ".join(repr(f) for f in SPEC_FORMS)
    text = spec.strip()
    for prefix in SPEC_PREFIXES:
        if text.startswith(prefix):
            name, at, base_url = text[len(prefix) :].partition("@")
            if not name or (at and not base_url):
                raise LLMError(
                    f"model spec {spec!r} lacks a model name or URL; accepted: {accepted}"
                )
            return prefix, name, base_url or None
    raise LLMError(f"unknown model spec {spec!r}; accepted: {accepted}")


def spec_api(spec: str) -> str:
    """The API a spec selects: "chat" (``openai:``) or "completions" (``embedded``,
    ``openai-text:``); LLMError for a spec that is none of `SPEC_FORMS`."""
    if not isinstance(spec, str):
        raise LLMError(f"model spec must be a string, got {spec!r}")
    if spec.strip() == "embedded":
        return "completions"
    return SPEC_PREFIXES[_split_spec(spec)[0]]


def spec_model_name(spec: str) -> str:
    """The model's own name in a spec: "gpt-4o" for ``openai:gpt-4o@URL``, "embedded" for
    the embedded model (prices and token counts are looked up by it)."""
    if spec.strip() == "embedded":
        return "embedded"
    return _split_spec(spec)[1]


#: grammar-constrained decoding: auto (where the backend is known to support it), on, off
CONSTRAIN_MODES = ("auto", "on", "off")
DEFAULT_CONSTRAIN = "auto"


def make_model(
    spec: str = DEFAULT_SPEC,
    *,
    constrain: str = DEFAULT_CONSTRAIN,
    cache: bool | str | os.PathLike | None = None,
    timeout: float | None = None,
    retries: int | None = None,
    system: str | None = None,
    omit: tuple[str, ...] | list[str] = (),
) -> LanguageModel:
    """Build the language model named by `spec` (see the module docstring).

    `constrain`: "auto" (the embedded model, llama.cpp and vLLM servers constrain replies
    with the method's grammar; other endpoints do not), "on" (an endpoint that cannot is an
    error) or "off". `cache`: None or False for no response cache, True for the default
    directory (`icpi.llm.cache.default_cache_dir`), or a directory. `timeout` (seconds per
    request) and `retries` apply to endpoints (defaults in :mod:`icpi.llm.openai_compat`).
    `system`: a system message sent before the prompt by chat backends (raw completion has no
    messages and ignores it; a run records it in config.json). `omit`: request parameters an
    endpoint backend never sends (`icpi.llm.openai_compat.OMITTABLE`), for models that refuse
    them.
    """
    accepted = ", ".join(repr(f) for f in SPEC_FORMS)
    if not isinstance(spec, str):
        raise LLMError(f"model spec must be a string ({accepted}), got {spec!r}")
    if constrain not in CONSTRAIN_MODES:
        raise LLMError(f"constrain must be one of {', '.join(CONSTRAIN_MODES)}, got {constrain!r}")
    text = spec.strip()
    model: LanguageModel
    if text == "embedded":
        from icpi.llm.embedded import EmbeddedGemma

        model = EmbeddedGemma(constrain=constrain != "off")
    else:
        prefix, name, base_url = _split_spec(text)
        options: dict = {"constrain": constrain, "omit": tuple(omit)}
        if timeout is not None:
            options["timeout"] = timeout
        if retries is not None:
            options["retries"] = retries
        if SPEC_PREFIXES[prefix] == "chat":
            from icpi.llm.openai_chat import OpenAIChat

            model = OpenAIChat(name, base_url, system=system, **options)
        else:
            from icpi.llm.openai_compat import OpenAICompatible

            model = OpenAICompatible(name, base_url, **options)
        if constrain == "on":
            model.accepts_grammar  # noqa: B018 - asks the server now: refuse before any run
    if cache is None or cache is False:
        return model
    from icpi.llm.cache import CachedModel, ResponseCache

    return CachedModel(model, ResponseCache(None if cache is True else cache))
