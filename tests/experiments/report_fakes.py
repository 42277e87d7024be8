"""Records of runs written out directly, and method registrations for report tests."""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np

from icpi.llm.base import LanguageModel


def episode(
    task: str,
    method: str,
    instance: int,
    costs: Sequence[float | None],
    *,
    model: str | None = None,
    fallbacks: Iterable[int] = (),
) -> list[dict]:
    """The records of one episode whose rollouts cost `costs` (iterations 0..len-1); a None
    cost is a failed rollout and must come last. LLM episodes (a `model`) record a proposal
    with a `fallback` flag, set at the iterations in `fallbacks`."""
    fallbacks = set(fallbacks)
    records, best = [], None
    for i, cost in enumerate(costs):
        if cost is not None:
            best = cost if best is None else min(best, cost)
        proposal = None
        if model is not None and i > 0:
            proposal = {"prompt": "p", "reply": "r", "attempts": 1, "fallback": i in fallbacks}
        records.append(
            {
                "task": task,
                "method": method,
                "model": model,
                "instance": instance,
                "iteration": i,
                "theta": [0.1 * i, 0.2],
                "requested_theta": [0.1 * i, 0.2],
                "clipped": False,
                "rollout_requested_theta": [0.1 * i, 0.2],
                "rollout_clipped": False,
                "cost": cost,
                "error": None if cost is None else [cost, 0.0],
                "goal": [0.0, 0.0],
                "best_cost": best,
                "best_iteration": None if best is None else i,
                "tau": {"a": 0.5},
                "failed": cost is None,
                "failure": None if cost is not None else "SimulationError: fake",
                "proposal": proposal,
                "rollout_info": None,
                "states": None,
                "times": None,
                "propose_s": 0.0,
                "rollout_s": 0.0,
                "time": "2025-01-01T00:00:00+00:00",
            }
        )
    return records


def run_records(
    cells: dict[tuple[str, str | None, str], Sequence[float]], iterations: int = 2
) -> list[dict]:
    """One episode per value of each (method, model, task) cell, all of length K + 1, whose
    final best cost is that value (costs decrease linearly to it from 1.0)."""
    records = []
    for (method, model, task), finals in cells.items():
        for instance, final in enumerate(finals):
            costs = list(np.linspace(1.0, final, iterations + 1))
            records += episode(task, method, instance, costs, model=model)
    return records


def register_specs(monkeypatch, *entries: tuple, tags: Iterable[str] = ()) -> None:
    """Put methods into the registry: entries of (name, label, group, inputs), in order,
    each with `tags`."""
    import icpi.methods
    import icpi.methods.registry

    for name, label, group, inputs in entries:
        monkeypatch.setitem(
            icpi.methods.registry._REGISTRY,
            name,
            icpi.methods.MethodSpec(
                name=name,
                label=label,
                group=group,
                needs_dataset=False,
                uses_llm=group != "baseline",
                tags=frozenset(tags),
                factory="unused:unused",
                inputs=inputs,
            ),
        )


#: the paper's seven methods and the input ablation, as registered (by name, label, group)
PAPER_METHODS = (
    ("random-shooting", "Rand. Shooting", "baseline", None),
    ("bayes-opt", "Bayes Opt", "baseline", None),
    ("knn-5", "KNN-5", "baseline", None),
    ("lin-knn-20", "Lin. KNN-20", "baseline", None),
    ("icsi", "ICSI", "llm-baseline", None),
    ("in-weights", "In-Weights", "llm-baseline", None),
    ("icpi", "ICPI", "icpi", "theta, e"),
    ("icpi-state-goal", "ICPI", "icpi", "theta, s_t, tau_g"),
)


class ScriptedModel(LanguageModel):
    """A language model that answers from a script: each request gets the next reply of
    `replies` (cycled); a reply it gave before for the same prompt and seed is marked as
    coming from a cache, as `icpi.llm.cache.CachedModel` would."""

    name = "scripted"
    accepts_grammar = False

    def __init__(self, replies: Sequence[str]) -> None:
        self.replies = list(replies)
        self.calls = 0
        self.seen: dict[tuple, str] = {}

    def generate(self, request):
        from icpi.llm.base import Completion

        # as the response cache keys them: a greedy request does not depend on its seed
        key = (request.prompt, request.seed if request.temperature > 0 else 0,
               request.temperature)  # fmt: skip
        if key in self.seen:
            return Completion(self.seen[key], cached=True)
        text = self.replies[self.calls % len(self.replies)]
        self.calls += 1
        self.seen[key] = text
        return Completion(text)


def icpi_run(folder, replies: Sequence[str] = ("nonsense", "0.05 -0.05"), *, iterations=3,
             instances=(0,), model: ScriptedModel | None = None):  # fmt: skip
    """A run folder written by the real runner: real ICPI on the fake task and its fake
    dataset with a `ScriptedModel` (`model`, or a new one with `replies`), beside the
    `halfway` baseline; returns the folder."""
    from experiment_fakes import FakeTask, HalfwayMethod, fake_dataset

    from icpi.experiments import TaskPlan, run_benchmark
    from icpi.methods.icpi import ICPI

    task = FakeTask()
    model = model if model is not None else ScriptedModel(replies)
    plan = TaskPlan(
        task=task,
        methods={("icpi", "scripted"): ICPI(fake_dataset(task), model, k=3),
                 "halfway": HalfwayMethod()},
        dataset=None,
        models=("scripted",),
    )  # fmt: skip
    run_benchmark([plan], instances=list(instances), iterations=iterations, out=folder)
    return folder
