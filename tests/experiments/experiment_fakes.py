"""Fake tasks, methods and datasets for testing the runner, reports, CLI and gym wrapper."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from icpi.data.dataset import ImprovementDataset
from icpi.methods.base import Method, Proposal, best_so_far, episode_rng, step_from
from icpi.tasks.base import (
    PolicySpace,
    Rollout,
    SimulationError,
    Task,
    TaskInstance,
    check_seed,
)
from icpi.tasks.numerics import Tolerance


class FakeInstance(TaskInstance):
    """Goal g = (a, -a) hidden in tau; the 'puck' stops at theta; cost = |theta - g|.

    The policy theta = theta_max (both parameters at their upper bound) makes the simulation
    'unstable'.
    """

    def __init__(self, task: FakeTask, seed: int) -> None:
        self.task = task
        self.seed = check_seed(seed)
        rng = np.random.default_rng(seed)
        a = float(rng.uniform(0.2, 0.8))
        self.tau = {"a": a}
        self.goal = np.array([a, -a])

    def rollout(self, theta: object) -> Rollout:
        requested, executed, clipped = self.task.space.check(theta)
        if np.all(executed == self.task.space.high):
            raise SimulationError(f"puck left the table at theta={executed.tolist()}")
        times = np.linspace(0.0, 1.0, 5)
        states = np.outer(times, executed)
        error = states[-1] - self.goal
        return Rollout(
            theta=executed,
            requested_theta=requested,
            clipped=clipped,
            states=states,
            times=times,
            goal=self.goal.copy(),
            error=error,
            cost=float(np.linalg.norm(error)),
        )


class FakeTask(Task):
    name = "fake"
    goal_conditioned = True
    space = PolicySpace(
        names=("x", "y"), units=("m", "m"), low=np.array([0.0, -1.0]), high=np.array([1.0, 1.0])
    )
    theta_0 = np.array([0.5, 0.0])
    version = "fake-1"
    error_bound = 2.0  # |theta - g| <= 1 + 0.8 per axis
    # cost = np.linalg.norm(error) goes through the BLAS dot kernel: one unit in the last
    # place (1.1e-16 m at 0.5 m) apart between AVX-512 and AVX2 kernels, with a margin of 10^4
    outcome_tolerance = Tolerance(1e-12)

    def sample(self, seed: int) -> FakeInstance:
        return FakeInstance(self, seed)


class FakeGoalTask(FakeTask):
    name = "fake-gc"


class HalfwayMethod(Method):
    """Deterministic: from the best rollout, step half its error back (converges)."""

    name = "halfway"

    def propose(self, task: Task, history: Sequence[Rollout], seed: int) -> Proposal:
        best = best_so_far(history)
        return Proposal(theta=best.theta - 0.5 * best.error)


class NoisyMethod(Method):
    """Random: best theta plus noise from episode_rng (tests resume determinism)."""

    name = "noisy"

    def propose(self, task: Task, history: Sequence[Rollout], seed: int) -> Proposal:
        best = best_so_far(history)
        rng = episode_rng(seed, history)
        return Proposal(theta=best.theta + rng.normal(0.0, 0.2, size=task.space.dim))


class FakeLLMMethod(Method):
    """Pretends to query a model: records a prompt and a reply; sometimes clips."""

    name = "fake-llm"
    uses_llm = True

    def propose(self, task: Task, history: Sequence[Rollout], seed: int) -> Proposal:
        best = best_so_far(history)
        delta = -0.8 * best.error + (np.array([0.6, 0.0]) if len(history) == 2 else 0.0)
        prompt = f"theta: {best.theta.round(3).tolist()} error: {best.error.round(3).tolist()}"
        return Proposal(
            theta=best.theta + delta,
            info={
                "prompt": prompt,
                "reply": str(delta.round(3).tolist()),
                "attempts": 1,
                # every third proposal plays an unusable reply
                "fallback": len(history) % 3 == 0,
            },
        )


class OvershootMethod(Method):
    """Clips its own request (`step_from`), asking for 1e308 at its second proposal."""

    name = "overshoot"

    def propose(self, task: Task, history: Sequence[Rollout], seed: int) -> Proposal:
        best = best_so_far(history)
        delta = -0.5 * best.error + (np.array([1e308, 0.0]) if len(history) == 2 else 0.0)
        return step_from(task, best.theta, delta)


class CrashAtMethod(Method):
    """Proposes a policy that makes the simulation fail at its `at`-th proposal."""

    name = "crash"

    def __init__(self, at: int = 2) -> None:
        self.at = at

    def propose(self, task: Task, history: Sequence[Rollout], seed: int) -> Proposal:
        best = best_so_far(history)
        if len(history) == self.at:
            return Proposal(theta=np.array([5.0, 5.0]))
        return Proposal(theta=best.theta - 0.5 * best.error)


class InterruptAfter(Method):
    """Wraps a method and raises KeyboardInterrupt once `budget.left` proposals are used."""

    def __init__(self, inner: Method, budget: dict) -> None:
        self.inner = inner
        self.name = inner.name
        self.uses_llm = inner.uses_llm
        self.budget = budget

    def propose(self, task: Task, history: Sequence[Rollout], seed: int) -> Proposal:
        if self.budget["left"] <= 0:
            raise KeyboardInterrupt
        self.budget["left"] -= 1
        return self.inner.propose(task, history, seed)


class CountingMethod(Method):
    """Wraps a method and counts its proposals (to prove resume does not re-ask)."""

    def __init__(self, inner: Method, counter: dict) -> None:
        self.inner = inner
        self.name = inner.name
        self.uses_llm = inner.uses_llm
        self.counter = counter

    def propose(self, task: Task, history: Sequence[Rollout], seed: int) -> Proposal:
        self.counter["n"] = self.counter.get("n", 0) + 1
        return self.inner.propose(task, history, seed)


class InterruptingMethod(Method):
    """Stands for the user pressing Ctrl-C during its second proposal."""

    name = "ctrl-c"

    def propose(self, task: Task, history: Sequence[Rollout], seed: int) -> Proposal:
        if len(history) >= 2:
            raise KeyboardInterrupt
        return HalfwayMethod().propose(task, history, seed)


class EndpointDownMethod(Method):
    """An LLM method whose endpoint goes down at its second proposal."""

    name = "endpoint-down"
    uses_llm = True

    def propose(self, task: Task, history: Sequence[Rollout], seed: int) -> Proposal:
        from icpi.llm.base import LLMError

        if len(history) >= 2:
            raise LLMError("http://127.0.0.1:9/v1 is unreachable: connection refused")
        return HalfwayMethod().propose(task, history, seed)


class BuggyMethod(Method):
    """A method with a bug (not an icpi error) at its second proposal."""

    name = "buggy"

    def propose(self, task: Task, history: Sequence[Rollout], seed: int) -> Proposal:
        if len(history) >= 2:
            return {}["missing"]  # a KeyError: a bug, not a refusal
        return HalfwayMethod().propose(task, history, seed)


class RefusingMethod(Method):
    """Raises icpi's own error (not one of the layers' kinds) with markup-like text, a line
    break and a long value at its second proposal."""

    name = "refusing"

    def propose(self, task: Task, history: Sequence[Rollout], seed: int) -> Proposal:
        from icpi.errors import IcpiError

        if len(history) >= 2:
            raise IcpiError(
                "the [fake] backend refused [/bold] this request\nsecond line: " + "x" * 300
            )
        return HalfwayMethod().propose(task, history, seed)


FAKE_METHODS = {"halfway": HalfwayMethod, "noisy": NoisyMethod, "fake-llm": FakeLLMMethod}
#: registered only by the tests that use them (`register_fake_methods(HIDDEN_METHODS)`)
HIDDEN_METHODS = {
    "ctrl-c": InterruptingMethod,
    "endpoint-down": EndpointDownMethod,
    "buggy": BuggyMethod,
    "refusing": RefusingMethod,
}


def register_fake_methods(table: dict[str, type[Method]]) -> None:
    """Register every method of `table` through the real registry (`icpi.methods.register`).

    The factory looks its class up in `table` when it builds, so a test may swap the class
    under a name (e.g. for a resume).
    """
    import icpi.methods

    for name, cls in table.items():
        icpi.methods.register(
            name,
            label=name,
            group="icpi" if cls.uses_llm else "baseline",
            factory=lambda task, dataset, model, _name=name: table[_name](),
            uses_llm=cls.uses_llm,
        )


class KillOnceMethod(Method):
    """Kills its own process (SIGKILL, as the OOM killer would) at its `at`-th proposal of
    instance `seed`, the first time only (a marker file remembers); else steps like halfway."""

    name = "kill-once"

    def __init__(self, marker: str, seed: int = 1, at: int = 2) -> None:
        self.marker, self.seed, self.at = marker, seed, at

    def propose(self, task: Task, history: Sequence[Rollout], seed: int) -> Proposal:
        import os
        import signal
        from pathlib import Path

        if seed == self.seed and len(history) == self.at and not Path(self.marker).exists():
            Path(self.marker).write_text(str(os.getpid()))
            os.kill(os.getpid(), signal.SIGKILL)
        return HalfwayMethod().propose(task, history, seed)


class FailingLLMMethod(Method):
    """An LLM method whose endpoint is down from its second proposal of instance 1 on."""

    name = "endpoint-down"
    uses_llm = True

    def propose(self, task: Task, history: Sequence[Rollout], seed: int) -> Proposal:
        from icpi.llm.base import LLMError

        if seed == 1 and len(history) >= 2:
            raise LLMError("http://127.0.0.1:9/v1 is unreachable: connection refused")
        return FakeLLMMethod().propose(task, history, seed)


def fake_plans(
    extra: Sequence[str] = (), marker: str | None = None, models: Sequence[str] = ("fake",)
) -> list:
    """Plans of the two fake tasks with halfway, noisy, crash and fake-llm (once per model),
    plus `extra` methods ("kill-once", which needs `marker`, "endpoint-down"); a module-level
    function, so that worker processes and Ray tasks can build the same plans."""
    from icpi.experiments import TaskPlan

    plans = []
    for task in (FakeTask(), FakeGoalTask()):
        methods: dict = {"halfway": HalfwayMethod(), "noisy": NoisyMethod(),
                         "crash": CrashAtMethod(at=3)}  # fmt: skip
        methods |= {("fake-llm", model): FakeLLMMethod() for model in models}
        if "kill-once" in extra:
            methods["kill-once"] = KillOnceMethod(str(marker))
        if "endpoint-down" in extra:
            methods |= {("endpoint-down", model): FailingLLMMethod() for model in models}
        plans.append(TaskPlan(task=task, methods=methods, models=tuple(models)))
    return plans


def plans_that_kill_their_worker() -> list:
    """The fake plans in this process; in a worker process, an exit before they are built."""
    import multiprocessing
    import os

    if multiprocessing.parent_process() is not None:
        os._exit(3)
    return fake_plans()


#: record keys that differ between two runs of one benchmark on the same numerics
TIMING = ("propose_s", "rollout_s", "time")
#: record floats that other numerics may move (within the task's tolerance)
OUTCOME_FLOATS = ("cost", "error", "best_cost")


def assert_records_agree(got, expected, atol: float) -> None:
    """Two runs' records (sorted alike) are the same run: everything equal but the timing and
    the numerics notes, and the outcome floats within `atol` (records made on other numerics,
    docs/reproducibility.md)."""
    ignore = (*TIMING, *OUTCOME_FLOATS, "numerics", "replay")
    assert len(got) == len(expected)
    for a, b in zip(got, expected, strict=True):
        left = {k: v for k, v in a.items() if k not in ignore}
        right = {k: v for k, v in b.items() if k not in ignore}
        assert left == right, {k: (left.get(k), right.get(k)) for k in left.keys() | right.keys()
                               if left.get(k) != right.get(k)}  # fmt: skip
        for key in OUTCOME_FLOATS:
            if a[key] is None or b[key] is None:
                assert a[key] == b[key], key
            else:
                np.testing.assert_allclose(a[key], b[key], rtol=0, atol=atol, err_msg=key)


def fake_dataset(task: Task, seeds: Sequence[int] = (100, 101)) -> ImprovementDataset:
    """A small dataset of the fake task built from instances `seeds`."""
    rows = []
    for seed in seeds:
        instance = task.sample(seed)
        for theta in ([0.3, 0.1], [0.6, -0.2]):
            r = instance.rollout(theta)
            star = instance.goal
            rows.append((r.theta, r.error, star - r.theta, star, r.cost, instance.goal, seed, r))
    return ImprovementDataset(
        task=task.name,
        task_version=task.version,
        theta=np.array([r[0] for r in rows]),
        error=np.array([r[1] for r in rows]),
        delta=np.array([r[2] for r in rows]),
        theta_star=np.array([r[3] for r in rows]),
        cost=np.array([r[4] for r in rows]),
        goal=np.array([r[5] for r in rows]),
        instance_seed=np.array([r[6] for r in rows]),
        states=[r[7].states for r in rows],
    )


def register_task(monkeypatch, name: str, factory) -> None:
    """Register `factory` as task `name` for one test (undone with the monkeypatch)."""
    import icpi.tasks

    icpi.tasks.names()  # the built-in tasks first, as in any process
    monkeypatch.setitem(icpi.tasks.registry._REGISTRY, name, icpi.tasks.TaskSpec(name, factory))


def install_fake_registries(monkeypatch) -> None:
    """Register the fake task as "fake" and "fake-gc", the fake methods (in a fresh method
    registry holding only them) and a fake model factory."""
    import icpi.llm
    import icpi.methods.registry
    import icpi.tasks
    from icpi.llm.base import LLMError

    register_task(monkeypatch, "fake", FakeTask)
    register_task(monkeypatch, "fake-gc", FakeGoalTask)

    # a registry of the fake methods only, restored when the test ends
    monkeypatch.setattr(icpi.methods.registry, "_REGISTRY", {})
    register_fake_methods(FAKE_METHODS)

    class EchoModel:
        name = "fake-model"

        def complete(self, prompt, stop=("\n",), max_tokens=48, *, temperature=0.0, seed=0):
            return "0, 0"

    def make_model(spec, **options):
        if spec not in ("embedded", "fake"):
            raise LLMError(f"unknown model spec {spec!r}; accepted: 'embedded', 'fake'")
        return EchoModel()

    monkeypatch.setattr(icpi.llm, "make_model", make_model, raising=False)
