"""Build a policy-improvement dataset by hindsight relabelling (paper Sec. 4.4), no search.

On a real system brute force is too slow, but a goal-conditioned task can label its data in
hindsight (the paper's `roll-gc-real`, after Lynch et al. 2019): whatever a policy did, it
solved the task whose goal is its own outcome. For guide g = 0 .. G-1:

1. a *guiding* policy theta_g is drawn uniformly over the policy bounds;
2. it is executed; its hindsight goal is its final state, tau_g = s_T(theta_g);
3. A *alternatives* theta near theta_g are drawn as the brute-force builder draws its samples
   near theta* (`icpi.data.build`: theta = clip(theta_g + eta * w * z), z ~ N(0, I),
   w = theta_max - theta_min, eta log-uniform in [NEAR_SCALE_MIN, NEAR_SCALE_MAX]) and
   executed on the task instance whose goal is tau_g. Each is one example: theta (as
   executed), its error e = s_t(theta) - tau_g as the task computes it (for the final-state
   tasks: s_T(theta) - s_T(theta_g)), its states and goal, and the label
   delta_theta = theta_g - theta. theta_star is theta_g (it reaches tau_g exactly).

With ``goal_region`` (e.g. the task's goal region), a guide whose outcome falls outside it is
executed, journaled and counted, but not used: the next draw replaces it, so the hindsight
goals follow the distribution the task's goals are drawn from (each kept guide costs
1 / (acceptance rate) executions; the dataset's meta records how many were discarded).

Every draw comes from its own generator seeded with (seed, guide, alternative, attempt), so a
build is deterministic and an interrupted one resumes from its journal with the same draws. A
simulated rollout that fails (SimulationError) is redrawn (a new attempt), at most
`MAX_REDRAWS` times per draw, and counted. Examples use instance seeds ``first_seed + g``
(training seeds, disjoint from the benchmark's held-out seeds).

Executions go through two callables, so the same builder serves a simulated task and the
user's hardware (`icpi dataset collect`): ``run_guide(theta, seed)`` and
``run_alternative(theta, goal, seed)``, each returning a `Rollout`. The defaults
(`simulated_runs`) execute guides on ``task.instance(None, seed=seed)`` when the task accepts
a goal-less instance (the roll tasks: the request of a hindsight guide carries no goal), else
on ``task.sample(seed)`` (a goal-conditioned simulation does not depend on its goal), and
alternatives on ``task.instance(goal, seed=seed)``.

With a `journal` (a JSON-lines file), every execution is appended and flushed to disk as it
happens; building again with the same journal skips what it holds (nothing is executed
twice) and refuses a journal written with other settings. On a real system a policy is
executed at most once, so the journal also holds each execution's *intent*, written before
it starts (``{"kind": "intent", "for": "guide" | "alternative", "guide", "alternative",
"attempt", "theta", "pid", "host", "time"}``), and, for a call that ended without a rollout,
how (``{"kind": "call-ended", ..., "state": "failed" | "not started" | "unknown",
"failure"}``: `icpi.tasks.real.executor.CALL_STATES`). Signals wait while an intent or an
outcome is written. On resume, an intent without an outcome, or one that ended "unknown",
is *unfinished*: the robot may have executed it, so it is executed again only if
`on_unfinished` (given the call's description) answers ``"reexecute"``; ``"skip"`` records
it as a failed attempt (``{"kind": "guide-failed", ..., "skipped": true}``) and draws the
next one; without `on_unfinished` the build refuses (`UnfinishedCallError`). A call that
"failed" (the executor said it did not execute it) or was "not started" is executed again, and
so is an unfinished one of a simulated task (``Task.deterministic``: nothing ran on hardware).
A build in worker processes (`build_guide` per guide) journals each guide's lines, intents
first, when the guide comes back (`JournalLines`).
"""

from __future__ import annotations

import json
import os
import socket
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from icpi.data.build import MAX_REDRAWS, NEAR_SCALE_MAX, NEAR_SCALE_MIN, TRAINING_SEED_START
from icpi.data.dataset import DatasetError, ExampleRows, ImprovementDataset
from icpi.errors import InputError, storage_error, write_atomically
from icpi.tasks import Interrupted, deferred_interrupts, numerics
from icpi.tasks.base import Rollout, SimulationError, Task, TaskError

