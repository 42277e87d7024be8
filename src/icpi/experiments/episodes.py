"""One (task, method, instance) episode: replaying its records, then one iteration at a time.

* iteration 0 executes ``task.theta_0``, the same start for every method;
* iteration i = 1..K executes ``method.propose(task, history, seed)``, with ``history`` the
  successful rollouts of iterations 0..i-1.

Failures. A rollout that raises :class:`~icpi.tasks.SimulationError` (or
:class:`~icpi.tasks.TaskError`, for a non-finite policy) is recorded as a failed iteration
(``cost`` null, ``failure`` the message) and *ends its episode*: a method is a pure function
of (task, history, seed) and the simulation is deterministic, so proposing again from the
same history would repeat the same policy and the same failure for every remaining
iteration. Any other exception (a bug, an LLM endpoint that is down, Ctrl-C) propagates.

Replay. A partial episode is rebuilt by re-executing its recorded policies, checking that
every cost and error matches the record exactly (else :class:`ResumeError`). No recorded
proposal is asked for again, so no LLM call is repeated.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from contextlib import nullcontext
from typing import Any

import numpy as np

from icpi.errors import IcpiError
from icpi.experiments.store import FORMAT, to_jsonable, utc_now
from icpi.methods.base import Method
from icpi.tasks.base import Rollout, SimulationError, Task, TaskError


class ResumeError(IcpiError, RuntimeError):
    """Re-executing a recorded policy did not reproduce the recorded result."""


def _checked(space_check: Callable[[object], tuple], theta: object) -> tuple[Any, Any, bool]:
    """(as handed over, executed, clipped) as JSON values, for a theta whose rollout failed:
    executed is None when theta is no policy at all (wrong size, non-finite)."""
    try:
        requested, clipped, was_clipped = space_check(theta)
        return requested.tolist(), clipped.tolist(), was_clipped
    except TaskError:
        return _as_list(theta), None, False


def _as_list(theta: object) -> list:
    """Any proposed theta as a flat JSON list (non-numbers as their repr)."""
    try:
        values = np.asarray(theta, dtype=object).reshape(-1).tolist()
    except (TypeError, ValueError):  # pragma: no cover - object arrays take anything
        values = [theta]
    return to_jsonable([v if isinstance(v, (int, float, np.number)) else repr(v) for v in values])


def _differs(executed: Any, request: Any) -> bool:
    """Whether the executed policy differs from the method's request (clipped or refused)."""
    if executed is None:
        return False
    try:
        asked = np.asarray(request, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        return True
    done = np.asarray(executed, dtype=float).reshape(-1)
    return asked.shape != done.shape or bool(np.any(asked != done))


def _same(a: Any, b: Any) -> bool:
    """Exact equality of JSON values (floats compared bit for bit via their values)."""
    return to_jsonable(a) == to_jsonable(b)


def _spec_api(spec: str | None) -> str | None:
    """The API a model spec selects ("chat", "completions"); None without a model or for a
    spec that names no API (a model built by a custom factory)."""
    if spec is None:
        return None
    from icpi.llm import LLMError, spec_api

    try:
        return spec_api(spec)
    except LLMError:
        return None


def episode_finished(records: Sequence[Mapping[str, Any]], iterations: int) -> bool:
    """An episode is finished when iteration K is recorded or its last rollout failed."""
    if not records:
        return False
    last = records[-1]
    return bool(last.get("failed")) or int(last["iteration"]) >= iterations


class RunningEpisode:
    """One (task, method, instance) episode: replays its records, then runs the rest."""

    def __init__(
        self,
        task: Task,
        method_name: str,
        method: Method,
        seed: int,
        iterations: int,
        model: str | None,
        *,
        simulation_lock: Any = None,
    ) -> None:
        self.task = task
        self.method_name = method_name
        self.method = method
        self.seed = seed
        self.iterations = iterations
        self.model = model if method.uses_llm else None
        self.api = _spec_api(self.model)
        self.instance = task.sample(seed)
        self.history: list[Rollout] = []
        self.best_cost: float | None = None
        self.best_iteration: int | None = None
        self.next_iteration = 0
        self.failed = False
        #: held around every rollout (threads sharing a task's simulation)
        self._simulation = simulation_lock if simulation_lock is not None else nullcontext()

    @property
    def finished(self) -> bool:
        return self.failed or self.next_iteration > self.iterations

    def _update_best(self, iteration: int, cost: float) -> None:
        if self.best_cost is None or cost < self.best_cost:
            self.best_cost, self.best_iteration = cost, iteration

    def replay(self, records: Sequence[Mapping[str, Any]]) -> None:
        """Rebuild the history from the episode's records (in the current format).

        A deterministic task re-executes every recorded policy and must reproduce its cost,
        error and executed theta bit for bit (else :class:`ResumeError`). A task that is not
        deterministic (a real system, ``Task.deterministic`` False) is never re-executed:
        the recorded outcomes are taken as they are.
        """
        where = f"task {self.task.name!r}, method {self.method_name!r}, instance {self.seed}"
        if self.model is not None:
            where += f", model {self.model!r}"
        if records and not _same(records[0]["tau"], self.instance.tau):
            raise ResumeError(
                f"{where}: task.sample({self.seed}) now gives tau={self.instance.tau}, the "
                f"record has {records[0]['tau']}; the task changed since the run started"
            )
        for record in records:
            iteration = int(record["iteration"])
            if record["failed"]:
                raise ResumeError(
                    f"{where}, iteration {iteration}: a failed iteration ends its episode; "
                    "it cannot be continued"
                )
            if self.task.deterministic:
                rollout = self._reexecute(where, record)
            else:
                rollout = self._recorded(where, record)
            self.history.append(rollout)
            self._update_best(iteration, rollout.cost)
            self.next_iteration = iteration + 1

    def _reexecute(self, where: str, record: Mapping[str, Any]) -> Rollout:
        iteration = int(record["iteration"])
        handed = self.task.theta_0 if iteration == 0 else record["rollout_requested_theta"]
        with self._simulation:
            rollout = self.instance.rollout(handed)
        if not (
            _same(rollout.cost, record["cost"])
            and _same(rollout.error, record["error"])
            and _same(rollout.theta, record["theta"])
        ):
            raise ResumeError(
                f"{where}, iteration {iteration}: re-executing theta={record['theta']} "
                f"gave cost={rollout.cost!r}, error={rollout.error.tolist()}; the record "
                f"says cost={record['cost']!r}, error={record['error']}. The simulation "
                "is not reproducing the recorded run (changed code or library?); refusing "
                "to mix results; start a new --out"
            )
        return rollout

    def _recorded(self, where: str, record: Mapping[str, Any]) -> Rollout:
        """The rollout a record describes, for a task whose rollouts cannot be re-executed."""
        iteration = int(record["iteration"])
        if record["states"] is None or record["times"] is None:
            raise ResumeError(
                f"{where}, iteration {iteration}: task {self.task.name!r} cannot re-execute "
                "a rollout and the record holds no states to resume from (written by an older "
                "icpi?); start a new --out"
            )
        return Rollout(
            theta=np.asarray(record["theta"], dtype=float),
            requested_theta=np.asarray(record["rollout_requested_theta"], dtype=float),
            clipped=bool(record["rollout_clipped"]),
            states=np.asarray(record["states"], dtype=float),
            times=np.asarray(record["times"], dtype=float),
            goal=np.asarray(record["goal"], dtype=float),
            error=np.asarray(record["error"], dtype=float),
            cost=float(record["cost"]),
            info=dict(record["rollout_info"] or {}),
        )

    def step(self) -> dict[str, Any]:
        """Run the next iteration and return its record (not yet written)."""
        iteration = self.next_iteration
        info: dict | None = None
        propose_s = 0.0
        if iteration == 0:
            handed: object = self.task.theta_0
            request: object = self.task.theta_0
        else:
            start = time.perf_counter()
            proposal = self.method.propose(self.task, list(self.history), self.seed)
            propose_s = time.perf_counter() - start
            handed, request = proposal.theta, proposal.request
            info = dict(proposal.info) if proposal.info else None
        start = time.perf_counter()
        failure: str | None = None
        try:
            with self._simulation:
                rollout = self.instance.rollout(handed)
        except (SimulationError, TaskError) as exc:
            rollout = None
            failure = f"{type(exc).__name__}: {exc}"
        rollout_s = time.perf_counter() - start
        if rollout is not None:
            self.history.append(rollout)
            self._update_best(iteration, rollout.cost)
            handed_list, executed, handed_clipped = (
                rollout.requested_theta, rollout.theta, rollout.clipped
            )  # fmt: skip
            cost, error = float(rollout.cost), rollout.error
        else:
            handed_list, executed, handed_clipped = _checked(self.task.space.check, handed)
            cost, error = None, None
            self.failed = True
        self.next_iteration = iteration + 1
        keep_states = rollout is not None and not self.task.deterministic
        return {
            "task": self.task.name,
            "method": self.method_name,
            "model": self.model,
            "instance": self.seed,
            "iteration": iteration,
            "theta": executed,
            "requested_theta": _as_list(request),
            "clipped": _differs(executed, request),
            "rollout_requested_theta": handed_list,
            "rollout_clipped": bool(handed_clipped),
            "cost": cost,
            "error": error,
            "goal": self.instance.goal,
            "best_cost": self.best_cost,
            "best_iteration": self.best_iteration,
            "tau": self.instance.tau,
            "failed": failure is not None,
            "failure": failure,
            "proposal": info,
            "rollout_info": dict(rollout.info) if rollout is not None else None,
            "states": rollout.states if keep_states else None,
            "times": rollout.times if keep_states else None,
            "api": self.api,
            "format": FORMAT,
            "propose_s": propose_s,
            "rollout_s": rollout_s,
            "time": utc_now(),
        }
