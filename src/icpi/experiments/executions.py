"""The execution journal of a run on a real system: each call's intent before, its outcome after.

A real robot executes a policy at most once. A run whose task is not deterministic
(``Task.deterministic`` False: ``icpi improve``, ``icpi benchmark --executor``) keeps
``executions.jsonl`` in its run folder beside ``results.jsonl``, one JSON object per line,
each flushed and fsynced before icpi goes on:

* ``{"event": "intent", ...}`` before the executor is started: the episode (``task``,
  ``method``, ``model``, ``instance``), the ``iteration``, the ``call`` (1 for an iteration's
  first, counted on), the policy handed to the rollout (``theta``) and what the iteration's
  record needs that was known before it (``planned``: the method's request, its proposal
  info, the proposal's wall time), with the writer's ``pid``, ``host`` and ``time``;
* ``{"event": "outcome", ...}`` once the call has ended, with the same keys and its ``state``
  (`icpi.tasks.real.executor.CALL_STATES`, or "skipped"): "executed" with the ``rollout``
  (or, for a rollout that failed as a policy, its ``failure``) and ``rollout_s``; "failed"
  (the executor said it did not execute it), "not started" or "unknown" with the ``failure``.

A run resumed into the folder looks at the journal for the iteration after each episode's
last record (`resumption`):

========================================  =================================================
the iteration's last call                 on resume
========================================  =================================================
executed (outcome, but no record: icpi    its record is written from the journal; nothing is
stopped in between)                       executed
failed, not started                       the same policy (the intent's) is executed again
unknown: no outcome line (icpi died or    *unfinished*: executed again only when told
was stopped while it ran), or an outcome  (`REEXECUTE`: ``--reexecute-unfinished``, or "r" at
saying it was stopped or answered         the terminal prompt); `SKIP` (``--skip-unfinished``)
nonsense                                  records the iteration as failed, which ends its
                                          episode, without executing it; with neither and no
                                          terminal to ask, the run refuses to start
skipped                                   its failed record is written from the journal
========================================  =================================================

The policy executed again is always the intent's: no proposal is asked for again.
"""

from __future__ import annotations

import json
import os
import socket
import warnings
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from icpi.errors import IcpiError, InputError, storage_error
from icpi.experiments.store import (
    EpisodeKey,
    StoreError,
    TruncatedLineWarning,
    parse_line,
    to_jsonable,
    utc_now,
)
from icpi.tasks.base import Rollout

EXECUTIONS_FILE = "executions.jsonl"
#: what may be done with an unfinished call (`UnfinishedPolicy`'s answers)
REEXECUTE, SKIP = "reexecute", "skip"
#: the outcome state of a call skipped on resume
SKIPPED = "skipped"
#: the flags that choose for every unfinished call (named in messages)
FLAGS = "--reexecute-unfinished (execute it again) or --skip-unfinished (record it as failed, "


class UnfinishedCallError(IcpiError):
    """A resume found a call whose outcome is unknown, and nobody said what to do with it."""


@dataclass(frozen=True)
class Planned:
    """An iteration as it stands before its rollout: what the rollout is handed, and the
    parts of its record the method decided (JSON values)."""

    handed: Any
    request: Any
    proposal: dict | None
    propose_s: float

    def as_json(self) -> dict[str, Any]:
        return to_jsonable(
            {
                "handed": self.handed,
                "request": self.request,
                "proposal": self.proposal,
                "propose_s": self.propose_s,
            }
        )

    @classmethod
    def from_json(cls, value: Mapping[str, Any]) -> Planned:
        return cls(value["handed"], value["request"], value["proposal"], value["propose_s"])


@dataclass(frozen=True)
class UnfinishedCall:
    """A call whose intent is journalled but whose outcome is not known."""

    key: EpisodeKey
    iteration: int
    call: int
    theta: Any
    started: str
    pid: int | None
    host: str | None
    #: the recorded failure when an outcome line says "unknown", else None (no outcome)
    failure: str | None

    def describe(self) -> str:
        task, method, model, instance = self.key
        shown = f", model {model!r}" if model is not None else ""
        who = f" by icpi pid {self.pid} on {self.host}" if self.pid is not None else ""
        what = (
            f"it ended without a usable answer ({self.failure})"
            if self.failure
            else "no outcome was recorded (icpi stopped while it ran)"
        )
        return (
            f"iteration {self.iteration} of task {task!r}, method {method!r}{shown}, instance "
            f"{instance}: theta {self.theta} was handed to the executor at {self.started}{who} "
            f"and {what}; the robot may have executed it"
        )


#: what to do with an unfinished call, given its description: REEXECUTE or SKIP (or raise)
UnfinishedPolicy = Callable[[str], str]


def refuse_unfinished(description: str) -> str:
    """The policy when nobody can be asked: refuse, naming both flags."""
    raise UnfinishedCallError(
        f"{description}. Not executing it again without asking: rerun on a terminal to be "
        f"asked, or with {FLAGS}which ends its episode)"
    )


