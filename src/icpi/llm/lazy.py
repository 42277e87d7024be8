"""Language models of a benchmark, built on first use from their spec strings.

A benchmark builds every method with its model before it knows whether any episode will query
it (a finished run that is resumed queries nothing), so the model is a :class:`LazyModel`:
its spec string (``embedded``, ``openai:MODEL@URL``) now, the backend on the first query.
A lazy model pickles as its spec alone, so a worker process or a Ray task builds (and loads)
its own backend once, on its first query.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from icpi.llm.base import Completion, CompletionRequest, LanguageModel


class LazyModel(LanguageModel):
    """A language model built from its spec on first use (``icpi.llm.make_model``).

    Lets every method be built with a model without loading one when no method queries it.
    `generate`, `complete`, `accepts_grammar` and `cache_identity` are passed through to the
    backend; loading is done once even when several threads ask at the same time. `options`
    are the keyword options of ``make_model`` (constrain, cache, timeout, retries), given to
    the factory as keywords when there are any.
    """

    def __init__(
        self,
        spec: str,
        factory: Callable[..., LanguageModel] | None = None,
        options: Mapping[str, Any] | None = None,
    ) -> None:
        self.spec = spec
        self._factory = factory
        self.options = dict(options or {})
        self._model: LanguageModel | None = None
        self._lock = threading.Lock()

    @property
    def name(self) -> str:  # type: ignore[override]
        return self._model.name if self._model is not None else self.spec

    @property
    def loaded(self) -> bool:
        return self._model is not None

    def load(self) -> LanguageModel:
        """The backend, built on the first call (raises LLMError when it cannot be)."""
        if self._model is None:
            with self._lock:
                if self._model is None:
                    factory = self._factory
                    if factory is None:
                        from icpi import llm

                        factory = llm.make_model
                    self._model = factory(self.spec, **self.options)
        return self._model

    @property
    def accepts_grammar(self) -> bool:  # type: ignore[override]
        return self.load().accepts_grammar

    def cache_identity(self) -> dict:
        return self.load().cache_identity()

    def generate(self, request: CompletionRequest) -> Completion:
        return self.load().generate(request)

    def complete(
        self,
        prompt: str,
        stop: Sequence[str] = ("\n",),
        max_tokens: int = 48,
        *,
        temperature: float = 0.0,
        seed: int = 0,
    ) -> str:
        return self.load().complete(prompt, stop, max_tokens, temperature=temperature, seed=seed)

    def __getstate__(self) -> dict[str, Any]:
        # a loaded backend (an in-process model, an HTTP client) stays in its process
        return {"spec": self.spec, "_factory": self._factory, "options": self.options}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.spec = state["spec"]
        self._factory = state["_factory"]
        self.options = dict(state.get("options") or {})
        self._model = None
        self._lock = threading.Lock()

    def __repr__(self) -> str:
        return f"LazyModel({self.spec!r}, loaded={self.loaded})"
