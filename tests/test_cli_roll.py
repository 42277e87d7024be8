"""The real-system commands end to end: `icpi improve`, `icpi dataset collect`, `icpi dataset
build` (hindsight) and `icpi benchmark --executor`, through a real subprocess executor that
simulates with roll-gc, and a manual operator whose input comes from a script."""

from __future__ import annotations

import json
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from icpi.cli import app
from icpi.data import load

runner = CliRunner()
SIM = f"{sys.executable} -m icpi.tasks.real.executor_sim"


def invoke(*args: str, input: str | None = None):
    return runner.invoke(app, list(args), input=input)


def text(result) -> str:
    return " ".join(result.output.split())


def flaky_executor(tmp_path: Path, fail_on: int) -> tuple[str, Path]:
    """A command that logs each call and delegates to the simulating executor, except that
    its call number `fail_on` fails (a camera that drops out); returns (command, log)."""
    log = tmp_path / "calls.log"
    path = tmp_path / "flaky.py"
    path.write_text(
        textwrap.dedent(f"""
        import json, subprocess, sys
        request = sys.stdin.read()
        with open({str(log)!r}, "a") as fh:
            fh.write(json.dumps(json.loads(request)["theta"]) + "\\n")
        calls = sum(1 for _ in open({str(log)!r}))
        if calls == {fail_on}:
            sys.stderr.write("camera lost")
            sys.exit(4)
        done = subprocess.run({SIM.split()!r}, input=request, capture_output=True, text=True)
        sys.stdout.write(done.stdout)
        sys.exit(done.returncode)
    """)
    )
    return f"{sys.executable} {path}", log


def records(folder: Path) -> list[dict]:
    return [json.loads(line) for line in (folder / "results.jsonl").read_text().splitlines()]


@pytest.fixture(autouse=True)
def in_tmp(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)


def test_improve_runs_a_live_episode_and_resumes_without_re_executing(tmp_path: Path) -> None:
    command, log = flaky_executor(tmp_path, fail_on=3)
    args = [
        "improve",
        "--task",
        "roll-gc-real",
        "--executor",
        command,
        "--goal",
        "300,170",
        "--method",
        "random-shooting",
        "--iterations",
        "3",
        "--out",
        "live",
    ]
    first = invoke(*args)
    assert first.exit_code == 1
    out = text(first)
    assert "iteration 0: theta (0.0000 rad, 0.2310 m, 2.7500 s)" in out
    assert "camera lost" in out and f"executor {command!r}" in out
    assert "rerun the same command (--out live) to resume" in out
    assert len(records(tmp_path / "live")) == 2
    # the rerun takes iterations 0 and 1 as recorded and executes 2 and 3 only
    second = invoke(*args)
    assert second.exit_code == 0, second.output
    assert "resuming: 2 iteration(s) recorded" in text(second)
    done = records(tmp_path / "live")
    assert [r["iteration"] for r in done] == [0, 1, 2, 3]
    calls = log.read_text().splitlines()
    assert len(calls) == 3 + 2  # 2 executed, 1 failed, then 2 more: nothing twice
    for record in done:
        assert record["goal"] == [300.0, 170.0] and len(record["states"]) == 2
    # the usual records: the report works
    report = invoke("report", "live")
    assert report.exit_code == 0, report.output
    assert "roll-gc-real [px]" in report.output


def test_improve_with_a_manual_operator_stops_at_end_of_input_and_resumes(tmp_path: Path) -> None:
    args = [
        "improve",
        "--task",
        "roll-gc-real",
        "--executor",
        "manual",
        "--goal",
        "300,170",
        "--method",
        "random-shooting",
        "--iterations",
        "2",
        "--out",
        "manual",
    ]
    first = invoke(*args, input="no idea\n250 175\n")
    assert first.exit_code == 0, first.output
    out = text(first)
    assert "execute roll-gc-real: angle = 0.0000 rad, distance = 0.2310 m" in out
    assert "is not a pixel" in out and "try again" in out
    assert "stopped: end of input" in out and "resume" in out
    assert len(records(tmp_path / "manual")) == 1
    second = invoke(*args, input="290 171\n301 170\n")
    assert second.exit_code == 0, second.output
    done = records(tmp_path / "manual")
    assert [r["iteration"] for r in done] == [0, 1, 2]
    np.testing.assert_allclose(done[0]["error"], [-50.0, 5.0])
    assert done[-1]["best_cost"] == pytest.approx(1.0)


