"""The prompts an LLM method will send, built before a run to count their tokens.

A dry run (:mod:`icpi.experiments.estimate`) needs the tokens of every query, and they depend
on the task (the number of policy and state values, the In-Weights description), on the method
(ICPI's k examples, ICSI's and In-Weights' growing list of the episode's rollouts) and on the
iteration (the history grows by one rollout per proposal). So the real prompts are built by the
real method code: each LLM method of a plan is built a second time through the registry, with
the plan's options and a stand-in model (`RecordingModel`) that records every prompt and answers
a plausible reply, and is asked for proposals 1..K on histories of real rollouts of the task
taken from its dataset (every example of an improvement dataset is a rollout: its theta, states,
goal, error and cost), `SAMPLE_EPISODES` different training instances of them; a task without a
dataset repeats a rollout of theta_0. No model is asked and nothing is simulated but that one
rollout.

The stand-in's reply is a line of d values in the prompt's 3-decimal format: a dataset label
(delta theta) for a method that needs a dataset (ICPI answers a change), a dataset policy for the
others (ICSI and In-Weights answer a policy), so its tokens are those of a typical reply.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from icpi.llm.base import Completion, CompletionRequest, LanguageModel
from icpi.tasks.base import Rollout, Task

#: training instances whose rollouts make the sample histories (their prompts are averaged)
SAMPLE_EPISODES = 3


class RecordingModel(LanguageModel):
    """A stand-in model: records each request's prompt and answers `replies` in turn."""

    accepts_grammar = False

    def __init__(self, replies: Sequence[str], api: str = "completions") -> None:
        self.name = "prompt-sizes"
        self.api = api
        self.replies = list(replies) or ["0.000"]
        self.prompts: list[str] = []

    def generate(self, request: CompletionRequest) -> Completion:
        self.prompts.append(request.prompt)
        return Completion(text=self.replies[(len(self.prompts) - 1) % len(self.replies)])


@dataclass
class MethodPrompts:
    """The prompts of one (task, method): `prompts[i]` those of proposal i + 1 (one per sample
    episode), and typical replies."""

    task: str
    method: str
    prompts: list[list[str]] = field(default_factory=list)
    replies: list[str] = field(default_factory=list)


def _format(values: np.ndarray) -> str:
    from icpi.methods.prompt import format_values

    return format_values(values)


def dataset_rollouts(dataset: Any, n: int, episode: int) -> list[Rollout]:
    """`n` rollouts of the dataset's examples, starting with the training instance number
    `episode` (in seed order) and going on through the next ones."""
    seeds = np.unique(dataset.instance_seed)
    order = np.concatenate(
        [np.flatnonzero(dataset.instance_seed == s) for s in np.roll(seeds, -episode)]
    )
    picked = [int(order[i % len(order)]) for i in range(n)]
    rollouts = []
    for i in picked:
        states = dataset.states[i]
        theta = np.asarray(dataset.theta[i], dtype=float)
        rollouts.append(
            Rollout(
                theta=theta,
                requested_theta=theta,
                clipped=False,
                states=np.asarray(states, dtype=float),
                times=np.arange(len(states), dtype=float),
                goal=np.asarray(dataset.goal[i], dtype=float),
                error=np.asarray(dataset.error[i], dtype=float),
                cost=float(dataset.cost[i]),
            )
        )
    return rollouts


def method_prompts(
    plan: Any,
    method_name: str,
    iterations: int,
    *,
    api: str = "completions",
    episodes: int = SAMPLE_EPISODES,
    start: Rollout | None = None,
) -> MethodPrompts:
    """The prompts `method_name` of `plan` (a ``TaskPlan``) sends at proposals 1..`iterations`
    (module docstring). `start`: a rollout of theta_0, for a task without a dataset (made here
    when not given)."""
    import icpi.methods as registry

    task: Task = plan.task
    dataset = plan.dataset
    options = dict(plan.options.get(method_name, {}))
    options["retries"] = 0  # one prompt per proposal is all that is counted
    entry = registry.spec(method_name)
    if dataset is not None:
        labels = dataset.delta if entry.needs_dataset else dataset.theta
        replies = [_format(np.asarray(v, dtype=float)) for v in labels[:64]]
    else:
        replies = [_format(np.asarray(task.theta_0, dtype=float))]
    result = MethodPrompts(task.name, method_name, [[] for _ in range(iterations)], replies)
    if dataset is None and start is None:
        start = task.sample(0).rollout(task.theta_0)
    for episode in range(episodes if dataset is not None else 1):
        if dataset is not None:
            pool = dataset_rollouts(dataset, iterations, episode)
        else:
            pool = [start] * iterations
        model = RecordingModel(replies, api=api)
        method = registry.make(method_name, task, dataset=dataset, model=model, **options)
        for i in range(iterations):
            before = len(model.prompts)
            method.propose(task, pool[: i + 1], seed=episode)
            if len(model.prompts) > before:
                result.prompts[i].append(model.prompts[before])
    return result
