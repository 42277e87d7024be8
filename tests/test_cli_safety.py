"""A robot is never driven twice: every signal at every point of an executor call, then resume.

`icpi improve` (a live episode) and `icpi dataset collect` (a hindsight collection) run a fake
robot that logs every execution (`safety_fakes.ROBOT`); icpi is stopped by SIGINT, SIGTERM,
SIGHUP or SIGKILL at one point of the second call (`safety_fakes.LAUNCHER`): after its intent
is journalled but before the executor starts, while the executor runs, after its answer came
back but before its outcome is journalled, and (a run) after its outcome is journalled but
before its record is written. Then the same command is run again at once, with
``--skip-unfinished``. Each case checks: the stop is one line (no traceback); the resume
finishes; no policy was executed twice; no two executions overlapped; every execution that
answered is recorded -- except after SIGKILL between the answer and its journalled outcome
(milliseconds in a real run, here widened by the pause), which no process can record: that
call is then unfinished, and the resume does not execute it again (docs/real-systems.md).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from safety_fakes import LAUNCHER, ROBOT, executed_twice, executions, overlapping

SIGNALS = ("SIGINT", "SIGTERM", "SIGHUP", "SIGKILL")
POINTS = {
    "improve": ("intent", "during", "answered", "journalled"),
    "collect": ("intent", "during", "answered"),
}
CASES = [(c, p, s) for c in POINTS for p in POINTS[c] for s in SIGNALS]
#: seconds the robot takes to execute, and to come to rest after SIGTERM
RUN_S, STOP_S = 0.3, 1.0


def command_args(command: str, executor: str) -> list[str]:
    if command == "improve":
        return [
            "improve",
            "--task",
            "roll-gc-real",
            "--executor",
            executor,
            "--goal",
            "300,170",
            "--method",
            "random-shooting",
            "--iterations",
            "1",
            "--out",
            "live",
        ]
    return ["dataset", "collect", "--task", "roll-gc-real", "--executor", executor, "--guides",
            "1", "--alternatives", "1", "--out", "real.npz"]  # fmt: skip


def recorded_thetas(tmp_path: Path, command: str) -> list[tuple[float, ...]]:
    """The executed policies the run's files hold."""
    if command == "improve":
        lines = (tmp_path / "live" / "results.jsonl").read_text().splitlines()
        return [tuple(r["theta"]) for r in map(json.loads, lines) if not r["failed"]]
    lines = (tmp_path / "real.npz.journal.jsonl").read_text().splitlines()
    return [tuple(e["theta"]) for e in map(json.loads, lines) if e["kind"] in
            ("guide", "alternative", "guide-outside")]  # fmt: skip


def wait_for(condition, proc: subprocess.Popen, limit_s: float = 120.0) -> None:
    started = time.monotonic()
    while not condition():
        if proc.poll() is not None:
            out, err = proc.communicate()
            pytest.fail(f"icpi ended before the point: {out} {err}")
        assert time.monotonic() - started < limit_s
        time.sleep(0.01)