def unfinished_policy(
    reexecute: bool, skip: bool, ask: Callable[[str], str] | None = None
) -> UnfinishedPolicy:
    """The policy of ``--reexecute-unfinished`` / ``--skip-unfinished``; with neither, `ask`
    (a terminal prompt: the description and a question -> "r", "s" or "q"), else refuse."""
    if reexecute and skip:
        raise InputError("give --reexecute-unfinished or --skip-unfinished, not both")
    if reexecute:
        return lambda description: REEXECUTE
    if skip:
        return lambda description: SKIP
    if ask is None:
        return refuse_unfinished

    def asked(description: str) -> str:
        answer = ask(
            f"{description}. Execute it again (r), skip it without executing it (s: a run "
            "records it as a failed iteration, which ends its episode; a collection draws the "
            "next) or stop here (q)?"
        )
        if answer == "r":
            return REEXECUTE
        if answer == "s":
            return SKIP
        raise UnfinishedCallError(
            f"{description}: stopped, nothing was executed; rerun to be asked again, or with "
            f"{FLAGS}which ends its episode)"
        )

    return asked


@dataclass(frozen=True)
class Resumption:
    """What the journal says about the next iteration of an episode."""

    #: "record": write the record from the journal; "rerun": execute `planned` again;
    #: "skip": record the iteration as failed without executing it
    kind: str
    planned: Planned
    #: the iteration's last call number
    call: int
    rollout: Rollout | None = None
    failure: str | None = None
    rollout_s: float = 0.0


def rollout_json(rollout: Rollout) -> dict[str, Any]:
    """A rollout as JSON (floats as shortest repr: read back bit for bit)."""
    return to_jsonable(
        {
            "theta": rollout.theta,
            "requested_theta": rollout.requested_theta,
            "clipped": bool(rollout.clipped),
            "states": rollout.states,
            "times": rollout.times,
            "goal": rollout.goal,
            "error": rollout.error,
            "cost": float(rollout.cost),
            "info": dict(rollout.info),
        }
    )


def rollout_from_json(value: Mapping[str, Any]) -> Rollout:
    return Rollout(
        theta=np.asarray(value["theta"], dtype=float),
        requested_theta=np.asarray(value["requested_theta"], dtype=float),
        clipped=bool(value["clipped"]),
        states=np.asarray(value["states"], dtype=float),
        times=np.asarray(value["times"], dtype=float),
        goal=np.asarray(value["goal"], dtype=float),
        error=np.asarray(value["error"], dtype=float),
        cost=float(value["cost"]),
        info=dict(value["info"] or {}),
    )


def _key_of(entry: Mapping[str, Any]) -> tuple[EpisodeKey, int]:
    model = entry.get("model")
    key = (str(entry["task"]), str(entry["method"]), None if model is None else str(model),
           int(entry["instance"]))  # fmt: skip
    return key, int(entry["iteration"])


