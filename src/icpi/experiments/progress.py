"""The terminal display of a running benchmark (rich): one bar per (task, method, model); and
`progress_bar`, the one-line bar of any other long job (a dataset build, a rendering)."""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from typing import Any

import numpy as np

from icpi.experiments.episodes import episode_finished
from icpi.experiments.plans import TaskPlan


class BenchmarkProgress:
    """A rich progress display: one bar per (task, method, model) over instances x
    iterations, with the running mean of the current best cost over the instances started so
    far."""

    def __init__(self, console: Any = None) -> None:
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
        )

        self._progress = Progress(
            TextColumn("{task.fields[label]:<28}"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("{task.fields[stats]}"),
            TimeElapsedColumn(),
            console=console,
            transient=False,
        )
        self._bars: dict[tuple, Any] = {}
        self._best: dict[tuple, dict[int, float | None]] = {}
        self._failed: dict[tuple, int] = {}
        self._iterations = 0

    def start(
        self,
        plans: Sequence[TaskPlan],
        instances: Sequence[int],
        iterations: int,
        existing: Mapping[tuple, Sequence[Mapping[str, Any]]],
    ) -> None:
        self._iterations = iterations
        total = len(instances) * (iterations + 1)
        for plan in plans:
            for name, model in plan.methods:
                key = (plan.task.name, name, model)
                done = 0
                self._best[key] = {}
                self._failed[key] = 0
                for seed in instances:
                    recs = existing.get((*key, seed), [])
                    if recs:
                        self._best[key][seed] = recs[-1].get("best_cost")
                        if episode_finished(recs, iterations):
                            done += iterations + 1
                            self._failed[key] += bool(recs[-1].get("failed"))
                        else:
                            done += len(recs)
                self._bars[key] = self._progress.add_task(
                    "",
                    total=total,
                    completed=done,
                    label=f"{plan.task.name} {name}" + (f" ({model})" if model else ""),
                    stats=self._stats(key),
                )
        self._progress.start()

    def _stats(self, key: tuple) -> str:
        values = [v for v in self._best[key].values() if v is not None]
        text = f"mean best {np.mean(values):.4f}" if values else "mean best -"
        if self._failed[key]:
            text += f" ({self._failed[key]} failed)"
        return text

    def update(self, record: Mapping[str, Any]) -> None:
        key = (record["task"], record["method"], record["model"])
        self._best[key][int(record["instance"])] = record["best_cost"]
        advance = 1
        if record["failed"]:
            self._failed[key] += 1
            # the failed episode's remaining iterations will not run: count them as done
            advance += self._iterations - int(record["iteration"])
        self._progress.update(self._bars[key], advance=advance, stats=self._stats(key))

    def stop(self) -> None:
        self._progress.stop()

    def __enter__(self) -> BenchmarkProgress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


@contextmanager
def progress_bar(
    label: str, console: Any = None, *, working: str | None = None
) -> Iterator[Callable[[int, int], None]]:
    """A one-line bar (`label`, bar, done/total, elapsed time) on `console`; its value,
    ``report(done, total)``, moves it, and with `working` also changes the label to that
    (e.g. from "simulating" to "rendering")."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

    columns = ("{task.description}", BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
    with Progress(*columns, console=console) as progress:
        bar = progress.add_task(label, total=None)

        def report(done: int, total: int) -> None:
            if working is None:
                progress.update(bar, completed=done, total=total)
            else:
                progress.update(bar, description=working, completed=done, total=total)

        yield report
