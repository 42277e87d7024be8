"""In-Weights Reasoning (paper Sec. 5.1.1 and the appendix "In-Weights Reasoning"): the model
is told what the task is and what happened so far, and asked for the next action outright.

No dataset. The appendix box is read as the ICPI and ICSI boxes are (`icpi.methods.prompt`):
each line of the box is a line of the prompt, a blank line of the LaTeX source is one line
break and ``\\\\\\\\`` is a blank line. So the prompt is, with ``\\n`` line breaks::

    <PLANNER>
    <ONLY_REPLY>
    <task.describe(goal): six paragraphs, one per line>
    (blank)
    <theta;e of the first rollout>
    ...
    <theta;e of the last rollout>
    <the model's reply: the next line>

* the planner header (`PLANNER`) and the reply instruction (`ONLY_REPLY`), as printed in the
  appendix;
* the task's own description for the instance's goal, ``task.describe(goal)``: scene, start
  positions, goal, what each policy parameter does, bounds with units, that actions are
  clipped, and what each interaction line holds (written by each task from its constants,
  paragraphs separated by one line break);
* a blank line (the box's one ``\\\\\\\\`` inside the prompt), then the previous interactions,
  one ``theta;e`` line per rollout in execution order (executed theta and error e = s_t - tau_g,
  3 decimals each; like the appendix, a negative value that rounds to zero prints as
  ``-0.000``), then a line break, so that the model's reply is the next line.

The reply is the next policy itself, clipped to the bounds. A model that answers in the
interaction format (``theta;e``) ends its action at the ``;``: the request stops there as at
a line break. Asking (retries, resampling of a reply whose policy was already executed, the
fallback to a small perturbation of the best policy, the record of every attempt) is
`icpi.methods.llm_attempts`, as for every LLM method.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from icpi.llm.base import LanguageModel
from icpi.methods.base import (
    Method,
    MethodError,
    Proposal,
    best_so_far,
    clipped_proposal,
    step_from,
)
from icpi.methods.llm_attempts import (
    ATTEMPT_OPTIONS,
    AttemptSettings,
    already_tried,
    ask,
    fallback_delta,
)
from icpi.methods.prompt import DECIMAL
from icpi.tasks.base import Rollout, Task

PLANNER = (
    "You are a planner responsible for providing an action for a robot to execute. You should "
    "reason carefully about the physics of the scenario when planning. You may receive a "
    "description of previous interactions with the target system and should consider these "
    "previous interactions when deciding how to act. Each task is solved via a single action "
    "execution - it does not take multiple actions to complete the task."
)
ONLY_REPLY = (
    "Only reply with the action the robot should execute, as a space-separated list of numbers."
)
#: a reply ends at a line break, or at the ";" of an answer in the interaction format
STOP = ("\n", ";")
#: the options of `in-weights` (its registration lists them)
OPTIONS = ATTEMPT_OPTIONS


def interaction_line(rollout: Rollout) -> str:
    """``theta;e`` of one rollout, 3 decimals (negative zero kept, as the appendix prints)."""

    def values(x: object) -> str:
        return " ".join(f"{float(v):.3f}" for v in np.asarray(x, dtype=float).ravel())

    return f"{values(rollout.theta)};{values(rollout.error)}"


def build_in_weights_prompt(task: Task, history: Sequence[Rollout]) -> str:
    """The In-Weights prompt for the rollouts so far of one instance (module docstring)."""
    if not history:
        best_so_far(history)  # refuses, naming the problem
    description = task.describe(np.asarray(history[0].goal, dtype=float))
    lines = "\n".join(interaction_line(r) for r in history)
    return "\n".join([PLANNER, ONLY_REPLY, description]) + "\n\n" + lines + "\n"


def has_description(task: Task) -> bool:
    """Whether the task overrides `Task.describe` (a task without one cannot be described)."""
    own = type(task).describe
    return callable(own) and own is not Task.describe


class InWeights(Method):
    """Asks the model for the next policy from the task's description and the history."""

    name = "in-weights"
    uses_llm = True

    def __init__(self, model: LanguageModel, **settings: object) -> None:
        self.model = model
        self.settings = AttemptSettings(**settings)

    def propose(self, task: Task, history: Sequence[Rollout], seed: int) -> Proposal:
        best = best_so_far(history)
        prompt = build_in_weights_prompt(task, history)
        dim = task.space.dim
        answer = ask(
            self.model,
            prompt,
            parse=lambda reply: DECIMAL.parse(reply, dim),
            settings=self.settings,
            seed=seed,
            n_history=len(history),
            grammar=DECIMAL.grammar(dim),
            stop=STOP,
            repeats=lambda theta: already_tried(task, theta, history),
        )
        info = {"model": self.model.name, "prompt": prompt}
        if answer.value is None:
            delta = fallback_delta(task, seed, history, self.settings.fallback_fraction)
            return step_from(task, best.theta, delta, **info, **answer.record())
        return clipped_proposal(task, answer.value, **info, **answer.record())


def build(task: Task, dataset: object, model: LanguageModel, **options: object) -> InWeights:
    """The registry's factory of `in-weights` (`icpi.methods`); refuses a task without a
    description."""
    if not has_description(task):
        raise MethodError(
            f"method 'in-weights' needs the task's description and task {task.name!r} has "
            "none (it must implement Task.describe(goal))"
        )
    return InWeights(model, **options)