class ExecutionJournal:
    """The ``executions.jsonl`` of a run folder (see the module docstring)."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        #: (episode key, iteration) -> its entries, in order
        self.entries: dict[tuple[EpisodeKey, int], list[dict[str, Any]]] = {}
        self.decisions: dict[tuple[EpisodeKey, int], str] = {}
        self._host = socket.gethostname()
        if self.path.exists():
            self._read()

    def _read(self) -> None:
        data = self.path.read_bytes()
        lines = data.split(b"\n")
        good = 0
        for number, raw in enumerate(lines, start=1):
            last = number == len(lines)
            if last and raw == b"":
                break
            try:
                entry = parse_line(raw)
                if not last:
                    _key_of(entry)
            except (ValueError, RecursionError, KeyError, TypeError) as exc:
                if last:
                    warnings.warn(
                        f"{self.path}: line {number} is cut off ({exc}); it is ignored (the "
                        "run was killed while writing it)",
                        TruncatedLineWarning,
                        stacklevel=3,
                    )
                    with open(self.path, "r+b") as fh:
                        fh.truncate(good)
                        os.fsync(fh.fileno())
                    break
                raise StoreError(
                    f"{self.path}: line {number} is not a journal entry ({exc}); the file is "
                    "corrupted"
                ) from None
            if last:  # valid JSON without its newline: its write was cut off
                with open(self.path, "r+b") as fh:
                    fh.truncate(good)
                    os.fsync(fh.fileno())
                break
            self.entries.setdefault(_key_of(entry), []).append(entry)
            good += len(raw) + 1

    def _append(self, entry: dict[str, Any]) -> None:
        line = json.dumps(to_jsonable(entry), allow_nan=False, separators=(",", ":"))
        try:
            with open(self.path, "a", encoding="utf-8") as fh:
                fh.write(line + "\n")
                fh.flush()
                os.fsync(fh.fileno())
        except OSError as exc:
            raise storage_error(
                exc,
                self.path,
                "every call journalled before is kept; no policy was started "
                "after it; free space and resume",
            ) from None
        key = _key_of(entry)
        self.entries.setdefault(key, []).append(parse_line(line))

    def _head(self, key: EpisodeKey, iteration: int) -> dict[str, Any]:
        task, method, model, instance = key
        return {"task": task, "method": method, "model": model, "instance": instance,
                "iteration": iteration}  # fmt: skip

    def _calls(self, key: EpisodeKey, iteration: int) -> list[int]:
        entries = self.entries.get((key, iteration), [])
        return [int(e["call"]) for e in entries if e.get("event") == "intent"]

    def intent(self, key: EpisodeKey, iteration: int, planned: Planned) -> int:
        """Journal that `planned` is about to be handed to the executor; its call number."""
        call = max(self._calls(key, iteration), default=0) + 1
        self._append(
            self._head(key, iteration)
            | {
                "event": "intent",
                "call": call,
                "theta": planned.handed,
                "planned": planned.as_json(),
                "pid": os.getpid(),
                "host": self._host,
                "time": utc_now(),
            }  # fmt: skip
        )
        return call

    def outcome(
        self,
        key: EpisodeKey,
        iteration: int,
        call: int,
        state: str,
        *,
        rollout: Rollout | None = None,
        failure: str | None = None,
        rollout_s: float = 0.0,
    ) -> None:
        """Journal how call `call` of an iteration ended."""
        self._append(
            self._head(key, iteration)
            | {
                "event": "outcome",
                "call": call,
                "state": state,
                "rollout": None if rollout is None else rollout_json(rollout),
                "failure": failure,
                "rollout_s": float(rollout_s),
                "pid": os.getpid(),
                "host": self._host,
                "time": utc_now(),
            }  # fmt: skip
        )

    def last_call(
        self, key: EpisodeKey, iteration: int
    ) -> tuple[dict[str, Any], dict[str, Any] | None] | None:
        """The last intent of an iteration and its outcome (None if none), or None."""
        entries = self.entries.get((key, iteration), [])
        intents = [e for e in entries if e.get("event") == "intent"]
        if not intents:
            return None
        intent = intents[-1]
        outcomes = [
            e for e in entries if e.get("event") == "outcome" and e.get("call") == intent["call"]
        ]
        return intent, (outcomes[-1] if outcomes else None)

    def unfinished(self, next_iterations: Iterable[tuple[EpisodeKey, int]]) -> list[UnfinishedCall]:
        """The unfinished calls among the given (episode, next iteration) pairs."""
        found = []
        for key, iteration in next_iterations:
            last = self.last_call(key, iteration)
            if last is None:
                continue
            intent, outcome = last
            if outcome is not None and outcome.get("state") != "unknown":
                continue
            found.append(
                UnfinishedCall(
                    key=key,
                    iteration=iteration,
                    call=int(intent["call"]),
                    theta=intent.get("theta"),
                    started=str(intent.get("time")),
                    pid=intent.get("pid"),
                    host=intent.get("host"),
                    failure=None if outcome is None else outcome.get("failure"),
                )
            )
        return found

    def decide(self, call: UnfinishedCall, decision: str) -> None:
        if decision not in (REEXECUTE, SKIP):
            raise ValueError(f"an unfinished call is {REEXECUTE!r} or {SKIP!r}, got {decision!r}")
        self.decisions[(call.key, call.iteration)] = decision

    def resumption(self, key: EpisodeKey, iteration: int) -> Resumption | None:
        """What to do for an episode's next iteration (module docstring), or None."""
        last = self.last_call(key, iteration)
        if last is None:
            return None
        intent, outcome = last
        planned = Planned.from_json(intent["planned"])
        call = int(intent["call"])
        state = None if outcome is None else outcome.get("state")
        if state == "executed":
            rollout = outcome.get("rollout")
            return Resumption(
                "record", planned, call,
                rollout=None if rollout is None else rollout_from_json(rollout),
                failure=outcome.get("failure"), rollout_s=float(outcome.get("rollout_s") or 0),
            )  # fmt: skip
        if state == SKIPPED:
            return Resumption("skip", planned, call, failure=outcome.get("failure"))
        if state in ("failed", "not started"):
            return Resumption("rerun", planned, call)
        decision = self.decisions.get((key, iteration))
        if decision == REEXECUTE:
            return Resumption("rerun", planned, call)
        if decision == SKIP:
            return Resumption("skip", planned, call, failure=skip_failure(intent))
        raise UnfinishedCallError(  # run_benchmark decides for every call before it starts
            f"{self.path}: iteration {iteration} of {key} is unfinished and undecided"
        )


def skip_failure(intent: Mapping[str, Any]) -> str:
    """The failure recorded for an unfinished call skipped on resume."""
    return (
        f"UnfinishedCall: theta {intent.get('theta')} was handed to the executor at "
        f"{intent.get('time')} and no usable outcome was recorded; not executed again "
        "(--skip-unfinished)"
    )