BUILDER = "icpi.data.hindsight.build_hindsight"
#: journal format version (first line of a journal: its header)
JOURNAL_VERSION = 1

RunGuide = Callable[[np.ndarray, int], Rollout]
RunAlternative = Callable[[np.ndarray, np.ndarray, int], Rollout]


class JournalError(DatasetError):
    """A journal that is unreadable or was written with other settings."""


class UnfinishedCallError(JournalError):
    """The journal holds an execution whose outcome is unknown, and nobody said what to do."""


#: the answers of `on_unfinished`
REEXECUTE, SKIP = "reexecute", "skip"
#: the flags that choose for every unfinished call (named in messages)
UNFINISHED_FLAGS = "--reexecute-unfinished or --skip-unfinished"


@dataclass(frozen=True)
class HindsightSettings:
    """Everything that determines a hindsight build (recorded in the dataset's meta)."""

    guides: int = 30
    alternatives: int = 10
    seed: int = 0
    first_seed: int = TRAINING_SEED_START
    near_scale: tuple[float, float] = (NEAR_SCALE_MIN, NEAR_SCALE_MAX)
    max_redraws: int = MAX_REDRAWS
    #: keep only guides whose outcome lies in this box (lowest, highest corner; task units),
    #: e.g. the task's goal region; None keeps every guide
    goal_region: tuple[tuple[float, ...], tuple[float, ...]] | None = None
    #: draws of one guide (outside the region or failed) before the build gives up
    max_guide_draws: int = 200

    def __post_init__(self) -> None:
        for name in ("guides", "alternatives"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise InputError(f"{name} must be an integer >= 1, got {value!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise InputError(f"seed must be a non-negative integer, got {self.seed!r}")
        if self.first_seed < TRAINING_SEED_START:
            raise InputError(
                f"training seeds must start at or above {TRAINING_SEED_START} (seeds below are "
                f"held-out test instances), got first_seed={self.first_seed}"
            )
        low, high = self.near_scale
        if not 0 < low <= high:
            raise InputError(f"near_scale must satisfy 0 < low <= high, got {self.near_scale}")
        if self.goal_region is not None:
            lo, hi = (np.asarray(c, dtype=float) for c in self.goal_region)
            if lo.shape != hi.shape or not np.all(np.isfinite(lo)) or np.any(hi <= lo):
                raise InputError(
                    f"goal_region must be (low, high) corners with low < high, got "
                    f"{self.goal_region}"
                )
            object.__setattr__(self, "goal_region", (tuple(lo.tolist()), tuple(hi.tolist())))

    def as_json(self) -> dict[str, Any]:
        return {
            "guides": self.guides,
            "alternatives": self.alternatives,
            "seed": self.seed,
            "first_seed": self.first_seed,
            "near_scale": [float(v) for v in self.near_scale],
            "max_redraws": self.max_redraws,
            "goal_region": None
            if self.goal_region is None
            else [list(c) for c in self.goal_region],
            "max_guide_draws": self.max_guide_draws,
        }

    def in_region(self, outcome: np.ndarray) -> bool:
        """Whether a guide with this outcome (its final state) is kept."""
        if self.goal_region is None:
            return True
        low, high = (np.asarray(c) for c in self.goal_region)
        return bool(np.all(outcome >= low) and np.all(outcome <= high))


def draw_guide(task: Task, settings: HindsightSettings, guide: int, attempt: int) -> np.ndarray:
    """theta_g, uniform over the bounds, from the generator of (seed, guide, attempt)."""
    rng = np.random.default_rng([settings.seed, guide, 0, attempt])
    return rng.uniform(task.space.low, task.space.high)


def draw_alternative(
    task: Task, settings: HindsightSettings, theta_g: np.ndarray, guide: int, k: int, attempt: int
) -> np.ndarray:
    """Alternative k of a guide: theta_g + eta * w * z, clipped (see the module docstring)."""
    rng = np.random.default_rng([settings.seed, guide, k + 1, attempt])
    low, high = settings.near_scale
    eta = np.exp(rng.uniform(np.log(low), np.log(high)))
    space = task.space
    return np.clip(
        theta_g + eta * space.width * rng.standard_normal(space.dim), space.low, space.high
    )


def simulated_runs(task: Task) -> tuple[RunGuide, RunAlternative]:
    """The default executions of a (simulated) goal-conditioned task."""

    def run_guide(theta: np.ndarray, seed: int) -> Rollout:
        try:
            instance = task.instance(None, seed=seed)
        except (TaskError, TypeError):
            instance = task.sample(seed)
        return instance.rollout(theta)

    def run_alternative(theta: np.ndarray, goal: np.ndarray, seed: int) -> Rollout:
        return task.instance(goal, seed=seed).rollout(theta)

    return run_guide, run_alternative


# ---------------------------------------------------------------------------------- journal


def _jsonable(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (np.floating, np.integer, np.bool_)):
        return value.item()
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, float) and not np.isfinite(value):
        return None
    return value


def rollout_entry(kind: str, guide: int, k: int | None, attempt: int, rollout: Rollout) -> dict:
    """One journal line for an executed rollout."""
    return {
        "kind": kind,
        "guide": guide,
        "alternative": k,
        "attempt": attempt,
        "theta": rollout.theta.tolist(),
        "requested_theta": np.asarray(rollout.requested_theta, dtype=float).tolist(),
        "clipped": bool(rollout.clipped),
        "states": np.asarray(rollout.states, dtype=float).tolist(),
        "times": None if rollout.times is None else np.asarray(rollout.times, float).tolist(),
        "goal": np.asarray(rollout.goal, dtype=float).tolist(),
        "error": np.asarray(rollout.error, dtype=float).tolist(),
        "cost": float(rollout.cost),
        "info": _jsonable({k: v for k, v in rollout.info.items() if k != "tau"}),
        "time": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }


def intent_entry(kind: str, guide: int, k: int | None, attempt: int, theta: np.ndarray) -> dict:
    """The journal line written before a draw is executed (its intent)."""
    return {
        "kind": "intent",
        "for": kind,
        "guide": guide,
        "alternative": k,
        "attempt": attempt,
        "theta": np.asarray(theta, dtype=float).tolist(),
        "pid": os.getpid(),
        "host": socket.gethostname(),
        "time": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }


class Journal:
    """An append-only JSON-lines record of a hindsight build: a header, then one line per
    execution (or failed attempt), each flushed and fsynced as it is written."""

    def __init__(self, path: str | Path, header: dict[str, Any]) -> None:
        self.path = Path(path)
        self.header = {"kind": "header", "journal_version": JOURNAL_VERSION, **header}
        self.entries: list[dict[str, Any]] = []
        if self.path.exists():
            self._read()
        else:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._append(self.header)

    def _read(self) -> None:
        lines = self.path.read_text().splitlines()
        parsed = []
        for number, line in enumerate(lines, start=1):
            try:
                parsed.append(json.loads(line))
            except json.JSONDecodeError:
                if number == len(lines):
                    # the execution in flight when the build stopped: it was never recorded
                    self._truncate(lines[:-1])
                    break
                raise JournalError(
                    f"journal {self.path}, line {number}, is not JSON: {line[:80]!r}"
                ) from None
        if not parsed or parsed[0].get("kind") != "header":
            raise JournalError(f"journal {self.path} does not start with a header line")
        old = parsed[0]
        differing = sorted(
            key
            for key in set(old) | set(self.header)
            if key not in ("created",) and old.get(key) != self.header.get(key)
        )
        if differing:
            details = "; ".join(
                f"{k}: journal has {old.get(k)!r}, now {self.header.get(k)!r}" for k in differing
            )
            raise JournalError(
                f"journal {self.path} was written with other settings ({details}); use the "
                "same settings to resume it, or another file"
            )
        self.header = old
        self.entries = parsed[1:]

    def _truncate(self, lines: list[str]) -> None:
        write_atomically(
            self.path, "".join(line + "\n" for line in lines), kept=f"{self.path} is unchanged"
        )

    def _append(self, entry: Mapping[str, Any]) -> None:
        try:
            with open(self.path, "a") as fh:
                fh.write(json.dumps(_jsonable(entry), sort_keys=True) + "\n")
                fh.flush()
                os.fsync(fh.fileno())
        except OSError as exc:
            raise storage_error(
                exc,
                self.path,
                "every execution written before this one is kept; free space "
                "and rerun the same command to resume",
            ) from None

    def write(self, entry: dict[str, Any]) -> None:
        self._append(entry)
        self.entries.append(json.loads(json.dumps(_jsonable(entry))))

    def intent(self, kind: str, guide: int, k: int | None, attempt: int, theta: np.ndarray) -> None:
        """Journal that a draw is about to be executed."""
        self.write(intent_entry(kind, guide, k, attempt, theta))

    def unfinished(self) -> list[dict[str, Any]]:
        """The intents whose execution has no outcome, or ended "unknown" (in order)."""
        status: dict[tuple, tuple[str, dict[str, Any]]] = {}
        for entry in self.entries:
            kind = entry["kind"]
            if kind == "intent":
                draw = (entry["for"], entry["guide"], entry.get("alternative"), entry["attempt"])
                status[draw] = ("pending", entry)
                continue
            if kind == "call-ended":
                draw = (entry["for"], entry["guide"], entry.get("alternative"), entry["attempt"])
                state = str(entry.get("state"))
            else:
                base = kind.split("-")[0]
                draw = (base, entry["guide"], entry.get("alternative"), entry.get("attempt"))
                state = "executed"
            if draw in status:
                status[draw] = (state, status[draw][1])
        return [intent for state, intent in status.values() if state in ("pending", "unknown")]


class JournalLines:
    """Journal lines kept in memory, as a `Journal` takes them: what a guide built in a worker
    process writes, sent back for the one process that holds the journal to write."""

    def __init__(self) -> None:
        self.entries: list[dict[str, Any]] = []

    def write(self, entry: dict[str, Any]) -> None:
        self.entries.append(json.loads(json.dumps(_jsonable(entry))))

    def intent(self, kind: str, guide: int, k: int | None, attempt: int, theta: np.ndarray) -> None:
        self.write(intent_entry(kind, guide, k, attempt, theta))


def _rollout_of(entry: Mapping[str, Any]) -> Rollout:
    times = entry.get("times")
    return Rollout(
        theta=np.asarray(entry["theta"], dtype=float),
        requested_theta=np.asarray(entry["requested_theta"], dtype=float),
        clipped=bool(entry["clipped"]),
        states=np.asarray(entry["states"], dtype=float),
        times=np.asarray(times, dtype=float) if times is not None else None,
        goal=np.asarray(entry["goal"], dtype=float),
        error=np.asarray(entry["error"], dtype=float),
        cost=float(entry["cost"]),
        info=dict(entry.get("info") or {}),
    )


def _journalled(
    book: Journal | JournalLines,
    run: Callable[[np.ndarray], Rollout],
    kind: str,
    guide: int,
    k: int | None,
    attempt: int,
    theta: np.ndarray,
) -> tuple[Rollout | None, SimulationError | None]:
    """One execution after its intent: the rollout, or the SimulationError of a rollout that
    failed (journalled as a failed attempt). A call that ended otherwise (an executor error,
    a signal) is journalled with its `call_state` and raised again. The caller journals the
    rollout, still inside its deferred section."""
    book.intent(kind, guide, k, attempt, theta)
    try:
        return run(theta), None
    except SimulationError as exc:
        book.write(
            {
                "kind": f"{kind}-failed",
                "guide": guide,
                "alternative": k,
                "attempt": attempt,
                "theta": np.asarray(theta, dtype=float).tolist(),
                "failure": f"{type(exc).__name__}: {exc}",
            }  # fmt: skip
        )
        return None, exc
    except BaseException as exc:
        book.write(
            {
                "kind": "call-ended",
                "for": kind,
                "guide": guide,
                "alternative": k,
                "attempt": attempt,
                "theta": np.asarray(theta, dtype=float).tolist(),
                "state": getattr(exc, "call_state", None) or "unknown",
                "failure": f"{type(exc).__name__}: {exc}",
            }  # fmt: skip
        )
        raise


def _decide(
    book: Journal, intent: Mapping[str, Any], on_unfinished: Callable[[str], str] | None
) -> str:
    """What to do with an unfinished execution: `on_unfinished`'s answer, or a refusal."""
    which = f"{intent['for']} {intent['guide']}"
    if intent.get("alternative") is not None:
        which += f", alternative {intent['alternative']}"
    who = f" by icpi pid {intent.get('pid')} on {intent.get('host')}" if intent.get("pid") else ""
    description = (
        f"journal {book.path}: {which} (attempt {intent['attempt']}), theta {intent['theta']}, "
        f"was handed to the executor at {intent.get('time')}{who} and no usable outcome was "
        "recorded; the robot may have executed it"
    )
    if on_unfinished is None:
        raise UnfinishedCallError(
            f"{description}. Not executing it again without asking: rerun on a terminal to "
            f"be asked, or with --reexecute-unfinished (execute it again) or "
            "--skip-unfinished (count it as a failed draw and draw the next)"
        )
    decision = on_unfinished(description)
    if decision not in (REEXECUTE, SKIP):
        raise ValueError(f"on_unfinished answers {REEXECUTE!r} or {SKIP!r}, got {decision!r}")
    return decision


#: an unfinished draw: (kind, guide, alternative, attempt)
Draw = tuple[str, int, int | None, int]


def unfinished_decisions(
    task: Task, book: Journal | None, on_unfinished: Callable[[str], str] | None
) -> dict[Draw, str]:
    """What to do with each execution `book` shows unfinished, decided before anything runs:
    a simulated (deterministic) task executes it again (nothing ran on hardware); a real one
    asks `on_unfinished`, or refuses (`UnfinishedCallError`) without it."""
    if book is None:
        return {}
    return {
        (e["for"], e["guide"], e.get("alternative"), e["attempt"]): (
            REEXECUTE if task.deterministic else _decide(book, e, on_unfinished)
        )
        for e in book.unfinished()
    }


# ---------------------------------------------------------------------------------- builder


@dataclass
class GuideExamples:
    """One guide of a hindsight build: its outcome (the hindsight goal), the alternatives
    executed towards it, the journal lines its executions wrote and what they counted."""

    guide: int
    seed: int
    theta_g: np.ndarray
    goal: np.ndarray
    alternatives: list[Rollout]
    #: the journal lines this build of the guide wrote (a worker sends them back to be
    #: journalled)
    entries: list[dict[str, Any]]
    executed: dict[str, int]
    failures: dict[str, int]
    outside: dict[str, int]
    reused: int


def _past_of(
    entries: list[dict[str, Any]], kind: str, guide: int, k: int | None
) -> Iterator[dict[str, Any]]:
    """Entries of one draw (all its attempts, failed ones included), in order."""
    for entry in entries:
        if (
            entry["kind"] in (kind, f"{kind}-failed", f"{kind}-outside")
            and entry["guide"] == guide
            and (entry.get("alternative") == k)
        ):
            yield entry


def check_hindsight_task(task: Task) -> None:
    """Refuse a task the hindsight builder cannot relabel, naming what it lacks."""
    if not task.goal_conditioned:
        raise InputError(
            f"hindsight relabelling needs a goal-conditioned task (its goal is the outcome of a "
            f"guiding execution); {task.name!r} has a fixed goal: use the brute-force builder"
        )
    if not task.implements("instance"):
        raise InputError(
            f"task {task.name!r} does not implement instance(goal, seed), which hindsight "
            "relabelling needs (each alternative runs on the instance whose goal is its "
            "guide's outcome); `icpi tasks --check` lists what a task lacks"
        )


def build_guide(
    task: Task,
    settings: HindsightSettings,
    guide: int,
    *,
    past: list[dict[str, Any]] = (),  # type: ignore[assignment]
    journal: Journal | JournalLines | None = None,
    run_guide: RunGuide | None = None,
    run_alternative: RunAlternative | None = None,
    on_rollout: Callable[[str, int, int | None, Rollout], None] | None = None,
    decisions: Mapping[Draw, str] | None = None,
    journal_name: str = "the journal",
) -> GuideExamples:
    """Guide `guide` with its alternatives (steps 1-3 of the module docstring), reusing the
    executions of `past` (this guide's journal lines) and writing every new journal line
    (an execution's intent first) to `journal` as it happens (default: lines kept in memory,
    returned in `GuideExamples.entries`); `decisions` says what to do with the draws the
    journal shows unfinished (`unfinished_decisions`). Deterministic for given settings: a
    build in worker processes (``icpi dataset build --workers N``) runs its guides through
    here too."""
    decisions = decisions or {}
    default_guide, default_alternative = simulated_runs(task)
    run_guide = run_guide or default_guide
    run_alternative = run_alternative or default_alternative
    past = list(past)
    kept = journal is not None
    book = journal if journal is not None else JournalLines()
    first_line = len(book.entries)
    failures = {"guide": 0, "alternative": 0}
    outside = {"guide": 0, "alternative": 0}
    executed = {"guide": 0, "alternative": 0}
    reused = 0

    def execute(
        kind: str,
        k: int | None,
        draw: Callable[[int], np.ndarray],
        run: Callable[[np.ndarray], Rollout],
    ) -> Rollout:
        nonlocal reused
        found = list(_past_of(past, kind, guide, k))
        for entry in found:
            if entry["kind"] == kind:
                expected = np.clip(draw(entry["attempt"]), task.space.low, task.space.high)
                if not np.array_equal(np.asarray(entry["theta"]), expected):
                    raise JournalError(
                        f"{journal_name}: the {kind} ({guide}, {k}) recorded theta "
                        f"{entry['theta']}, the settings draw {expected.tolist()}"
                    )
                reused += 1
                return _rollout_of(entry)
        failures[kind] += sum(1 for e in found if e["kind"].endswith("-failed"))
        outside[kind] += sum(1 for e in found if e["kind"].endswith("-outside"))
        attempt = len(found)
        limit = settings.max_guide_draws if kind == "guide" else settings.max_redraws
        while True:
            if attempt > limit:
                raise SimulationError(
                    f"{kind} {guide}: {attempt} draws failed or fell outside the goal region "
                    f"{settings.goal_region}; widen the region or raise the draw limit"
                )
            theta = draw(attempt)
            if decisions.get((kind, guide, k, attempt)) == SKIP:
                failures[kind] += 1
                book.write(
                    {
                        "kind": f"{kind}-failed",
                        "guide": guide,
                        "alternative": k,
                        "attempt": attempt,
                        "theta": theta.tolist(),
                        "skipped": True,
                        "failure": "UnfinishedCall: its outcome is unknown; not executed again "
                        "(--skip-unfinished)",
                    }  # fmt: skip
                )
                attempt += 1
                continue
            try:
                with deferred_interrupts():  # an outcome that came back is journalled first
                    rollout, failure = _journalled(book, run, kind, guide, k, attempt, theta)
                    away = (
                        rollout is not None
                        and kind == "guide"
                        and not settings.in_region(np.asarray(rollout.states[-1]))
                    )
                    if rollout is not None:
                        entry_kind = f"{kind}-outside" if away else kind
                        book.write(rollout_entry(entry_kind, guide, k, attempt, rollout))
            except Interrupted as exc:
                if exc.call_state is None and kept:  # after the answer came back
                    exc.call_state = "executed"
                    which = f"{kind} {guide}" + ("" if k is None else f", alternative {k}")
                    exc.add_note(f"the executor had answered {which}: its outcome is in "
                                 f"{journal_name} and the resume uses it")  # fmt: skip
                raise
            if rollout is None:
                failures[kind] += 1
                attempt += 1
                if attempt > limit:
                    raise failure
                continue
            executed[kind] += 1
            if away:
                outside[kind] += 1
                if on_rollout is not None:
                    on_rollout(f"{kind}-outside", guide, k, rollout)
                attempt += 1
                continue
            if on_rollout is not None:
                on_rollout(kind, guide, k, rollout)
            return rollout

    seed = settings.first_seed + guide
    guide_rollout = execute(
        "guide",
        None,
        lambda a: draw_guide(task, settings, guide, a),
        lambda theta: run_guide(theta, seed),
    )
    theta_g = guide_rollout.theta
    goal = np.asarray(guide_rollout.states[-1], dtype=float)
    alternatives = [
        execute(
            "alternative",
            k,
            lambda a, k=k: draw_alternative(task, settings, theta_g, guide, k, a),
            lambda theta: run_alternative(theta, goal, seed),
        )
        for k in range(settings.alternatives)
    ]
    entries = book.entries[first_line:]
    return GuideExamples(guide, seed, theta_g, goal, alternatives, entries, executed, failures,
                         outside, reused)  # fmt: skip


def assemble_hindsight(
    task: Task,
    settings: HindsightSettings,
    guides: list[GuideExamples],
    *,
    elapsed: float,
    journal: Path | None = None,
) -> ImprovementDataset:
    """The dataset of built guides (in guide order), with the build's meta."""
    rows = ExampleRows()
    guides = sorted(guides, key=lambda g: g.guide)
    for block in guides:
        for alt in block.alternatives:
            rows.add(alt, block.theta_g, block.seed, goal=block.goal)
    outcomes = [g.goal for g in guides]
    spread = np.ptp(np.array(outcomes), axis=0) if outcomes else np.zeros(task.state_dim)

    def total(counter: str, kind: str) -> int:
        return sum(getattr(g, counter)[kind] for g in guides)

    costs = rows.costs
    meta: dict[str, Any] = {
        "builder": BUILDER,
        "settings": settings.as_json(),
        "stats": {
            "executions": total("executed", "guide") + total("executed", "alternative"),
            "guide_executions": total("executed", "guide"),
            "reused_from_journal": sum(g.reused for g in guides),
            "failed_guide_rollouts": total("failures", "guide"),
            "failed_alternative_rollouts": total("failures", "alternative"),
            "guides_outside_goal_region": total("outside", "guide"),
            "cost_unit": str(task.cost_unit),
            "cost": {"median": float(np.median(costs)), "max": float(costs.max())},
            "goal_spread": [float(v) for v in spread],
        },
        "build_seconds": round(elapsed, 1),
        "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        # the numerics that built it: a rebuild elsewhere agrees within the task's tolerance
        # where the search takes the same branches (docs/reproducibility.md)
        "numerics": numerics.fingerprint(),
    }
    if journal is not None:
        meta["settings"]["journal"] = Path(journal).name
    return rows.dataset(task.name, str(task.version), meta)


def open_journal(task: Task, settings: HindsightSettings, path: str | Path) -> Journal:
    """The journal of a build of `task` with `settings` at `path` (new, or resumed)."""
    return Journal(
        path, {"task": task.name, "task_version": str(task.version), "settings": settings.as_json()}
    )


def build_hindsight(
    task: Task,
    settings: HindsightSettings = HindsightSettings(),
    *,
    run_guide: RunGuide | None = None,
    run_alternative: RunAlternative | None = None,
    journal: str | Path | None = None,
    progress: Callable[[int, int], None] | None = None,
    on_rollout: Callable[[str, int, int | None, Rollout], None] | None = None,
    on_unfinished: Callable[[str], str] | None = None,
) -> ImprovementDataset:
    """Build a hindsight-relabelled dataset of ``guides x alternatives`` examples.

    `progress(done, total)` is called after each guide (with its alternatives); `on_rollout(
    kind, guide, alternative, rollout)` after each execution ("guide" or "alternative"), e.g.
    to print it live; `on_unfinished(description)` decides, before anything runs, what to do
    with each execution the journal shows unfinished (`REEXECUTE` or `SKIP`). See the module
    docstring for the procedure and the journal.
    """
    check_hindsight_task(task)
    book = open_journal(task, settings, journal) if journal is not None else None
    decisions = unfinished_decisions(task, book, on_unfinished)
    started = time.perf_counter()
    guides = []
    name = f"journal {book.path}" if book is not None else "the journal"
    for g in range(settings.guides):
        past = [e for e in book.entries if e.get("guide") == g] if book is not None else []
        guides.append(
            build_guide(
                task, settings, g, past=past, journal=book,
                run_guide=run_guide, run_alternative=run_alternative, on_rollout=on_rollout,
                decisions=decisions, journal_name=name,
            )
        )  # fmt: skip
        if progress is not None:
            progress(g + 1, settings.guides)
    elapsed = time.perf_counter() - started
    return assemble_hindsight(
        task, settings, guides, elapsed=elapsed, journal=book.path if book is not None else None
    )
