"""The execution journal of a real system's run: what a resume does with the call after an
episode's last record (its answer came back, it failed, it is unfinished), in-process with an
executor that counts its calls and can be stopped at any point."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import icpi.methods
from icpi.errors import InputError
from icpi.experiments import RunnerError, TaskPlan, run_benchmark, unfinished_policy
from icpi.experiments.executions import (
    EXECUTIONS_FILE,
    REEXECUTE,
    SKIP,
    ExecutionJournal,
    UnfinishedCallError,
    refuse_unfinished,
)
from icpi.tasks.real.executor import FAILED, Execution, Executor, ExecutorError
from icpi.tasks.real.interrupts import Interrupted
from icpi.tasks.real.roll_real import RollRealTask

TIMING = ("propose_s", "rollout_s", "time")


class Robot(Executor):
    """Executes theta at once (the ball's pixel is a function of theta); `stop_at` = (call,
    where) raises at that call: "before" (an Interrupted before it starts), "during" (an
    Interrupted after it ran: outcome unknown), "refused" (an ExecutorError: exit status),
    "answered" (an Interrupted noted after the answer: the journal writes it first)."""

    spec = "robot"

    def __init__(self, stop_at: tuple[int, str] | None = None) -> None:
        self.calls: list[list[float]] = []
        self.stop_at = stop_at

    def execute(self, request):
        number = len(self.calls) + 1
        where = self.stop_at[1] if self.stop_at and self.stop_at[0] == number else None
        if where == "before":
            exc = Interrupted(15)
            exc.call_state = "not started"
            raise exc
        self.calls.append(list(request.theta))
        if where == "during":
            exc = Interrupted(2)
            exc.call_state = "unknown"
            raise exc
        if where == "refused":
            raise ExecutorError("executor 'robot' exited with status 4", FAILED)
        theta = request.theta
        states = np.array([[100.0 + 800.0 * theta[1], 180.0 + 200.0 * theta[0]]])
        if where == "answered":
            import os
            import signal

            os.kill(os.getpid(), signal.SIGTERM)  # noted: the journal is written first
        return Execution(states=states, times=None, info={"source": "robot"})


def plan(robot: Robot) -> TaskPlan:
    task = RollRealTask(robot, goal=np.array([300.0, 170.0]))
    method = icpi.methods.make("random-shooting", task)
    return TaskPlan(task=task, methods={"random-shooting": method})


def run(folder: Path, robot: Robot, **kwargs) -> list[dict]:
    from icpi.tasks.real.interrupts import handle_signals

    with handle_signals():
        run_benchmark([plan(robot)], instances=[0], iterations=3, out=folder, **kwargs)
    return records(folder)


def records(folder: Path) -> list[dict]:
    rows = [json.loads(line) for line in (folder / "results.jsonl").read_text().splitlines()]
    for row in rows:
        for key in TIMING:
            row.pop(key)
        row["rollout_info"] = {k: v for k, v in (row["rollout_info"] or {}).items()
                               if k != "wall_time_s"}  # fmt: skip
    return rows


def journal(folder: Path) -> list[dict]:
    return [json.loads(line) for line in (folder / EXECUTIONS_FILE).read_text().splitlines()]


@pytest.fixture(scope="module")
def whole(tmp_path_factory) -> list[dict]:
    """The records of the uninterrupted episode."""
    return run(tmp_path_factory.mktemp("whole") / "run", Robot())


def test_every_call_is_journalled_intent_then_outcome(tmp_path, whole):
    robot = Robot()
    assert run(tmp_path / "run", robot) == whole
    events = [(e["event"], e["iteration"], e.get("state")) for e in journal(tmp_path / "run")]
    assert events == [("intent", i, None) if n % 2 == 0 else ("outcome", i, "executed")
                      for i in range(4) for n in range(2)]  # fmt: skip
    assert len(robot.calls) == 4


def test_an_answer_that_came_back_becomes_its_record_without_executing(tmp_path, whole):
    robot = Robot(stop_at=(2, "answered"))
    with pytest.raises(Interrupted) as caught:
        run(tmp_path / "run", robot)
    assert caught.value.call_state == "executed"
    assert "the executor had answered iteration 1" in " ".join(caught.value.__notes__)
    # the answer is journalled; the record was never written
    assert len(records(tmp_path / "run")) == 1
    resumed = Robot()
    assert run(tmp_path / "run", resumed) == whole
    assert len(resumed.calls) == 2 and resumed.calls[0] != robot.calls[1]  # 2 and 3 only


def test_a_call_that_never_started_runs_again_without_asking(tmp_path, whole):
    with pytest.raises(Interrupted):
        run(tmp_path / "run", Robot(stop_at=(2, "before")))
    resumed = Robot()
    assert run(tmp_path / "run", resumed) == whole  # refuse_unfinished was never consulted
    assert len(resumed.calls) == 3


def test_a_refused_call_runs_again_with_the_same_policy(tmp_path, whole):
    robot = Robot(stop_at=(3, "refused"))
    with pytest.raises(ExecutorError):
        run(tmp_path / "run", robot)
    resumed = Robot()
    assert run(tmp_path / "run", resumed) == whole
    assert resumed.calls[0] == robot.calls[2]  # the intent's policy, not a new proposal


def test_an_unfinished_call_is_not_executed_again_without_being_told(tmp_path, whole):
    robot = Robot(stop_at=(2, "during"))
    with pytest.raises(Interrupted):
        run(tmp_path / "run", robot)
    folder = tmp_path / "run"
    with pytest.raises(UnfinishedCallError) as caught:
        run(folder, Robot())
    message = str(caught.value)
    assert "iteration 1 of task 'roll-gc-real', method 'random-shooting', instance 0" in message
    assert "--reexecute-unfinished" in message and "--skip-unfinished" in message
    assert "\n" not in message
    # told to execute it again: the same policy, once more
    again = Robot()
    assert run(folder, again, unfinished=lambda description: REEXECUTE) == whole
    assert again.calls[0] == robot.calls[1] and len(again.calls) == 3
    calls = [e["call"] for e in journal(folder) if e["iteration"] == 1 and e["event"] == "intent"]
    assert calls == [1, 2]


def test_a_skipped_call_is_a_failed_iteration_that_ends_the_episode(tmp_path):
    with pytest.raises(Interrupted):
        run(tmp_path / "run", Robot(stop_at=(2, "during")))
    later = Robot()
    rows = run(tmp_path / "run", later, unfinished=lambda description: SKIP)
    assert later.calls == [] and [r["iteration"] for r in rows] == [0, 1]
    assert rows[1]["failed"] and rows[1]["failure"].startswith("UnfinishedCall:")
    assert journal(tmp_path / "run")[-1]["state"] == "skipped"
    assert run(tmp_path / "run", Robot()) == rows  # finished: nothing more to do


def test_a_cut_off_journal_line_is_dropped(tmp_path):
    path = tmp_path / EXECUTIONS_FILE
    line = json.dumps({"event": "intent", "task": "t", "method": "m", "model": None,
                       "instance": 0, "iteration": 0, "call": 1, "theta": [0.0],
                       "planned": {"handed": [0.0], "request": [0.0], "proposal": None,
                                   "propose_s": 0.0}})  # fmt: skip
    path.write_text(line + "\n" + line[:30])
    with pytest.warns(UserWarning, match="cut off"):
        book = ExecutionJournal(path)
    assert path.read_text() == line + "\n" and len(book.unfinished([(("t", "m", None, 0), 0)])) == 1


def test_the_unfinished_policy_of_the_flags_and_the_prompt():
    assert unfinished_policy(True, False)("x") == REEXECUTE
    assert unfinished_policy(False, True)("x") == SKIP
    assert unfinished_policy(False, False) is refuse_unfinished
    with pytest.raises(InputError, match="not both"):
        unfinished_policy(True, True)
    asked: list[str] = []
    policy = unfinished_policy(False, False, ask=lambda q: asked.append(q) or "s")
    assert policy("iteration 1 ...") == SKIP and "Execute it again (r)" in asked[0]
    with pytest.raises(UnfinishedCallError, match="stopped, nothing was executed"):
        unfinished_policy(False, False, ask=lambda q: "q")("iteration 1 ...")


def test_a_real_system_runs_serially_only(tmp_path):
    from icpi.experiments import ThreadPool

    with pytest.raises(RunnerError, match="one at a time"):
        run_benchmark([plan(Robot())], instances=[0], iterations=1, out=tmp_path / "r",
                      pool=ThreadPool(2))  # fmt: skip
