"""How a run that stops part-way is reported: what was kept, and how to go on.

A run (a benchmark, a live episode, a dataset collection) can stop in three ways, and each
keeps everything recorded so far:

* the operator stops it (``OperatorStopped``: end of input at a manual executor's prompt):
  exit status 0, "stopped: ...";
* Ctrl-C (``KeyboardInterrupt``), SIGTERM or SIGHUP (`Interrupted`): exit status 130, 143 or
  129, "interrupted (SIGTERM) ...", on stderr, with what became of an executor call in flight
  (it was stopped: a rerun asks before executing it again; or its answer was recorded);
* an error the user can fix -- an endpoint that is down, a method or task that refuses, a
  broken executor (`RUN_ERRORS`, or the errors a `StopNotice` names): exit status 1, the error
  and "... stopped".

A `StopNotice` says, for one kind of run, where its results are and how to resume it;
`StopNotice.stopped` turns an exception into the `Stopped` message and exit status, or None
for an exception that is none of these (a bug keeps its traceback).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path


def run_errors() -> tuple[type[BaseException], ...]:
    """The errors that stop a run which a rerun resumes once they are fixed: a language model
    that fails (`LLMError`), a method or task that refuses (`MethodError`, `TaskError`), an
    executor that fails (`ExecutorError`), a file that cannot be written (`StorageError`: a
    full disk, a read-only folder)."""
    from icpi.errors import StorageError
    from icpi.llm.base import LLMError
    from icpi.methods.base import MethodError
    from icpi.tasks.base import TaskError
    from icpi.tasks.real.executor import ExecutorError

    return (LLMError, MethodError, TaskError, ExecutorError, StorageError)


@dataclass(frozen=True)
class Stopped:
    """The report of a stopped run: its one-line message and the command's exit status."""

    message: str
    exit_code: int
    #: printed on stderr (an interruption, an error), else on stdout
    to_stderr: bool
    #: printed as an error (``error: ...``)
    is_error: bool


@dataclass(frozen=True)
class StopNotice:
    """Where a kind of run keeps its results and how it resumes, for its stop messages."""

    #: e.g. "everything done so far is in runs/a/results.jsonl"
    kept: str
    #: e.g. "resume with: icpi benchmark --out runs/a"
    resume: str
    #: what stopped, e.g. "the run", "the episode", "collection"
    what: str
    #: how to resume after the operator stopped it (default: `resume`)
    resume_after_stop: str | None = None
    #: the errors that stop the run (default: `run_errors()`)
    errors: tuple[type[BaseException], ...] | None = None

    def stopped(self, exc: BaseException, elapsed_s: float | None = None) -> Stopped | None:
        """The report of a run stopped by `exc` after `elapsed_s` seconds (said after an
        interruption when given); None when `exc` is not a way a run stops."""
        from icpi.tasks.real.executor import UNKNOWN, OperatorStopped
        from icpi.tasks.real.interrupts import Interrupted

        if isinstance(exc, OperatorStopped):
            resume = self.resume_after_stop or self.resume
            return Stopped(f"stopped: {exc}; {self.kept}; {resume}", 0, False, False)
        if isinstance(exc, KeyboardInterrupt):
            after = "" if elapsed_s is None else f" after {elapsed_s:.0f} s"
            code, name = 130, ""
            if isinstance(exc, Interrupted):
                code, name = exc.exit_code, f" ({exc.name})"
            said = "".join(f"; {note}" for note in getattr(exc, "__notes__", ()))
            if getattr(exc, "call_state", None) == UNKNOWN:
                said += (
                    "; a rerun asks before executing that policy again (or give "
                    "--reexecute-unfinished / --skip-unfinished)"
                )
            message = f"interrupted{name}{after}{said}; {self.kept}; {self.resume}"
            return Stopped(message, code, True, False)
        errors = self.errors if self.errors is not None else run_errors()
        if isinstance(exc, errors):
            message = f"{exc}; {self.what} stopped; {self.kept}; once fixed, {self.resume}"
            return Stopped(message, 1, True, True)
        return None


def benchmark_stops(folder: Path, options: Sequence[str] = ()) -> StopNotice:
    """The stop messages of ``icpi benchmark`` into run folder `folder`; `options` are those
    a resume needs again because the folder does not keep them (``--cache DIR``,
    ``--no-cache``)."""
    resume = " ".join(["resume with: icpi benchmark --out", str(folder), *options])
    return StopNotice(
        kept=f"everything done so far is in {folder / 'results.jsonl'}",
        resume=resume,
        what="the run",
        resume_after_stop=f"{resume} --executor ...",
    )


def episode_stops(folder: Path) -> StopNotice:
    """The stop messages of one live episode (``icpi improve``) into run folder `folder`."""
    return StopNotice(
        kept=f"everything recorded is in {folder / 'results.jsonl'}",
        resume=f"rerun the same command (--out {folder}) to resume",
        what="the episode",
    )


def collection_stops(journal: Path) -> StopNotice:
    """The stop messages of ``icpi dataset collect`` journaling into `journal`; only a broken
    executor stops it as an error."""
    from icpi.errors import StorageError
    from icpi.tasks.real.executor import ExecutorError

    return StopNotice(
        kept=f"every execution so far is in {journal}",
        resume="rerun the same command to resume",
        what="collection",
        errors=(ExecutorError, StorageError),
    )


def build_stops(journal: Path | None) -> StopNotice:
    """The stop messages of ``icpi dataset build``: with a journal (hindsight), every rollout
    so far is kept and the same command resumes; without one, nothing is kept. Its errors are
    reported as every command's are (not as a run's)."""
    if journal is None:
        return StopNotice(
            kept="no dataset was written (a hindsight build keeps its rollouts with --journal)",
            resume="rerun the command to build it",
            what="the build",
            errors=(),
        )
    return StopNotice(
        kept=f"every rollout so far is in {journal}",
        resume="rerun the same command to resume",
        what="the build",
        errors=(),
    )
