"""How a run that stops part-way is reported: message, stream and exit status by cause."""

from __future__ import annotations

from pathlib import Path

import pytest

from icpi.experiments import Stopped, benchmark_stops, collection_stops, episode_stops
from icpi.llm import LLMError
from icpi.methods import MethodError
from icpi.tasks import TaskError
from icpi.tasks.real.executor import ExecutorError, OperatorStopped

RUN = Path("runs/a")
RESULTS = RUN / "results.jsonl"


def test_a_benchmark_says_where_its_results_are_and_how_to_resume():
    notice = benchmark_stops(RUN)
    assert notice.stopped(KeyboardInterrupt(), 12.4) == Stopped(
        f"interrupted after 12 s; everything done so far is in {RESULTS}; resume with: icpi "
        f"benchmark --out {RUN}", 130, True, False
    )  # fmt: skip
    assert notice.stopped(OperatorStopped("end of input")) == Stopped(
        f"stopped: end of input; everything done so far is in {RESULTS}; resume with: icpi "
        f"benchmark --out {RUN} --executor ...", 0, False, False
    )  # fmt: skip
    assert notice.stopped(LLMError("endpoint down")) == Stopped(
        f"endpoint down; the run stopped; everything done so far is in {RESULTS}; once fixed, "
        f"resume with: icpi benchmark --out {RUN}", 1, True, True
    )  # fmt: skip


@pytest.mark.parametrize("error", [LLMError, MethodError, TaskError, ExecutorError])
def test_the_errors_a_rerun_resumes_from_stop_a_run(error):
    assert episode_stops(RUN).stopped(error("x")).exit_code == 1


def test_a_bug_is_not_a_way_to_stop():
    assert benchmark_stops(RUN).stopped(ZeroDivisionError()) is None
    assert benchmark_stops(RUN).stopped(SystemExit(3)) is None


def test_a_live_episode_and_a_collection_say_so():
    episode = episode_stops(RUN)
    assert episode.stopped(KeyboardInterrupt()).message == (
        f"interrupted; everything recorded is in {RESULTS}; rerun the same command (--out "
        f"{RUN}) to resume"
    )
    assert "the episode stopped" in episode.stopped(MethodError("m")).message
    collection = collection_stops(Path("d.npz.journal.jsonl"))
    assert collection.stopped(ExecutorError("robot off")).message == (
        "robot off; collection stopped; every execution so far is in d.npz.journal.jsonl; once "
        "fixed, rerun the same command to resume"
    )
    assert collection.stopped(LLMError("not its error")) is None  # a collection asks no model
