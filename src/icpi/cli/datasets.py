"""``icpi dataset build | show | collect``: policy-improvement datasets built in simulation,
summarised, or gathered on a real system."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

from icpi.cli.console import (
    console,
    fail,
    print_table,
    renamed,
    reported_stops,
    say,
    unfinished_choice,
    user_errors,
)
from icpi.cli.options import (
    Builder,
    BuildJournal,
    BuildOut,
    BuildWorkers,
    CollectExecutor,
    CollectJournal,
    DatasetPath,
    ExecutorTimeout,
    InGoalRegion,
    KeepInGoalRegion,
    OldFirstSeed,
    Opt,
    ReexecuteUnfinished,
    SamplesPerInstance,
    ShowTask,
    SkipUnfinished,
    TrainingInstances,
)


def dataset_build_command(
    task: Annotated[str, Opt("--task", "-t", help="Task to build the dataset for.")],
    out: BuildOut = None,
    instances: TrainingInstances = None,
    samples_per_instance: SamplesPerInstance = None,
    first_instance: Annotated[int | None, Opt(help="Seed of the first training instance.")] = None,
    builder: Builder = None,
    journal: BuildJournal = None,
    in_goal_region: InGoalRegion = None,
    workers: BuildWorkers = 1,
    old_first_seed: OldFirstSeed = None,
) -> None:
    """Build and save a policy-improvement dataset (brute force, or hindsight relabelling)."""
    from icpi.experiments import build_stops, build_task_dataset, progress_bar

    first_seed = renamed("--first-seed", "--first-instance", old_first_seed, first_instance)
    with user_errors(), reported_stops(build_stops(journal)):
        built = build_task_dataset(
            task, progress=lambda label: progress_bar(label, console), builder=builder, out=out,
            instances=instances,
            samples_per_instance=samples_per_instance, first_seed=first_seed,
            journal=journal, in_goal_region=in_goal_region, workers=workers,
        )  # fmt: skip
        say(built.summary)


def dataset_show_command(path: DatasetPath = None, task: ShowTask = None) -> None:
    """Summarise a dataset: task, size, training seeds, cost and label ranges."""
    import icpi.tasks
    from icpi.data import default_path, load, user_path

    with user_errors():
        if (path is None) == (task is None):
            raise fail("give either a dataset PATH or --task TASK (one of them)")
        if task is not None:
            name = icpi.tasks.spec(task).name  # refuses an unknown task by name
            path = default_path(name)
            if path is None:
                raise fail(f"task {name!r} has no dataset: none is shipped, none is in "
                           f"{user_path(name)}; build one with `icpi dataset build --task "
                           f"{task}`")  # fmt: skip
        print_table(f"dataset {path}", ("", ""), load(path).summary(), show_header=False)


def dataset_collect_command(
    task: Annotated[
        str, Opt("--task", "-t", help="A real task (roll-gc-real, or your own RealTask).")
    ],
    executor: CollectExecutor,
    out: Annotated[Path, Opt(help="The dataset file (.npz) to write at the end.")],
    guides: Annotated[int, Opt(help="Guiding executions G.")] = 30,
    alternatives: Annotated[int, Opt(help="Alternatives A near each guide.")] = 10,
    journal: CollectJournal = None,
    seed: Annotated[int, Opt(help="Seed of the guides' and alternatives' draws.")] = 0,
    executor_timeout: ExecutorTimeout = None,
    in_goal_region: KeepInGoalRegion = False,
    reexecute_unfinished: ReexecuteUnfinished = False,
    skip_unfinished: SkipUnfinished = False,
) -> None:
    """Gather a hindsight dataset on the hardware, journaled as it happens; resumable."""
    from icpi import experiments as ex

    with user_errors():
        the_task, settings = ex.prepare_collection(
            task, executor, executor_timeout, guides=guides, alternatives=alternatives,
            seed=seed, in_goal_region=in_goal_region,
        )  # fmt: skip
        journal = journal if journal is not None else out.with_name(out.name + ".journal.jsonl")
        say(
            f"collect: task {task}, {guides} guides x {alternatives} alternatives = "
            f"{guides * (alternatives + 1)} executions; journal {journal}"
        )
        unfinished = unfinished_choice(reexecute_unfinished, skip_unfinished)
        with reported_stops(ex.collection_stops(journal)):
            built, saved = ex.collect_dataset(
                the_task, settings, journal=journal, out=out, notify=say,
                on_rollout=ex.collection_printer(the_task, say), on_unfinished=unfinished,
            )  # fmt: skip
        stats = built.meta["stats"]
        say(
            f"{len(built)} examples ({stats['executions']} executed now, "
            f"{stats['reused_from_journal']} from the journal) -> {saved}"
        )
