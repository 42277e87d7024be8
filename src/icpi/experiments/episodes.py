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

Replay. A partial episode is rebuilt from its records, and always continues from the
*recorded* history: every later proposal is a function of what the file holds. A
deterministic task re-executes each recorded policy to check the record (and to get back the
tracked states, which its records do not keep): on the numerics that recorded it (the same
:func:`icpi.tasks.numerics.fingerprint` id) cost and error must be identical, bit for bit; on other
numerics (another CPU, BLAS kernel or library version, or a record of an older format that
does not say) within the task's ``outcome_tolerance``; anything else is a
:class:`ResumeError` naming the likely cause, both fingerprints and the way forward. A replay
on other numerics is recorded: the episode's next record holds a ``replay`` note (how many
iterations, on which numerics, how far they moved). The rule lives here, so it is the same
for every executor (serial, threads, worker processes, Ray), and for a worker that died and
whose episode another worker replays. No recorded proposal is asked for again, so no LLM
call is repeated. docs/reproducibility.md states the contract.

A real system (``Task.deterministic`` False) is never re-executed: its records are taken as
they are, and every rollout goes through the run's execution journal
(:mod:`icpi.experiments.executions`): its intent is journalled before the executor starts,
its outcome after, and signals wait while either is written (`deferred_interrupts`), so that
an answer that came back is never lost. The iteration after the last record continues as the
journal says (the record of an answer that came back, the same policy again, or an
unfinished call decided before the run started).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from contextlib import nullcontext
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from icpi.errors import IcpiError
from icpi.experiments.executions import SKIPPED, ExecutionJournal, Planned, Resumption
from icpi.experiments.store import FORMAT, model_api, to_jsonable, utc_now
from icpi.methods.base import Method
from icpi.tasks import numerics
from icpi.tasks.base import Rollout, SimulationError, Task, TaskError
from icpi.tasks.real.executor import EXECUTED, NOT_STARTED, UNKNOWN
from icpi.tasks.real.interrupts import Interrupted, deferred_interrupts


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


#: a difference this many times the task's tolerance points at changed code or physics rather
#: than other numerics (the tolerances hold a margin of at least 10 over measured spreads, and
#: a physics change moves outcomes by millimetres: docs/reproducibility.md)
CHANGED_PHYSICS_FACTOR = 1000.0


@dataclass(frozen=True)
class ReplayCheck:
    """How a re-executed iteration compares with its record."""

    difference: numerics.OutcomeDifference
    #: the recorded fingerprint (None: a record of an older format)
    recorded: dict | None
    #: whether the recording process had this process's numerics (same fingerprint id)
    same_numerics: bool


def check_reexecution(
    task: Any,
    record: Mapping[str, Any],
    cost: float,
    error: Any,
    where: str,
    *,
    ending: str = "refusing to mix results",
) -> ReplayCheck:
    """Compare a re-executed (cost, error) with `record`'s: identical bits on the numerics that
    recorded it, within ``task.outcome_tolerance`` on others; :class:`ResumeError` (naming the
    likely cause, both fingerprints and the way forward, then `ending`) otherwise."""
    current = numerics.fingerprint()
    recorded = record.get("numerics")
    recorded = recorded if numerics.is_fingerprint(recorded) else None
    same = recorded is not None and recorded["id"] == current["id"]
    difference = numerics.outcome_difference(cost, error, record["cost"], record["error"])
    tolerance = numerics.EXACT if same else task.outcome_tolerance
    if not difference.within(tolerance):
        raise ResumeError(
            _refusal(task, record, cost, error, where, difference, recorded, current, same)
            + f"; {ending}"
        )
    return ReplayCheck(difference, recorded, same)


