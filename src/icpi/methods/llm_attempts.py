"""The language-model attempt loop shared by every LLM method (ICPI, ICSI, In-Weights, the
input ablation): ask, parse strictly, retry, resample repeats, fall back, record everything.

One proposal asks the model in rounds. Round 0 is one greedy request (temperature
`temperature`, default 0) -- or, with self-consistency (`samples` n > 1), n requests at
`sample_temperature` whose parsed values are combined by their element-wise median (as LLM
Processes, Requeima et al. 2024, found best for numeric prediction). Up to `retries` more
rounds follow, each as many requests at `retry_temperature`, while a round gives no usable
answer: no reply parsed (a malformed reply, or one that is not text at all -- None, a number)
or, with `resample_repeats`, the answer's policy was already executed in this episode (with
greedy decoding the same prompt gives the same reply, so without resampling a method would
re-propose a known policy for every remaining iteration). Every request has its own seed,
a 31-bit hash of (episode seed, len(history), attempt number), so a retry can answer
differently and a replayed run asks exactly the same questions.

When no round gives an answer, the method falls back to a small perturbation of the best
policy, delta_theta ~ N(0, (fallback_fraction * (theta_max - theta_min))^2) per parameter
(default 1 % of the bound width), drawn from `episode_rng` (`fallback_delta`); the record
then says ``fallback: true``. A model that cannot answer at all (`LLMError`: endpoint down,
model missing) is not a malformed reply: it propagates and stops the run resumably.

Constrained decoding: when the model accepts grammars (``model.accepts_grammar``) the
request carries the method's reply grammar (GBNF, `icpi.methods.prompt.reply_grammar`);
the reply is parsed as strictly as any other.

Each attempt's record: ``reply`` (the raw reply text, bounded to `REPLY_RECORD_LIMIT`
characters; None when the backend gave no text), ``parse_error`` (None when it parsed),
``temperature``, ``seed``, ``round``, ``constrained`` (a grammar was sent), ``cached`` (served
from a response cache, `Completion.cached`), ``value`` (the parsed numbers, or None) and what
the backend said (`icpi.llm.Completion`; null where it does not say): ``api`` ("chat" or
"completions"), ``request`` (the exact JSON body sent -- for a cached reply, the body it
answers -- without the prompt, which every attempt of a proposal shares: raw completion's
``prompt`` is the proposal's ``prompt``, chat's ``messages`` are the proposal's
``messages``), ``finish_reason``, ``system_fingerprint`` and ``usage`` (token counts as the
server reported them; for a cached reply, those of the call that produced it). A reply longer
than `icpi.llm.base.MAX_REPLY_CHARS` is cut to it before it is parsed, and its record says
how long it was (``reply_truncated_from``, characters).

A proposal's record (`Answer.record`) holds the attempts and, for a chat model, ``messages``
(the chat messages every attempt sent: an optional system message and the prompt, byte for
byte, as the user message), and ``usage``: what the proposal cost, ``queries`` (attempts the
model answered), ``cached`` (attempts served from the cache, which cost nothing),
``prompt_tokens`` and ``completion_tokens`` (summed over the queries; null when a query's
backend reported no counts).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from icpi.llm.base import CompletionRequest, LanguageModel, bounded
from icpi.methods.base import MethodError, episode_rng
from icpi.methods.prompt import ReplyError
from icpi.methods.registry import MethodOption
from icpi.tasks.base import Rollout, Task

#: how much of a reply is kept in the record (characters); replies are bounded by max_tokens
REPLY_RECORD_LIMIT = 1000

#: the options every LLM method accepts (its registration lists them)
ATTEMPT_OPTIONS = (
    MethodOption("retries", int, 3, "extra rounds after a round without a usable reply"),
    MethodOption("temperature", float, 0.0, "temperature of the first request (0: greedy)"),
    MethodOption("retry_temperature", float, 0.7, "temperature of the retry rounds (> 0)"),
    MethodOption("max_tokens", int, 48, "most tokens of one reply"),
    MethodOption("resample_repeats", bool, True, "retry a reply whose policy was already executed"),
    MethodOption(
        "fallback_fraction",
        float,
        0.01,
        "std of the fallback step, as a fraction of each parameter's bound width",
    ),
)
#: self-consistency options (ICPI and its variants)
SAMPLE_OPTIONS = (
    MethodOption("samples", int, 1, "replies per round; > 1: their element-wise median"),
    MethodOption("sample_temperature", float, 0.7, "temperature of those replies when > 1"),
)


@dataclass(frozen=True)
class AttemptSettings:
    """How one LLM method asks its model (see the module docstring)."""

    retries: int = 3
    temperature: float = 0.0
    retry_temperature: float = 0.7
    max_tokens: int = 48
    resample_repeats: bool = True
    fallback_fraction: float = 0.01
    samples: int = 1
    sample_temperature: float = 0.7

    def __post_init__(self) -> None:
        problems = []
        if self.retries < 0:
            problems.append(f"retries >= 0 (got {self.retries})")
        if self.max_tokens < 1:
            problems.append(f"max_tokens >= 1 (got {self.max_tokens})")
        if not self.temperature >= 0:
            problems.append(f"temperature >= 0 (got {self.temperature})")
        if not self.retry_temperature > 0:
            problems.append(f"retry_temperature > 0 (got {self.retry_temperature})")
        if not self.fallback_fraction >= 0:
            problems.append(f"fallback_fraction >= 0 (got {self.fallback_fraction})")
        if self.samples < 1:
            problems.append(f"samples >= 1 (got {self.samples})")
        if self.samples > 1 and not self.sample_temperature > 0:
            problems.append(
                f"sample_temperature > 0 with samples > 1 (got {self.sample_temperature})"
            )
        if problems:
            raise MethodError("LLM method settings need " + "; ".join(problems))


#: the body keys that carry the prompt (recorded once per proposal, not per attempt)
PROMPT_KEYS = ("prompt", "messages")


@dataclass
class Answer:
    """What one proposal's rounds of requests gave."""

    #: the parsed value (the median with self-consistency); None: fall back
    value: np.ndarray | None
    attempts: list[dict] = field(default_factory=list)
    #: rounds whose answer re-proposed an executed policy
    repeats: list[int] = field(default_factory=list)
    #: the chat messages the attempts sent (None for raw completion)
    messages: list | None = None

    @property
    def fallback(self) -> bool:
        return self.value is None

    def usage(self) -> dict:
        """What the proposal cost: queries answered by the model, replies served from the
        cache, and the tokens of the queries (None when one of them reported none)."""
        queries = [a for a in self.attempts if not a["cached"]]
        totals: dict = {"queries": len(queries), "cached": len(self.attempts) - len(queries)}
        for name in ("prompt_tokens", "completion_tokens"):
            counts = [(a.get("usage") or {}).get(name) for a in queries]
            known = all(isinstance(c, int) and not isinstance(c, bool) for c in counts)
            totals[name] = sum(counts) if known else None
        return totals

    def record(self) -> dict:
        """The JSON-serialisable part of a proposal's info that describes the requests."""
        record = {
            "attempts": self.attempts,
            "n_attempts": len(self.attempts),
            "repeats": self.repeats,
            "fallback": self.fallback,
            "usage": self.usage(),
        }
        if self.messages is not None:
            record["messages"] = self.messages
        return record


