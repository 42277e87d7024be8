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

The model name ends at the first ``@``.
"""

from __future__ import annotations

from icpi.llm.base import LanguageModel, LLMError

__all__ = ["DEFAULT_SPEC", "LLMError", "LanguageModel", "SPEC_FORMS", "make_model"]

DEFAULT_SPEC = "embedded"
SPEC_FORMS = ("embedded", "openai:MODEL", "openai:MODEL@BASE_URL")


def make_model(spec: str = DEFAULT_SPEC) -> LanguageModel:
    """Build the language model named by `spec` (see the module docstring)."""
    accepted = ", ".join(repr(f) for f in SPEC_FORMS)
    if not isinstance(spec, str):
        raise LLMError(f"model spec must be a string ({accepted}), got {spec!r}")
    text = spec.strip()
    if text == "embedded":
        from icpi.llm.embedded import EmbeddedGemma

        return EmbeddedGemma()
    if text.startswith("openai:"):
        model, _, base_url = text[len("openai:") :].partition("@")
        if not model or (_ and not base_url):
            raise LLMError(f"model spec {spec!r} lacks a model name or URL; accepted: {accepted}")
        from icpi.llm.openai_compat import OpenAICompatible

        return OpenAICompatible(model, base_url or None)
    raise LLMError(f"unknown model spec {spec!r}; accepted: {accepted}")