def test_collect_journals_every_execution_and_resumes(tmp_path: Path) -> None:
    command, log = flaky_executor(tmp_path, fail_on=3)
    args = [
        "dataset",
        "collect",
        "--task",
        "roll-gc-real",
        "--executor",
        command,
        "--guides",
        "1",
        "--alternatives",
        "2",
        "--out",
        "real.npz",
    ]
    first = invoke(*args)
    assert first.exit_code == 1
    assert "camera lost" in text(first) and "rerun the same command to resume" in text(first)
    journal = tmp_path / "real.npz.journal.jsonl"
    kinds = [json.loads(line)["kind"] for line in journal.read_text().splitlines()]
    # the header; the guide and one alternative, each intent then outcome; the failed call
    assert kinds == ["header", "intent", "guide", "intent", "alternative", "intent", "call-ended"]
    assert json.loads(journal.read_text().splitlines()[-1])["state"] == "failed"
    second = invoke(*args)
    assert second.exit_code == 0, second.output
    assert "2 examples (1 executed now, 2 from the journal)" in text(second)
    assert len(log.read_text().splitlines()) == 4  # 3 executions, 1 failure, none repeated
    data = load(tmp_path / "real.npz")
    assert data.task == "roll-gc-real" and len(data) == 2
    assert data.meta["builder"] == "icpi.data.hindsight.build_hindsight"
    assert data.meta["settings"]["journal"] == journal.name
    np.testing.assert_allclose(data.delta, data.theta_star - data.theta)


def test_collect_with_a_manual_operator(tmp_path: Path) -> None:
    args = [
        "dataset",
        "collect",
        "--task",
        "roll-gc-real",
        "--executor",
        "manual",
        "--guides",
        "1",
        "--alternatives",
        "1",
        "--out",
        "hand.npz",
    ]
    stopped = invoke(*args, input="300 170\n")
    assert stopped.exit_code == 0 and "stopped: end of input" in text(stopped)
    assert "goal pixel none" in text(stopped)  # a guide's request has no goal
    done = invoke(*args, input="310 168\n")
    assert done.exit_code == 0, done.output
    assert "goal pixel (300.0, 170.0)" in text(done)
    data = load(tmp_path / "hand.npz")
    np.testing.assert_allclose(data.goal, [[300.0, 170.0]])
    np.testing.assert_allclose(data.error, [[10.0, -2.0]])


def test_dataset_build_uses_hindsight_for_roll_gc(tmp_path: Path) -> None:
    result = invoke(
        "dataset",
        "build",
        "--task",
        "roll-gc",
        "--instances",
        "1",
        "--samples-per-instance",
        "2",
        "--out",
        "roll.npz",
    )
    assert result.exit_code == 0, result.output
    assert "2 examples from 1 guides (hindsight)" in text(result)
    data = load(tmp_path / "roll.npz")
    assert data.task == "roll-gc" and data.meta["builder"].endswith("build_hindsight")
    # roll-gc keeps its guides to its goal region, as its shipped dataset does
    low, high = data.meta["settings"]["goal_region"]
    assert np.all(data.goal >= low) and np.all(data.goal <= high)
    assert data.meta["stats"]["guides_outside_goal_region"] >= 0
    refused = invoke("dataset", "build", "--task", "slide", "--builder", "other")
    assert refused.exit_code != 0 and "brute-force, hindsight" in text(refused)


def test_benchmark_runs_a_real_task_through_its_executor(tmp_path: Path) -> None:
    result = invoke(
        "benchmark",
        "--task",
        "roll-gc-real",
        "--executor",
        SIM,
        "--method",
        "random-shooting",
        "--instances",
        "1",
        "--iterations",
        "1",
        "--out",
        "b",
    )
    assert result.exit_code == 0, result.output
    assert len(records(tmp_path / "b")) == 2
    assert "roll-gc-real [px]" in result.output


def test_executor_options_are_checked(tmp_path: Path) -> None:
    missing = invoke("benchmark", "--task", "roll-gc-real", "--method", "random-shooting")
    assert missing.exit_code != 0 and "runs on a real system: give --executor" in text(missing)
    simulated = invoke(
        "improve", "--task", "roll-gc", "--method", "random-shooting", "--executor", "manual"
    )
    assert simulated.exit_code != 0 and "--executor is for real tasks" in text(simulated)
    unknown = invoke(
        "improve",
        "--task",
        "roll-gc-real",
        "--method",
        "random-shooting",
        "--executor",
        "no-such-robot-driver",
    )
    assert unknown.exit_code != 0 and "not found" in text(unknown)
    goal = invoke(
        "improve",
        "--task",
        "roll-gc-real",
        "--method",
        "random-shooting",
        "--executor",
        "manual",
        "--goal",
        "900,10",
    )
    assert goal.exit_code != 0 and "outside the 640x360 image" in text(goal)
    collect = invoke(
        "dataset", "collect", "--task", "slide-gc", "--executor", "manual", "--out", "x.npz"
    )
    assert collect.exit_code != 0 and "is simulated" in text(collect)
