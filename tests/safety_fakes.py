"""Fakes for the real-system safety tests: a robot that logs every call, and a launcher that
runs the `icpi` command with a pause at a chosen point of a chosen executor call.

The robot (`ROBOT`, run as ``python robot.py LOG RUN_S STOP_S``) appends one JSON line per
event to LOG: ``start`` (pid, theta, time) when it begins to execute, ``end`` when it has
(then prints its answer: the ball's final pixel, a function of theta), and on SIGTERM
``stopping`` then, STOP_S seconds later (bringing the arm to rest), ``end`` with how.

The launcher (`LAUNCHER`, run as ``python launch.py ARGS...`` with the environment below)
runs ``icpi ARGS...`` in-process after patching, for the test only:

* ``ICPI_PAUSE_AT=intent``: after the N-th call's intent is journalled, before the executor
  starts; ``answered``: after the N-th call's answer is parsed, before its outcome is
  journalled; ``journalled``: before the N-th record is written to results.jsonl (its
  outcome is journalled);
* ``ICPI_PAUSE_CALL=N``; ``ICPI_PAUSE_MARKER=PATH`` is created when the pause begins, which
  lasts ``ICPI_PAUSE_S`` seconds;
* the report at the end of a run is skipped (it is not what these tests look at).
"""

from __future__ import annotations

import json
import textwrap
from dataclasses import dataclass
from pathlib import Path

ROBOT = textwrap.dedent(
    """
    import json, os, signal, sys, time
    log, run_s, stop_s = sys.argv[1], float(sys.argv[2]), float(sys.argv[3])
    request = json.loads(sys.stdin.read())
    theta = request["theta"]

    def event(kind, **extra):
        with open(log, "a") as fh:
            fh.write(json.dumps({"event": kind, "pid": os.getpid(), "theta": theta,
                                 "t": time.time(), **extra}) + "\\n")
            fh.flush()
            os.fsync(fh.fileno())

    def stop(signum, frame):
        event("stopping", signal=signum)
        time.sleep(stop_s)  # bringing the arm to rest
        event("end", how="stopped")
        sys.exit(128 + signum)

    signal.signal(signal.SIGTERM, stop)
    event("start")
    time.sleep(run_s)
    event("end", how="answered")
    print(json.dumps({"states": [[100.0 + 800.0 * theta[1], 180.0 + 200.0 * theta[0]]]}))
    """
)

LAUNCHER = textwrap.dedent(
    """
    import os, pathlib, sys, time

    point = os.environ.get("ICPI_PAUSE_AT")
    target = int(os.environ.get("ICPI_PAUSE_CALL", "0"))
    marker = pathlib.Path(os.environ.get("ICPI_PAUSE_MARKER", "pause.marker"))
    pause_s = float(os.environ.get("ICPI_PAUSE_S", "2"))
    seen = {"n": 0}

    def pause():
        seen["n"] += 1
        if seen["n"] == target:
            marker.write_text(str(os.getpid()))
            time.sleep(pause_s)

    import icpi.cli
    import icpi.cli.console
    import icpi.cli.runs
    from icpi.data import hindsight
    from icpi.experiments import executions, store
    from icpi.tasks.real import executor

    def after(cls, name):
        original = getattr(cls, name)
        def patched(*args, **kwargs):
            result = original(*args, **kwargs)
            pause()
            return result
        setattr(cls, name, patched)

    def before(cls, name):
        original = getattr(cls, name)
        def patched(*args, **kwargs):
            pause()
            return original(*args, **kwargs)
        setattr(cls, name, patched)

    if point == "intent":
        after(executions.ExecutionJournal, "intent")
        after(hindsight.Journal, "intent")
    elif point == "answered":
        after(executor.CommandExecutor, "answer")
    elif point == "journalled":
        before(store.ResultWriter, "write")
    icpi.cli.runs.print_results = lambda folder: icpi.cli.console.say(f"results: {folder}")
    sys.argv = ["icpi", *sys.argv[1:]]
    icpi.cli.entry_point()
    """
)


@dataclass
class Execution:
    """One execution of the fake robot, from its log."""

    pid: int
    theta: tuple[float, ...]
    start: float
    end: float | None
    how: str | None


def executions(log: Path) -> list[Execution]:
    """The robot's executions, in the order they started."""
    if not log.exists():
        return []
    runs: dict[int, Execution] = {}
    for line in log.read_text().splitlines():
        event = json.loads(line)
        pid = event["pid"]
        if event["event"] == "start":
            runs[pid] = Execution(pid, tuple(event["theta"]), event["t"], None, None)
        elif event["event"] == "end":
            runs[pid].end, runs[pid].how = event["t"], event["how"]
    return sorted(runs.values(), key=lambda e: e.start)


def executed_twice(runs: list[Execution]) -> int:
    """How many policies were started more than once."""
    thetas = [r.theta for r in runs]
    return sum(1 for theta in set(thetas) if thetas.count(theta) > 1)


def overlapping(runs: list[Execution]) -> int:
    """Pairs of executions that ran at the same time (one without an end never ended)."""
    count = 0
    for i, a in enumerate(runs):
        for b in runs[i + 1 :]:
            if a.end is None or b.start < a.end:
                count += 1
    return count