def _refusal(
    task: Any,
    record: Mapping[str, Any],
    cost: float,
    error: Any,
    where: str,
    difference: numerics.OutcomeDifference,
    recorded: dict | None,
    current: dict,
    same: bool,
) -> str:
    unit = task.cost_unit
    tolerance = task.outcome_tolerance
    head = (
        f"{where}, iteration {int(record['iteration'])}: re-executing theta={record['theta']} "
        f"gave cost={float(cost)!r}, error={np.asarray(error).tolist()}; the record says "
        f"cost={record['cost']!r}, error={record['error']}: {difference.largest:.3g} {unit} "
        "apart"
    )
    if same:
        return (
            f"{head}, on the numerics that recorded it ({numerics.describe(current)}), where "
            "a re-execution must give identical bits. Likely cause: the task's code or physics "
            "(or a library the fingerprint does not name) changed since the run was recorded. "
            "Resume it with the icpi that recorded it (config.json's icpi_version), or start a "
            "new --out"
        )
    changes = numerics.fingerprint_changes(recorded, current)
    recorded_text = numerics.describe(recorded) if recorded else "unknown (an older record)"
    allowed = f"the task's tolerance of {tolerance.describe(unit)}"
    if tolerance.atol == 0:
        cause = (
            f"task {task.name!r} declares no outcome_tolerance, so other numerics must give "
            "identical bits; measure its spread (benchmarks/numerics_spread.py) and declare "
            "Task.outcome_tolerance, or resume on the recording numerics"
        )
    elif difference.largest > CHANGED_PHYSICS_FACTOR * tolerance.atol:
        cause = (
            f"a difference {difference.largest / tolerance.atol:.3g} times the tolerance is far "
            "beyond what other numerics do, so the task's code or physics most likely changed "
            "since the run was recorded (else the numerics: " + "; ".join(changes) + ")"
        )
    else:
        cause = "the numerics changed (" + "; ".join(changes) + ")"
    return (
        f"{head}, beyond {allowed} (docs/reproducibility.md). Likely cause: {cause}. Recorded "
        f"on numerics {recorded_text}; now {numerics.describe(current)}. Way forward: resume "
        "where the numerics match (the recording machine; `bash scripts/setup.sh` installs "
        "the locked library versions; the same OPENBLAS_CORETYPE and NPY_DISABLE_CPU_FEATURES), "
        "or start a new --out"
    )


def episode_finished(records: Sequence[Mapping[str, Any]], iterations: int) -> bool:
    """An episode is finished when iteration K is recorded or its last rollout failed."""
    if not records:
        return False
    last = records[-1]
    return bool(last.get("failed")) or int(last["iteration"]) >= iterations


def episode_status(records: Sequence[Mapping[str, Any]], iterations: int) -> str:
    """ "failed" when the last rollout failed (it ended the episode), "complete" when
    iteration K is recorded, else "incomplete" (the run stopped before the episode ended)."""
    if records and records[-1].get("failed"):
        return "failed"
    return "complete" if episode_finished(records, iterations) else "incomplete"


