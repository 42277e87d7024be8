"""Run policy-improvement methods on held-out task instances (paper Sec. 5.1.2).

Every method gets the same N held-out instances (seeds 0..N-1 unless told otherwise; a seed
the dataset was built from is refused) and K iterations on each (see
:mod:`icpi.experiments.episodes` for what one iteration does and how a failed rollout ends
an episode). The paper's "best cost after 20 iterations" is the best cost of iterations 0..K
with K = 20. Each iteration is appended to ``results.jsonl`` as soon as it is done (format:
:mod:`icpi.experiments.store`), by this process alone, whatever runs the episodes (an
pool, :mod:`icpi.experiments.pools`: serially here, in threads, worker processes or
Ray tasks). A bug, an LLM endpoint that is down or Ctrl-C stops the run; nothing written so
far is lost.

Resume. Running again into the same folder continues where it stopped: the config must be
identical (the differing keys are named otherwise); complete episodes are skipped; a partial
episode is replayed from its records and continues with the next iteration (checked within
the task's tolerance on other numerics: :mod:`icpi.experiments.episodes`).

One writer. The run holds the folder's lock (:mod:`icpi.experiments.locks`) from before it
reads the folder until it returns; a second run into the same folder stops with one line
naming the holder. A real system's run also keeps an execution journal
(:mod:`icpi.experiments.executions`); a call it finds unfinished is decided by `unfinished`
before anything runs.

Numerics. Every record names the numerics of the process that made it (``numerics``, a
fingerprint). When a run's records start to come from a second set of numerics (a resume on
another machine or with other BLAS kernels, a Ray cluster of mixed nodes), a
:class:`NumericsWarning` says so once per new fingerprint: such a run agrees within each
task's tolerance, not bit for bit (docs/reproducibility.md), and never mixes silently.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Mapping, Sequence
from contextlib import nullcontext
from pathlib import Path
from typing import Any

from icpi.experiments.config import make_config, prepare_folder
from icpi.experiments.episodes import episode_finished
from icpi.experiments.executions import (
    EXECUTIONS_FILE,
    ExecutionJournal,
    UnfinishedPolicy,
    refuse_unfinished,
)
from icpi.experiments.locks import run_lock
from icpi.experiments.plans import RunnerError, TaskPlan, check_request
from icpi.experiments.pools import EpisodeJob, Pending, Pool, SerialPool, drive, plan_source
from icpi.experiments.progress import BenchmarkProgress
from icpi.experiments.store import RESULTS_FILE, ResultWriter, StoreError, group_episodes
from icpi.tasks import numerics
from icpi.tasks.real.executor import held_by_executors


class NumericsWarning(UserWarning):
    """The records of one run now come from processes of different numerics."""


class _NumericsSeen:
    """The numerics fingerprints a run's records came from; warns at each new one."""

    def __init__(self, folder: Path, records: Sequence[Mapping[str, Any]]) -> None:
        self.folder = folder
        self.seen: dict[str | None, dict | None] = {}
        for record in records:
            self._key(record.get("numerics"))

    def _key(self, values: Any) -> str | None:
        key = values["id"] if numerics.is_fingerprint(values) else None
        self.seen.setdefault(key, values if key is not None else None)
        return key

    def add(self, record: Mapping[str, Any]) -> None:
        values = record.get("numerics")
        key = values["id"] if numerics.is_fingerprint(values) else None
        if key in self.seen:
            return
        earlier = [numerics.describe(v) if v else "unknown (records of an older icpi)"
                   for v in self.seen.values()]  # fmt: skip
        self._key(values)
        if earlier:
            new = numerics.describe(values) if key else "unknown"
            warnings.warn(
                f"{self.folder / RESULTS_FILE}: records now come from {len(self.seen)} sets of "
                f"numerics: from here on {new}; before, {'; '.join(earlier)}. Such a run agrees "
                "within each task's tolerance, not bit for bit (docs/reproducibility.md); every "
                "record names its numerics",
                NumericsWarning,
                stacklevel=2,
            )


