"""Fakes for the method tests: an analytic linear task and a scripted language model."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from icpi.data.dataset import ImprovementDataset
from icpi.llm.base import Completion, CompletionRequest, LanguageModel, LLMError
from icpi.tasks.base import PolicySpace, Rollout, Task, TaskInstance

#: the fake's final state is s = GAIN * (M @ theta), goal fixed; GAIN is the hidden tau
M = np.array([[1.0, 0.5, 0.0], [0.0, 1.0, -0.5]])
GOAL = np.array([0.3, 0.2])


class LinearInstance(TaskInstance):
    """s_T = gain * M theta (metres); e = s_T - goal; cost = |e| (metres)."""

    def __init__(self, task: LinearTask, seed: int, gain: float) -> None:
        self.task = task
        self.seed = seed
        self.tau = {"gain": gain}
        self.goal = GOAL.copy()

    def final_state(self, theta: np.ndarray) -> np.ndarray:
        return self.tau["gain"] * (M @ theta)

    def rollout(self, theta: object) -> Rollout:
        requested, clipped_theta, clipped = self.task.space.check(theta)
        s = self.final_state(clipped_theta)
        error = s - self.goal
        return Rollout(
            theta=clipped_theta,
            requested_theta=requested,
            clipped=clipped,
            states=np.vstack([np.zeros(2), s]),
            times=np.array([0.0, 1.0]),
            goal=self.goal,
            error=error,
            cost=float(np.linalg.norm(error)),
        )

    def theta_star(self) -> np.ndarray:
        """The minimum-norm exact solution of gain * M theta = goal (inside the bounds)."""
        return np.linalg.lstsq(self.tau["gain"] * M, self.goal, rcond=None)[0]


class LinearTask(Task):
    name = "linear-fake"
    goal_conditioned = False
    space = PolicySpace(
        names=("a", "b", "c"),
        units=("m", "m", "rad"),
        low=np.array([-1.0, -1.0, -2.0]),
        high=np.array([1.0, 1.0, 2.0]),
    )
    theta_0 = np.zeros(3)
    error_bound = 10.0  # |M theta - goal| stays within a few units
    state_dim = 2
    version = "1"

    def sample(self, seed: int) -> LinearInstance:
        gain = float(np.random.default_rng(seed).uniform(0.8, 1.2))
        return LinearInstance(self, seed, gain)

    def describe(self, goal: np.ndarray) -> str:
        """Two paragraphs, the goal filled in (the In-Weights task text)."""
        x, y = (f"{float(v):.3f}" for v in goal)
        return (
            f"A linear system moves a point to M theta. The goal is ({x}, {y}).\n\n"
            "Each line holds the action and the error, separated by a semi-colon."
        )


class UndescribedTask(LinearTask):
    """The linear task without an In-Weights description."""

    name = "linear-undescribed"
    describe = None  # type: ignore[assignment]


def make_dataset(
    theta: np.ndarray,
    error: np.ndarray,
    delta: np.ndarray,
    task: str = LinearTask.name,
    version: str = "1",
) -> ImprovementDataset:
    """A hand-built dataset with placeholder trajectories."""
    n = len(theta)
    return ImprovementDataset(
        task=task,
        task_version=version,
        theta=np.asarray(theta, float),
        error=np.asarray(error, float),
        delta=np.asarray(delta, float),
        theta_star=np.asarray(theta, float) + np.asarray(delta, float),
        cost=np.linalg.norm(np.asarray(error, float), axis=1),
        goal=np.tile(GOAL, (n, 1)),
        instance_seed=np.arange(n),
        states=[np.zeros((2, 2)) for _ in range(n)],
    )


def linear_task_dataset(n_instances: int = 30, per_instance: int = 10, seed: int = 0):
    """Improvement examples from the fake task: random theta, label theta* - theta."""
    task = LinearTask()
    rng = np.random.default_rng(seed)
    rows = []
    for i in range(n_instances):
        inst = task.sample(1000 + i)
        star = inst.theta_star()
        for _ in range(per_instance):
            theta = rng.uniform(task.theta_min, task.theta_max)
            r = inst.rollout(theta)
            rows.append((r.theta, r.error, star - r.theta))
    theta, error, delta = (np.array(x) for x in zip(*rows, strict=True))
    return make_dataset(theta, error, delta)


class ScriptedModel(LanguageModel):
    """Answers from a list (the last answer repeats) and records every request.

    A reply may be anything a misbehaving backend could give as its text (None, a number).
    `accepts_grammar` says whether it claims to constrain replies; `cached` marks every
    completion as served from a cache.
    """

    name = "scripted"

    def __init__(
        self, replies: Sequence[object], *, accepts_grammar: bool = False, cached: bool = False
    ) -> None:
        self.replies = list(replies)
        self.accepts_grammar = accepts_grammar
        self.cached = cached
        self.calls: list[dict] = []

    def generate(self, request: CompletionRequest) -> Completion:
        if request.grammar is not None and not self.accepts_grammar:
            raise AssertionError("a grammar was sent to a model that does not accept one")
        self.calls.append(
            {
                "prompt": request.prompt,
                "stop": request.stop,
                "temperature": request.temperature,
                "seed": request.seed,
                "grammar": request.grammar,
                "max_tokens": request.max_tokens,
            }
        )
        text = self.replies[min(len(self.calls) - 1, len(self.replies) - 1)]
        return Completion(text=text, cached=self.cached)  # type: ignore[arg-type]


class DownModel(LanguageModel):
    name = "down"

    def complete(self, prompt, stop=("\n",), max_tokens=48, *, temperature=0.0, seed=0):
        raise LLMError("endpoint http://127.0.0.1:1/v1 is unreachable")
