"""Language-model backends for the LLM methods, chosen by a spec string.

====================================  ====================================================
spec                                  backend
====================================  ====================================================
``embedded`` (default)                Gemma-3-270M in process (`EmbeddedGemma`)
``openai:MODEL``                      OpenAI-compatible endpoint at ``$OPENAI_BASE_URL``
                                      (else OpenAI's), key from ``$OPENAI_API_KEY``
``openai:MODEL@BASE_URL``             the same at BASE_URL, e.g.
                                      ``openai:gemma@http://127.0.0.1:8080/v1``
====================================  ====================================================

The model name ends at the first ``@``. `make_model` also takes the options that shape how
the backend is called: grammar-constrained decoding (`constrain`), the persistent response
cache (`cache`, :mod:`icpi.llm.cache`) and, for endpoints, the request timeout and retries
(:mod:`icpi.llm.openai_compat`). docs/language-models.md describes them for users.
"""

from __future__ import annotations

import os

from icpi.llm.base import Completion, CompletionRequest, LanguageModel, LLMError
from icpi.llm.cache import CACHE_FILE, cache_info, clear_cache, default_cache_dir
from icpi.llm.lazy import LazyModel

__all__ = [
    "CACHE_FILE",
    "CONSTRAIN_MODES",
    "DEFAULT_CONSTRAIN",
    "DEFAULT_SPEC",
    "Completion",
    "CompletionRequest",
    "LLMError",
    "LanguageModel",
    "LazyModel",
    "SPEC_FORMS",
    "cache_info",
    "clear_cache",
    "default_cache_dir",
    "make_model",
]

DEFAULT_SPEC = "embedded"
SPEC_FORMS = ("embedded", "openai:MODEL", "openai:MODEL@BASE_URL")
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
) -> LanguageModel:
    """Build the language model named by `spec` (see the module docstring).

    `constrain`: "auto" (the embedded model, llama.cpp and vLLM servers constrain replies
    with the method's grammar; other endpoints do not), "on" (an endpoint that cannot is an
    error) or "off". `cache`: None or False for no response cache, True for the default
    directory (`icpi.llm.cache.default_cache_dir`), or a directory. `timeout` (seconds per
    request) and `retries` apply to endpoints (defaults in :mod:`icpi.llm.openai_compat`).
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
    elif text.startswith("openai:"):
        name, at, base_url = text[len("openai:") :].partition("@")
        if not name or (at and not base_url):
            raise LLMError(f"model spec {spec!r} lacks a model name or URL; accepted: {accepted}")
        from icpi.llm import openai_compat

        options: dict = {"constrain": constrain}
        if timeout is not None:
            options["timeout"] = timeout
        if retries is not None:
            options["retries"] = retries
        model = openai_compat.OpenAICompatible(name, base_url or None, **options)
        if constrain == "on":
            model.accepts_grammar  # noqa: B018 - asks the server now: refuse before any run
    else:
        raise LLMError(f"unknown model spec {spec!r}; accepted: {accepted}")
    if cache is None or cache is False:
        return model
    from icpi.llm.cache import CachedModel, ResponseCache

    return CachedModel(model, ResponseCache(None if cache is True else cache))
