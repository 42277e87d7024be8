"""In-Context Sequence-Improvement, ICSI (paper Sec. 5.1.1 and the appendix "In-Context
Sequence-Improvement"), after the sequence improvement of General Pattern Machines
(Mirchandani et al. 2023): cost-conditioned prompting on the episode's own rollouts.

No dataset. The prompt has ICPI's header and format lines and its layout
(`icpi.methods.prompt`, which also says how the appendix boxes are read: a blank LaTeX line is
one line break, ``\\\\\\\\`` a blank line); its examples are the rollouts of the current
episode as ``cost;theta`` lines (the cost with 3 decimals, theta as the d policy values),
one per line, ordered by decreasing cost so the best comes last (rollouts of equal cost keep
their execution order); after a blank line, the query line is a target cost below the best so
far followed by ``;``. The reply is the next policy itself (not a change),
clipped to the bounds.

Target cost: GPM prompts with an improved reward; the paper's appendix samples an improved
cost (its example asks for ``0.000``). Our rule: with the best cost so far printed as
b = m / 1000 (3 decimals), the target is drawn uniformly from the m printed values strictly
below it, {0.000, 0.001, ..., b - 0.001}; when b prints as 0.000 the target is 0.000. It is
drawn from the episode's seeded generator (`episode_rng` stream 1), so a replayed run asks
the same question, and recorded as ``target_cost``.

Asking the model (retries, resampling of a reply whose policy was already executed, the
fallback to a small perturbation of the best policy, the record of every attempt) is
`icpi.methods.llm_attempts`, as for every LLM method.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from icpi.llm.base import LanguageModel
from icpi.methods.base import (
    Method,
    Proposal,
    best_so_far,
    clipped_proposal,
    episode_rng,
    step_from,
)
from icpi.methods.llm_attempts import (
    ATTEMPT_OPTIONS,
    AttemptSettings,
    already_tried,
    ask,
    fallback_delta,
)
from icpi.methods.prompt import DECIMAL, build_prompt
from icpi.tasks.base import Rollout, Task

#: the options of `icsi` (its registration lists them)
OPTIONS = ATTEMPT_OPTIONS
#: the generator stream of the target cost (stream 0 draws the fallback)
TARGET_STREAM = 1


def target_cost(best_cost: float, rng: np.random.Generator) -> float:
    """A cost below the best so far (module docstring): uniform over the 3-decimal values
    strictly below the best as printed, 0.0 when the best prints as 0.000."""
    printed = int(round(float(f"{float(best_cost):.3f}") * 1000))
    if printed <= 0:
        return 0.0
    return int(rng.integers(0, printed)) / 1000


def ordered_rollouts(history: Sequence[Rollout]) -> list[Rollout]:
    """The rollouts by decreasing cost (best last); equal costs keep execution order."""
    order = sorted(range(len(history)), key=lambda i: -float(history[i].cost))
    return [history[i] for i in order]


def build_icsi_prompt(history: Sequence[Rollout], target: float) -> str:
    """The ICSI prompt: the rollouts as cost;theta by decreasing cost, then ``target;``."""
    rollouts = ordered_rollouts(history)
    costs = np.array([[float(r.cost)] for r in rollouts])
    thetas = np.array([np.asarray(r.theta, dtype=float) for r in rollouts])
    return build_prompt(costs, thetas, np.array([target]), DECIMAL)


class ICSI(Method):
    """Cost-conditioned sequence improvement on the current episode's rollouts."""

    name = "icsi"
    uses_llm = True

    def __init__(self, model: LanguageModel, **settings: object) -> None:
        self.model = model
        self.settings = AttemptSettings(**settings)

    def propose(self, task: Task, history: Sequence[Rollout], seed: int) -> Proposal:
        best = best_so_far(history)
        target = target_cost(best.cost, episode_rng(seed, history, TARGET_STREAM))
        prompt = build_icsi_prompt(history, target)
        dim = task.space.dim
        answer = ask(
            self.model,
            prompt,
            parse=lambda reply: DECIMAL.parse(reply, dim),
            settings=self.settings,
            seed=seed,
            n_history=len(history),
            grammar=DECIMAL.grammar(dim),
            repeats=lambda theta: already_tried(task, theta, history),
        )
        info = {"model": self.model.name, "prompt": prompt, "target_cost": target}
        if answer.value is None:
            delta = fallback_delta(task, seed, history, self.settings.fallback_fraction)
            return step_from(task, best.theta, delta, **info, **answer.record())
        return clipped_proposal(task, answer.value, **info, **answer.record())


def build(task: Task, dataset: object, model: LanguageModel, **options: object) -> ICSI:
    """The registry's factory of `icsi` (`icpi.methods`)."""
    return ICSI(model, **options)