def run_benchmark(
    plans: Sequence[TaskPlan] | Callable[[], Sequence[TaskPlan]],
    *,
    instances: Sequence[int],
    iterations: int,
    out: str | Path,
    progress: BenchmarkProgress | None = None,
    pool: Pool | None = None,
    unfinished: UnfinishedPolicy | None = None,
    notify: Callable[[str], None] | None = None,
) -> Path:
    """Run (or resume) every plan's methods on `instances` for `iterations` and record all.

    `plans` are the :class:`TaskPlan`s, or a picklable zero-argument callable that builds
    them (e.g. :class:`~icpi.experiments.plans.PlanRequest`; it is called once here and once
    in every worker of a parallel `pool`). `pool` runs the episodes (default
    :class:`~icpi.experiments.pools.SerialPool`); `progress` is an optional
    :class:`BenchmarkProgress` (rich display). Episodes start in the order task, instance,
    (method, model), so an interrupted run has every method on the same first instances.
    `unfinished` decides what to do with each call of a real system that the execution
    journal shows unfinished (default: refuse, naming the flags that decide); `notify` is told
    when the run waits for the folder's lock. Returns the results.jsonl path.
    """
    source = plan_source(plans)
    built = list(plans() if callable(plans) else plans)
    check_request(built, instances, iterations)
    pool = pool if pool is not None else SerialPool()
    real = [p.task.name for p in built if not p.task.deterministic]
    if real and not isinstance(pool, SerialPool):
        raise RunnerError(
            f"task {real[0]!r} runs on a real system (one at a time): run it without "
            f"--workers, --ray or --concurrency (asked for {pool.describe()})"
        )
    folder = Path(out)
    if folder.exists() and not folder.is_dir():
        raise RunnerError(f"--out {folder} exists and is not a folder")
    config = make_config(built, instances, iterations)
    with run_lock(folder).acquire(notify) as lock:
        held = held_by_executors(lock.fd) if real and lock.fd is not None else nullcontext()
        with held:
            folder = prepare_folder(out, config)
            _run_locked(built, source, instances, iterations, folder, progress, pool, unfinished)
    return folder / RESULTS_FILE


def _run_locked(
    built: list[TaskPlan],
    source: Callable[[], Sequence[TaskPlan]],
    instances: Sequence[int],
    iterations: int,
    folder: Path,
    progress: BenchmarkProgress | None,
    pool: Pool,
    unfinished: UnfinishedPolicy | None,
) -> None:
    with ResultWriter(folder / RESULTS_FILE) as writer:
        opened = writer.open()
        seen = _NumericsSeen(folder, opened)
        existing = group_episodes(opened, iterations=iterations, folder=folder)
        jobs = _jobs(built, instances, iterations, existing)
        unknown = sorted(set(existing) - {job.key for job in jobs}, key=str)
        if unknown:
            raise StoreError(
                f"{folder / RESULTS_FILE} holds episodes that the config does not plan: "
                f"{unknown[:5]}"
            )
        pending = [Pending(job) for job in jobs if not episode_finished(job.records, iterations)]
        if isinstance(pool, SerialPool) and any(not p.task.deterministic for p in built):
            pool.journal = _journal(folder, pending, unfinished or refuse_unfinished)
        if progress is not None:
            progress.start(built, instances, iterations, existing)

        def record(_: Pending, record: dict[str, Any]) -> dict[str, Any]:
            seen.add(record)
            written = _write(writer, record, pool)
            if progress is not None:
                progress.update(record)
            return written

        drive(pool, built, source, pending, record)


def _journal(
    folder: Path, pending: list[Pending], unfinished: UnfinishedPolicy
) -> ExecutionJournal:
    """The folder's execution journal, every unfinished call of `pending` decided."""
    journal = ExecutionJournal(folder / EXECUTIONS_FILE)
    nexts = [(p.job.key, len(p.job.records)) for p in pending]
    for call in journal.unfinished(nexts):
        journal.decide(call, unfinished(call.describe()))
    return journal


def _jobs(
    plans: Sequence[TaskPlan],
    instances: Sequence[int],
    iterations: int,
    existing: dict[tuple, list[dict]],
) -> list[EpisodeJob]:
    """Every planned episode with its records so far, in run order."""
    return [
        EpisodeJob(
            task=plan.task.name,
            method=name,
            model=model,
            seed=seed,
            iterations=iterations,
            records=tuple(existing.get((plan.task.name, name, model, seed), [])),
        )
        for plan in plans
        for seed in instances
        for name, model in plan.methods
    ]


def _write(writer: ResultWriter, record: dict[str, Any], pool: Pool) -> dict[str, Any]:
    """Write one record; an interruption meanwhile says where a real system's outcome is."""
    try:
        return writer.write(record)
    except KeyboardInterrupt as exc:
        journal = getattr(pool, "journal", None)
        if journal is not None:
            exc.add_note(
                f"the outcome of iteration {record['iteration']} is in {journal.path}: the "
                "resume writes its record, executing nothing"
            )
        raise
