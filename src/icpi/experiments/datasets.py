"""Building a task's policy-improvement dataset with the builder it asks for (``icpi dataset``).

`build_task_dataset` chooses the builder -- brute force (:mod:`icpi.data.build`: theta*
searched on each training instance) or hindsight relabelling (:mod:`icpi.data.hindsight`,
paper Sec. 4.4) -- from the task's declaration (`Task.dataset_builder`) unless told, checks
that the options given fit it, builds, saves (by default in the user data directory,
`icpi.data.user_path`) and returns the saved file with a one-line summary. With ``workers``
> 1 the training instances (brute force) or guides (hindsight) run in worker processes
through the benchmark's pools (:mod:`icpi.experiments.pools`), each worker building the task
from its reference (a plugin's or a module's task too); the dataset is the one a serial
build gives, bit for bit (each instance or guide draws from its own seeded generator), and
the journal of a hindsight build is written by this process as each guide comes back.
`goal_region` is the box a task's guides may be kept to (``--in-goal-region``);
`prepare_collection`, `collection_printer` and `collect_dataset` are for gathering a dataset
on a real system (``icpi dataset collect``: one process per journal, its lock held by the
executor's guard too, :mod:`icpi.experiments.locks`).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from contextlib import AbstractContextManager, nullcontext
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from icpi.data import build as brute_force
from icpi.data import hindsight
from icpi.data.dataset import ImprovementDataset, shipped_path, user_path
from icpi.errors import InputError
from icpi.experiments.locks import journal_lock
from icpi.experiments.pools import Job, Pending, ProcessPool, drive
from icpi.experiments.settings import attach_executors, check_count
from icpi.tasks.base import Rollout, Task
from icpi.tasks.real.executor import held_by_executors

#: the builders ``--builder`` accepts
BUILDERS = ("brute-force", "hindsight")

#: a progress display: a context manager over `label` whose value is told (done, total)
Progress = Callable[[str], AbstractContextManager[Callable[[int, int], None]]]


@dataclass(frozen=True)
class BuiltDataset:
    """A built and saved dataset, where it went and the line that says so."""

    dataset: ImprovementDataset
    path: Path
    summary: str


def goal_region(task: Task) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """The box the task draws its goals from (`Task.goal_region`); refused if it has none."""
    if task.goal_region is None:
        raise InputError(
            f"task {task.name!r} does not declare a goal region; --in-goal-region needs one"
        )
    return task.goal_region


@dataclass(frozen=True)
class TaskFactory:
    """Builds the task of a reference (a name or "MODULE:NAME") in a worker process."""

    reference: str

    def __call__(self) -> Task:
        import icpi.tasks

        return icpi.tasks.make(self.reference)


@dataclass(frozen=True)
class InstanceJob(Job):
    """One training instance of a brute-force build, run in a worker."""

    seed: int
    samples_per_instance: int

    def run(self, context: Any, **_: Any) -> Any:
        yield brute_force.build_instance(context, self.seed, self.samples_per_instance)

    def describe(self) -> str:
        return f"training instance {self.seed}"


@dataclass(frozen=True)
class GuideJob(Job):
    """One guide of a hindsight build (with its journal lines so far), run in a worker."""

    settings: hindsight.HindsightSettings
    guide: int
    past: tuple[dict[str, Any], ...] = ()
    #: what to do with this guide's unfinished draws (`hindsight.unfinished_decisions`)
    decisions: tuple[tuple[hindsight.Draw, str], ...] = ()

    def run(self, context: Any, **_: Any) -> Any:
        yield hindsight.build_guide(context, self.settings, self.guide, past=list(self.past),
                                    decisions=dict(self.decisions))  # fmt: skip

    def describe(self) -> str:
        return f"hindsight guide {self.guide}"


def _in_pool(
    task: Task, reference: str, jobs: list[Job], workers: int, report: Callable[[Any], None]
) -> list[Any]:
    """Run `jobs` in `workers` worker processes; `report(record)` as each comes back."""
    done: list[Any] = []

    def received(_: Pending, record: Any) -> Any:
        done.append(record)
        report(record)
        return record

    drive(ProcessPool(workers), task, TaskFactory(reference), [Pending(j) for j in jobs],
          received)  # fmt: skip
    return done


def build_task_dataset(
    task_name: str,
    *,
    progress: Progress,
    builder: str | None = None,
    out: Path | None = None,
    instances: int | None = None,
    samples_per_instance: int | None = None,
    first_seed: int | None = None,
    journal: Path | None = None,
    in_goal_region: bool | None = None,
    workers: int = 1,
) -> BuiltDataset:
    """Build the dataset of task `task_name` (a name or "MODULE:NAME") and save it at `out`
    (default: the user data directory, `icpi.data.user_path`; never the package's shipped
    path unless it is given).

    `builder` defaults to the task's (`Task.dataset_builder`); for hindsight, `instances` are
    the guides and `samples_per_instance` the alternatives of each, `journal` records every
    rollout (resumable) and `in_goal_region` (default: `Task.hindsight_in_goal_region`) keeps
    the guides to the task's goal region. Unset counts are the builder's defaults. `workers`
    > 1 runs the instances or guides in that many worker processes.
    """
    import icpi.tasks

    check_count("--instances", instances, 1)
    check_count("--samples-per-instance", samples_per_instance, 1)
    check_count("--first-instance", first_seed, 0)
    check_count("--workers", workers, 1)
    task = icpi.tasks.make(task_name)
    chosen = builder or task.dataset_builder
    if chosen not in BUILDERS:
        raise InputError(f"--builder {chosen!r} is not one of: {', '.join(BUILDERS)}")
    if in_goal_region is None:
        in_goal_region = task.hindsight_in_goal_region
    elif chosen != "hindsight":
        raise InputError("--in-goal-region / --any-guide are for the hindsight builder")
    if journal is not None and chosen != "hindsight":
        raise InputError("--journal is for the hindsight builder (--builder hindsight)")
    path = out if out is not None else user_path(task.name)
    counts = {"first_seed": first_seed}
    if chosen == "hindsight":
        hindsight.check_hindsight_task(task)
        region = goal_region(task) if in_goal_region else None
        counts.update(guides=instances, alternatives=samples_per_instance)
        settings = hindsight.HindsightSettings(
            goal_region=region, **{k: v for k, v in counts.items() if v is not None}
        )
        started = time.perf_counter()
        with progress(f"{task.name}: guides") as report:
            if workers == 1:
                built = hindsight.build_hindsight(task, settings, journal=journal,
                                                  progress=report)  # fmt: skip
            else:
                built = _hindsight_in_pool(task, task_name, settings, journal, workers, report)
        what = f"{settings.guides} guides (hindsight)"
    else:
        counts.update(n_instances=instances, samples_per_instance=samples_per_instance)
        kwargs = {k: v for k, v in counts.items() if v is not None}
        started = time.perf_counter()
        with progress(f"{task.name}: instances") as report:
            if workers == 1:
                # looked up now, so that a replaced builder (a test's) is the one used
                built = brute_force.build_dataset(task, progress=report, **kwargs)
            else:
                built = _brute_force_in_pool(task, task_name, kwargs, workers, report)
        what = f"{len(built.training_seeds)} instances"
    saved = built.save(path)
    seconds = time.perf_counter() - started
    how = f" in {workers} worker processes" if workers > 1 else ""
    summary = f"{len(built)} examples from {what} in {seconds:.1f} s{how} -> {saved}"
    shipped = shipped_path(task.name)
    if shipped.is_file() and Path(saved).resolve() != shipped.resolve():
        summary += (
            f" (a benchmark of {task.name} uses the shipped dataset unless given --dataset {saved})"
        )
    return BuiltDataset(built, Path(saved), summary)


def _brute_force_in_pool(
    task: Task, reference: str, kwargs: dict[str, Any], workers: int,
    report: Callable[[int, int], None],
) -> ImprovementDataset:  # fmt: skip
    n = kwargs.get("n_instances", 30)
    samples = kwargs.get("samples_per_instance", 10)
    first = kwargs.get("first_seed", brute_force.TRAINING_SEED_START)
    brute_force.check_build(n, samples, first)
    jobs: list[Job] = [InstanceJob(first + j, samples) for j in range(n)]
    started = time.perf_counter()
    count = iter(range(1, n + 1))
    done = _in_pool(task, reference, jobs, workers, lambda _: report(next(count), n))
    return brute_force.assemble(task, done, samples_per_instance=samples, first_seed=first,
                                elapsed=time.perf_counter() - started)  # fmt: skip


def _hindsight_in_pool(
    task: Task, reference: str, settings: hindsight.HindsightSettings, journal: Path | None,
    workers: int, report: Callable[[int, int], None],
) -> ImprovementDataset:  # fmt: skip
    book = hindsight.open_journal(task, settings, journal) if journal is not None else None
    entries = book.entries if book is not None else []
    decisions = hindsight.unfinished_decisions(task, book, None)
    jobs: list[Job] = [
        GuideJob(
            settings,
            g,
            tuple(e for e in entries if e.get("guide") == g),
            tuple((d, a) for d, a in decisions.items() if d[1] == g),
        )
        for g in range(settings.guides)
    ]
    started = time.perf_counter()
    count = iter(range(1, settings.guides + 1))

    def journaled(block: hindsight.GuideExamples) -> None:
        if book is not None:
            for entry in block.entries:
                book.write(entry)
        report(next(count), settings.guides)

    done = _in_pool(task, reference, jobs, workers, journaled)
    return hindsight.assemble_hindsight(task, settings, done, elapsed=time.perf_counter()
                                        - started, journal=journal)  # fmt: skip


def prepare_collection(
    task_name: str,
    executor: str,
    executor_timeout: float | None,
    *,
    guides: int,
    alternatives: int,
    seed: int,
    in_goal_region: bool,
) -> tuple[Task, hindsight.HindsightSettings]:
    """The real task `task_name` with its executor attached, and the hindsight settings of
    gathering its dataset (``icpi dataset collect``); a simulated task is refused (its
    dataset is built: ``icpi dataset build``)."""
    import icpi.tasks

    check_count("--guides", guides, 1)
    check_count("--alternatives", alternatives, 1)
    check_count("--seed", seed, 0)
    task = icpi.tasks.make(task_name)
    if task.deterministic:
        raise InputError(
            f"task {task.name!r} is simulated: build its dataset with `icpi dataset build "
            f"--task {task.name}`; `collect` is for real tasks (roll-gc-real, or your own: "
            "docs/real-systems.md)"
        )
    attach_executors([task], executor, executor_timeout)
    settings = hindsight.HindsightSettings(
        guides=guides,
        alternatives=alternatives,
        seed=seed,
        goal_region=goal_region(task) if in_goal_region else None,
    )
    return task, settings


def collection_printer(
    task: Task, say: Callable[[str], None]
) -> Callable[[str, int, int | None, Rollout], None]:
    """The `on_rollout` of a collection (`icpi.data.hindsight.build_hindsight`) that tells
    `say` each execution as it happens: which guide or alternative, its theta, where the state
    ended and (alternatives) the error, in the task's units."""

    def show(kind: str, guide: int, k: int | None, rollout: Rollout) -> None:
        which = f"guide {guide}" + ("" if k is None else f", alternative {k}")
        if kind.endswith("-outside"):
            which += " (outside the goal region: drawn again)"
        final = ", ".join(f"{v:.2f}" for v in rollout.states[-1])
        policy = ", ".join(
            f"{float(v):.4f} {u}" for v, u in zip(rollout.theta, task.space.units, strict=True)
        )
        text = f"{which}: theta ({policy}) -> ({final})"
        if k is not None:
            err = ", ".join(f"{v:.2f}" for v in rollout.error)
            text += f", error ({err}) {task.cost_unit}"
        say(text)

    return show


def collect_dataset(
    task: Task,
    settings: hindsight.HindsightSettings,
    *,
    journal: Path,
    out: Path,
    on_rollout: Callable[[str, int, int | None, Rollout], None] | None = None,
    on_unfinished: Callable[[str], str] | None = None,
    notify: Callable[[str], None] | None = None,
) -> tuple[ImprovementDataset, Path]:
    """Gather a hindsight dataset on a real system into `journal` and save it at `out`,
    holding the journal's lock throughout (a second collection into it stops with one line
    naming this one); `on_unfinished` decides what to do with executions the journal shows
    unfinished (`icpi.data.hindsight.build_hindsight`). Returns the dataset and its path."""
    with journal_lock(journal).acquire(notify) as lock:
        held = held_by_executors(lock.fd) if lock.fd is not None else nullcontext()
        with held:
            built = hindsight.build_hindsight(
                task, settings, journal=journal, on_rollout=on_rollout, on_unfinished=on_unfinished
            )
            saved = built.save(out)
    return built, Path(saved)