def attempt_seed(seed: int, n_history: int, attempt: int) -> int:
    """The sampling seed of one LLM attempt: a 31-bit hash of (seed, len(history), attempt)."""
    state = np.random.SeedSequence([int(seed), int(n_history), int(attempt)]).generate_state(1)
    return int(state[0]) & 0x7FFFFFFF


def accepts_grammar(model: LanguageModel) -> bool:
    """Whether `model` constrains replies with a GBNF grammar (``model.accepts_grammar``)."""
    return bool(getattr(model, "accepts_grammar", False))


def ask(
    model: LanguageModel,
    prompt: str,
    *,
    parse: Callable[[object], np.ndarray],
    settings: AttemptSettings,
    seed: int,
    n_history: int,
    grammar: str | None = None,
    stop: Sequence[str] = ("\n",),
    repeats: Callable[[np.ndarray], bool] | None = None,
) -> Answer:
    """Ask `model` for one answer to `prompt` (the loop of the module docstring).

    `parse` reads a reply (raising ReplyError); `repeats(value)` says whether the value's
    policy was already executed (consulted when `settings.resample_repeats`); `grammar` is
    sent only to a model that accepts grammars.
    """
    constrained = grammar is not None and accepts_grammar(model)
    answer = Answer(value=None)
    attempt = 0
    for round_ in range(settings.retries + 1):
        if round_ > 0:
            temperature = settings.retry_temperature
        elif settings.samples > 1:
            temperature = settings.sample_temperature
        else:
            temperature = settings.temperature
        values = []
        for _ in range(settings.samples):
            request = CompletionRequest(
                prompt=prompt,
                stop=tuple(stop),
                max_tokens=settings.max_tokens,
                temperature=temperature,
                seed=attempt_seed(seed, n_history, attempt),
                grammar=grammar if constrained else None,
            )
            record, value, messages = _attempt(model, request, parse, round_, constrained)
            if messages is not None:
                if answer.messages is None:
                    answer.messages = messages
                elif messages != answer.messages:  # never expected: keep them with the attempt
                    record["request"] = {**(record["request"] or {}), "messages": messages}
            answer.attempts.append(record)
            attempt += 1
            if value is not None:
                values.append(value)
        if not values:
            continue
        value = values[0] if len(values) == 1 else np.median(np.array(values), axis=0)
        if settings.resample_repeats and repeats is not None and repeats(value):
            answer.repeats.append(round_)
            continue
        answer.value = value
        break
    return answer