def recorded_rollout(task_name: str, record: Mapping[str, Any], where: str) -> Rollout:
    """The rollout a record describes (a real system's: its rollouts are taken as recorded,
    never executed again); ResumeError naming `where` when the record holds no states."""
    iteration = int(record["iteration"])
    if record.get("states") is None or record.get("times") is None:
        raise ResumeError(
            f"{where}, iteration {iteration}: task {task_name!r} cannot re-execute a rollout "
            "and the record holds no states to resume from (written by an older icpi?); start "
            "a new --out"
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
        journal: ExecutionJournal | None = None,
    ) -> None:
        self.task = task
        self.method_name = method_name
        self.method = method
        self.seed = seed
        self.iterations = iterations
        self.model = model if method.uses_llm else None
        self.api = model_api(self.model)
        self.instance = task.sample(seed)
        self.history: list[Rollout] = []
        self.best_cost: float | None = None
        self.best_iteration: int | None = None
        self.next_iteration = 0
        self.failed = False
        #: what a replay on other numerics found, written with the next record (else None)
        self.replay_note: dict[str, Any] | None = None
        #: held around every rollout (threads sharing a task's simulation)
        self._simulation = simulation_lock if simulation_lock is not None else nullcontext()
        #: the run's execution journal: a real system's rollouts go through it
        self.journal = journal if not task.deterministic else None
        #: what the journal says about the next iteration (after `replay`)
        self._resumption: Resumption | None = None

    @property
    def key(self) -> tuple[str, str, str | None, int]:
        """(task, method, model, instance): the episode's key in the run's files."""
        return (self.task.name, self.method_name, self.model, self.seed)

    @property
    def finished(self) -> bool:
        return self.failed or self.next_iteration > self.iterations

    def _update_best(self, iteration: int, cost: float) -> None:
        if self.best_cost is None or cost < self.best_cost:
            self.best_cost, self.best_iteration = cost, iteration

    def replay(self, records: Sequence[Mapping[str, Any]]) -> None:
        """Rebuild the history from the episode's records (in the current format).

        The history is the recorded one. A deterministic task re-executes every recorded
        policy: the executed theta must be the recorded one, and cost and error identical on
        the recording numerics, within ``task.outcome_tolerance`` on others (else
        :class:`ResumeError`; see the module docstring). A task that is not deterministic (a
        real system, ``Task.deterministic`` False) is never re-executed: the recorded
        outcomes, states included, are taken as they are.
        """
        where = f"task {self.task.name!r}, method {self.method_name!r}, instance {self.seed}"
        if self.model is not None:
            where += f", model {self.model!r}"
        if records and not _same(records[0]["tau"], self.instance.tau):
            raise ResumeError(
                f"{where}: task.sample({self.seed}) now gives tau={self.instance.tau}, the "
                f"record has {records[0]['tau']}; the task changed since the run started"
            )
        checks: list[ReplayCheck] = []
        for record in records:
            iteration = int(record["iteration"])
            if record["failed"]:
                raise ResumeError(
                    f"{where}, iteration {iteration}: a failed iteration ends its episode; "
                    "it cannot be continued"
                )
            if self.task.deterministic:
                rollout, check = self._reexecute(where, record)
                checks.append(check)
            else:
                rollout = self._recorded(where, record)
            self.history.append(rollout)
            self._update_best(iteration, rollout.cost)
            self.next_iteration = iteration + 1
        self.replay_note = _replay_note(self.task, checks)
        if self.journal is not None and not self.finished:
            self._resumption = self.journal.resumption(self.key, self.next_iteration)

    def _reexecute(self, where: str, record: Mapping[str, Any]) -> tuple[Rollout, ReplayCheck]:
        """The recorded rollout, checked by re-executing it (states from the re-execution)."""
        iteration = int(record["iteration"])
        handed = self.task.theta_0 if iteration == 0 else record["rollout_requested_theta"]
        with self._simulation:
            rollout = self.instance.rollout(handed)
        if not _same(rollout.theta, record["theta"]):
            raise ResumeError(
                f"{where}, iteration {iteration}: re-executing the recorded request "
                f"{handed!r} executed theta={rollout.theta.tolist()}, the record says "
                f"theta={record['theta']}: the task's policy bounds changed since the run was "
                "recorded; refusing to mix results; start a new --out"
            )
        check = check_reexecution(self.task, record, rollout.cost, rollout.error, where)
        recorded = replace(
            rollout,
            cost=float(record["cost"]),
            error=np.asarray(record["error"], dtype=float),
            info=dict(record["rollout_info"] or {}),
        )
        return recorded, check

    def _recorded(self, where: str, record: Mapping[str, Any]) -> Rollout:
        """The rollout a record describes, for a task whose rollouts cannot be re-executed."""
        return recorded_rollout(self.task.name, record, where)

    def step(self) -> dict[str, Any]:
        """Run the next iteration and return its record (not yet written)."""
        iteration = self.next_iteration
        resumed, self._resumption = self._resumption, None
        if resumed is not None and resumed.kind != "rerun":
            return self._recovered(iteration, resumed)
        planned = resumed.planned if resumed is not None else self._plan(iteration)
        start = time.perf_counter()
        failure: str | None = None
        rollout: Rollout | None = None
        if self.journal is None:
            try:
                with self._simulation:
                    rollout = self.instance.rollout(planned.handed)
            except (SimulationError, TaskError) as exc:
                failure = f"{type(exc).__name__}: {exc}"
        else:
            rollout, failure = self._journalled_rollout(iteration, planned, start)
        return self._record(iteration, planned, rollout, failure, time.perf_counter() - start)

    def _plan(self, iteration: int) -> Planned:
        """The iteration's policy: theta_0 at iteration 0, else the method's proposal."""
        if iteration == 0:
            return Planned(self.task.theta_0, self.task.theta_0, None, 0.0)
        start = time.perf_counter()
        proposal = self.method.propose(self.task, list(self.history), self.seed)
        propose_s = time.perf_counter() - start
        info = dict(proposal.info) if proposal.info else None
        return Planned(proposal.theta, proposal.request, info, propose_s)

    def _journalled_rollout(
        self, iteration: int, planned: Planned, start: float
    ) -> tuple[Rollout | None, str | None]:
        """A real system's rollout between its intent and its outcome in the journal."""
        journal, key = self.journal, self.key
        rollout, failure = None, None
        try:
            with deferred_interrupts():
                call = journal.intent(key, iteration, planned)
                try:
                    rollout = self.instance.rollout(planned.handed)
                    state = EXECUTED
                except SimulationError as exc:  # executed, and failed as a policy
                    failure, state = f"{type(exc).__name__}: {exc}", EXECUTED
                except TaskError as exc:  # refused before anything was executed
                    failure, state = f"{type(exc).__name__}: {exc}", NOT_STARTED
                except BaseException as exc:
                    state = getattr(exc, "call_state", None) or UNKNOWN
                    journal.outcome(key, iteration, call, state,
                                    failure=f"{type(exc).__name__}: {exc}",
                                    rollout_s=time.perf_counter() - start)  # fmt: skip
                    raise
                journal.outcome(key, iteration, call, state, rollout=rollout, failure=failure,
                                rollout_s=time.perf_counter() - start)  # fmt: skip
        except Interrupted as exc:
            if exc.call_state is None:  # it came while the answer was being journalled
                exc.call_state = EXECUTED
                exc.add_note(
                    f"the executor had answered iteration {iteration}: its outcome is in "
                    f"{journal.path} and becomes the iteration's record on resume"
                )
            raise
        return rollout, failure

    def _recovered(self, iteration: int, resumed: Resumption) -> dict[str, Any]:
        """The record of an iteration the journal completed: an answer that came back before
        icpi stopped, or an unfinished call skipped (a failed iteration)."""
        if resumed.kind == "skip" and self.journal is not None:
            last = self.journal.last_call(self.key, iteration)
            if last is None or last[1] is None or last[1].get("state") != SKIPPED:
                self.journal.outcome(self.key, iteration, resumed.call, SKIPPED,
                                     failure=resumed.failure)  # fmt: skip
        return self._record(
            iteration, resumed.planned, resumed.rollout, resumed.failure, resumed.rollout_s
        )

    def _record(
        self,
        iteration: int,
        planned: Planned,
        rollout: Rollout | None,
        failure: str | None,
        rollout_s: float,
    ) -> dict[str, Any]:
        """Update the episode with an iteration's rollout (or failure) and return its record."""
        if rollout is not None:
            self.history.append(rollout)
            self._update_best(iteration, rollout.cost)
            handed_list, executed, handed_clipped = (
                rollout.requested_theta, rollout.theta, rollout.clipped
            )  # fmt: skip
            cost, error = float(rollout.cost), rollout.error
        else:
            if failure is None:  # pragma: no cover - a rollout or a failure, always
                failure = "RuntimeError: no rollout and no failure recorded"
            handed_list, executed, handed_clipped = _checked(self.task.space.check, planned.handed)
            cost, error = None, None
            self.failed = True
        self.next_iteration = iteration + 1
        keep_states = rollout is not None and not self.task.deterministic
        note, self.replay_note = self.replay_note, None
        return {
            "task": self.task.name,
            "method": self.method_name,
            "model": self.model,
            "instance": self.seed,
            "iteration": iteration,
            "theta": executed,
            "requested_theta": _as_list(planned.request),
            "clipped": _differs(executed, planned.request),
            "rollout_requested_theta": handed_list,
            "rollout_clipped": bool(handed_clipped),
            "cost": cost,
            "error": error,
            "goal": self.instance.goal,
            "best_cost": self.best_cost,
            "best_iteration": self.best_iteration,
            "tau": self.instance.tau,
            "failed": failure is not None and rollout is None,
            "failure": failure if rollout is None else None,
            "proposal": planned.proposal,
            "rollout_info": dict(rollout.info) if rollout is not None else None,
            "states": rollout.states if keep_states else None,
            "times": rollout.times if keep_states else None,
            "api": self.api,
            "format": FORMAT,
            "numerics": numerics.fingerprint(),
            "replay": note,
            "propose_s": planned.propose_s,
            "rollout_s": rollout_s,
            "time": utc_now(),
        }


def _replay_note(task: Any, checks: Sequence[ReplayCheck]) -> dict[str, Any] | None:
    """The ``replay`` note of a replay that re-executed records of other numerics (None when
    every one came from this process's numerics, or nothing was re-executed)."""
    if not checks or all(c.same_numerics for c in checks):
        return None
    ids = sorted({c.recorded["id"] if c.recorded else "unknown" for c in checks})
    return {
        "iterations": len(checks),
        "numerics": numerics.fingerprint()["id"],
        "recorded_numerics": [None if i == "unknown" else i for i in ids],
        "identical": sum(c.difference.identical for c in checks),
        "max_difference": {
            "cost": max(c.difference.cost for c in checks),
            "error": max(c.difference.error for c in checks),
        },
        "tolerance": float(task.outcome_tolerance.atol),
        "unit": str(task.cost_unit),
    }