@pytest.mark.parametrize("command, point, sig", CASES)
def test_a_signal_at_any_point_of_a_call_then_a_resume_drives_no_policy_twice(
    tmp_path: Path, command: str, point: str, sig: str
) -> None:
    log, marker = tmp_path / "robot.log", tmp_path / "pause.marker"
    (tmp_path / "robot.py").write_text(ROBOT)
    (tmp_path / "launch.py").write_text(LAUNCHER)
    executor = f"{sys.executable} {tmp_path / 'robot.py'} {log} {RUN_S} {STOP_S}"
    args = [sys.executable, str(tmp_path / "launch.py"), *command_args(command, executor)]
    env = dict(os.environ, ICPI_PAUSE_CALL="2", ICPI_PAUSE_MARKER=str(marker),
               ICPI_PAUSE_S="1", PYTHONPATH=os.pathsep.join(sys.path))  # fmt: skip
    if point != "during":
        env["ICPI_PAUSE_AT"] = point
    first = subprocess.Popen(args, cwd=tmp_path, env=env, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)  # fmt: skip
    if point == "during":
        wait_for(lambda: len(executions(log)) == 2, first)
    else:
        wait_for(marker.exists, first)
    sent = time.monotonic()
    first.send_signal(getattr(signal, sig))
    out, err = first.communicate(timeout=120)
    stopped_s = time.monotonic() - sent
    # the same command again, at once
    env.pop("ICPI_PAUSE_AT", None)
    resume = subprocess.run([*args, "--skip-unfinished"], cwd=tmp_path, env=env,
                            capture_output=True, text=True, timeout=300)  # fmt: skip

    number = getattr(signal, sig)
    error_lines = [line for line in err.splitlines() if line.strip()]
    runs = executions(log)
    answered = [r.theta for r in runs if r.how == "answered"]
    recorded = recorded_thetas(tmp_path, command)
    lost = sum(1 for theta in answered if theta not in recorded)
    tracebacks = sum("Traceback" in text for text in (out, err, resume.stdout, resume.stderr))
    print(
        f"MATRIX {command} {point} {sig}: exit {first.returncode}, stopped after "
        f"{stopped_s:.2f} s, error lines {len(error_lines)}, tracebacks {tracebacks}, "
        f"executions {len(runs)}, executed twice {executed_twice(runs)}, overlapping "
        f"{overlapping(runs)}, answered but not recorded {lost}; stop message: "
        f"{error_lines[-1] if error_lines else '-'}"
    )
    assert resume.returncode == 0, resume.stdout + resume.stderr
    assert tracebacks == 0
    assert executed_twice(runs) == 0 and overlapping(runs) == 0
    if sig == "SIGKILL":
        assert first.returncode == -number
    else:
        assert first.returncode == 128 + number
        assert len(error_lines) == 1 and f"interrupted ({sig})" in error_lines[0]
    kill_between_answer_and_outcome = sig == "SIGKILL" and point == "answered"
    assert lost == (1 if kill_between_answer_and_outcome else 0)
    if point == "during" and sig != "SIGKILL":
        assert "was stopped: its process group was sent SIGTERM" in error_lines[0]
        assert "a rerun asks before executing that policy again" in error_lines[0]
    if point == "journalled" and sig != "SIGKILL":
        assert "the resume writes its record, executing nothing" in error_lines[0]
    if point == "answered" and sig != "SIGKILL":
        assert "the executor had answered" in error_lines[0] and "outcome is in" in error_lines[0]
    # the resumed command finished what it was asked
    if command == "improve":
        lines = (tmp_path / "live" / "results.jsonl").read_text().splitlines()
        assert [json.loads(line)["iteration"] for line in lines] == [0, 1]
    else:
        from icpi.data import load

        data = load(tmp_path / "real.npz")
        assert len(data) == 1 and np.all(np.isfinite(data.error))


@pytest.mark.parametrize("command", ["improve", "collect"])
def test_an_unfinished_call_is_refused_without_a_flag_and_reexecuted_when_told(
    tmp_path: Path, command: str
) -> None:
    log = tmp_path / "robot.log"
    (tmp_path / "robot.py").write_text(ROBOT)
    (tmp_path / "launch.py").write_text(LAUNCHER)
    executor = f"{sys.executable} {tmp_path / 'robot.py'} {log} {RUN_S} {STOP_S}"
    args = [sys.executable, str(tmp_path / "launch.py"), *command_args(command, executor)]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    first = subprocess.Popen(args, cwd=tmp_path, env=env, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)  # fmt: skip
    wait_for(lambda: len(executions(log)) == 2, first)
    first.send_signal(signal.SIGTERM)
    first.communicate(timeout=120)
    unfinished = executions(log)[1]
    # no terminal to ask and no flag: refused in one line, nothing executed
    refused = subprocess.run(args, cwd=tmp_path, env=env, capture_output=True, text=True,
                             stdin=subprocess.DEVNULL, timeout=300)  # fmt: skip
    assert refused.returncode == 1 and "Traceback" not in refused.stderr
    (line,) = [line for line in refused.stderr.splitlines() if line.strip()]
    assert line.startswith("error: ") and "the robot may have executed it" in line
    assert "--reexecute-unfinished" in line and "--skip-unfinished" in line
    assert len(executions(log)) == 2
    # told to: the same policy once more, after the first one had ended
    again = subprocess.run([*args, "--reexecute-unfinished"], cwd=tmp_path, env=env,
                           capture_output=True, text=True, timeout=300)  # fmt: skip
    assert again.returncode == 0, again.stdout + again.stderr
    runs = executions(log)
    assert [r.theta for r in runs].count(unfinished.theta) == 2 and overlapping(runs) == 0