def _attempt(
    model: LanguageModel,
    request: CompletionRequest,
    parse: Callable[[object], np.ndarray],
    round_: int,
    constrained: bool,
) -> tuple[dict, np.ndarray | None, list | None]:
    """(the attempt's record, its parsed value or None, the chat messages it sent or None)."""
    completion = bounded(model.generate(request))  # at most MAX_REPLY_CHARS characters
    # a backend that returns something else than a Completion (or a Completion whose text is
    # not a str) gave a malformed reply: parse refuses it below, and it is recorded as such
    text = getattr(completion, "text", completion)
    body = getattr(completion, "request", None)
    body = dict(body) if isinstance(body, Mapping) else None
    messages = body.get("messages") if body is not None else None
    usage = getattr(completion, "usage", None)
    record = {
        "reply": _bounded(text) if isinstance(text, str) else None,
        "parse_error": None,
        "temperature": request.temperature,
        "seed": request.seed,
        "round": round_,
        "constrained": constrained,
        "cached": bool(getattr(completion, "cached", False)),
        "value": None,
        "api": getattr(completion, "api", None),
        "request": None
        if body is None
        else {k: v for k, v in body.items() if k not in PROMPT_KEYS},
        "finish_reason": getattr(completion, "finish_reason", None),
        "system_fingerprint": getattr(completion, "system_fingerprint", None),
        "usage": dict(usage) if isinstance(usage, Mapping) else None,
    }
    truncated = getattr(completion, "truncated_from", None)
    if truncated is not None:
        record["reply_truncated_from"] = int(truncated)
    try:
        value = np.asarray(parse(text), dtype=float)
    except ReplyError as exc:
        record["parse_error"] = str(exc)
        return record, None, messages
    record["value"] = [float(x) for x in value]
    return record, value, messages


def _bounded(text: str) -> str:
    if len(text) <= REPLY_RECORD_LIMIT:
        return text
    return text[:REPLY_RECORD_LIMIT] + f"... [{len(text) - REPLY_RECORD_LIMIT} more characters]"


def already_tried(task: Task, theta: np.ndarray, history: Sequence[Rollout]) -> bool:
    """Whether clip(theta) was executed before in this episode (the simulation is
    deterministic, so executing it again would only repeat a known outcome)."""
    theta = np.clip(np.asarray(theta, dtype=float), task.theta_min, task.theta_max)
    return any(np.array_equal(theta, np.asarray(r.theta, dtype=float)) for r in history)


def fallback_delta(
    task: Task, seed: int, history: Sequence[Rollout], fraction: float
) -> np.ndarray:
    """The fallback step: N(0, (fraction * bound width)^2) per parameter, from `episode_rng`."""
    std = fraction * task.space.width
    return episode_rng(seed, history).normal(0.0, 1.0, size=task.space.dim) * std
