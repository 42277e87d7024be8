"""One writer per run folder: the lock, its message, its release by the kernel, and `icpi
repair` for a folder that two writers filled before there was a lock."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

from icpi.cli import app
from icpi.experiments.locks import RUN_LOCK, FolderLock, LockedError, journal_lock, run_lock
from icpi.experiments.repair import repair_run

runner = CliRunner()


def invoke(*args: str):
    return runner.invoke(app, [str(a) for a in args])


def text(result) -> str:
    return " ".join(result.output.split())


def benchmark(out: Path, *extra: str):
    return invoke("benchmark", "--task", "slide", "--method", "random-shooting,knn-5",
                  "--instances", "2", "--iterations", "3", "--out", out, *extra)  # fmt: skip


def lines(folder: Path) -> list[dict]:
    return [json.loads(line) for line in (folder / "results.jsonl").read_text().splitlines()]


def test_a_second_writer_gets_one_line_naming_the_holder(tmp_path):
    folder = tmp_path / "run"
    with run_lock(folder):
        result = benchmark(folder)
        assert result.exit_code == 1
        message = text(result)
        assert f"run folder {folder} is in use by icpi pid {os.getpid()} on host " in message
        assert socket.gethostname() in message and "Traceback" not in result.output
        assert not (folder / "results.jsonl").exists()  # nothing was written
        # readers take no lock
    assert benchmark(folder).exit_code == 0
    with run_lock(folder):
        report = invoke("report", folder)
        assert report.exit_code == 0, report.output
        assert invoke("benchmark", "--out", folder, "--dry-run").exit_code == 0


def test_two_benchmarks_at_once_leave_each_record_once(tmp_path):
    folder = tmp_path / "run"
    command = [
        sys.executable,
        "-m",
        "icpi.cli",
        "benchmark",
        "--task",
        "slide",
        "--method",
        "random-shooting",
        "--instances",
        "6",
        "--iterations",
        "10",
        "--out",
        str(folder),
    ]
    first = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lock = folder / RUN_LOCK
    while not (lock.exists() and lock.read_text().strip()):
        assert first.poll() is None, first.communicate()
        time.sleep(0.05)
    second = subprocess.run(command, capture_output=True, text=True)
    out, err = first.communicate(timeout=600)
    assert first.returncode == 0, out + err
    assert second.returncode == 1
    message = " ".join(second.stderr.split())
    assert f"is in use by icpi pid {first.pid} on host" in message
    assert "Traceback" not in second.stderr + second.stdout
    keys = [(r["instance"], r["iteration"]) for r in lines(folder)]
    assert len(keys) == len(set(keys)) == 6 * 11


HOLDER = textwrap.dedent(
    """
    import os, subprocess, sys, time
    from icpi.experiments.locks import run_lock
    lock = run_lock(sys.argv[1]).acquire()
    # a child that keeps the lock's descriptor, as an executor's guard does
    sleep = "import sys, time; time.sleep(float(sys.argv[1]))"
    subprocess.Popen([sys.executable, "-c", sleep, sys.argv[2]], pass_fds=(lock.fd,))
    print("locked", flush=True)
    time.sleep(60)
    """
)


def test_the_kernel_releases_the_lock_and_an_inheriting_child_holds_it(tmp_path):
    folder = tmp_path / "run"
    holder = subprocess.Popen([sys.executable, "-c", HOLDER, str(folder), "3"],
                              stdout=subprocess.PIPE, text=True)  # fmt: skip
    assert holder.stdout.readline().strip() == "locked"
    with pytest.raises(LockedError, match=f"in use by icpi pid {holder.pid} on host"):
        run_lock(folder).acquire()
    holder.send_signal(signal.SIGKILL)
    holder.wait()
    said: list[str] = []
    started = time.monotonic()
    lock = run_lock(folder).acquire(notify=said.append)  # waits for the child to end
    waited = time.monotonic() - started
    lock.release()
    print(f"waited {waited:.2f} s for the dead holder's child")
    assert said and f"its last holder, icpi pid {holder.pid}, is gone; waiting" in said[0]
    # with nobody left the lock is free at once
    run_lock(folder).acquire().release()


def test_a_collection_journal_has_one_writer(tmp_path):
    journal = tmp_path / "real.npz.journal.jsonl"
    with journal_lock(journal):
        result = invoke(
            "dataset",
            "collect",
            "--task",
            "roll-gc-real",
            "--executor",
            "manual",
            "--out",
            tmp_path / "real.npz",
            "--guides",
            "1",
            "--alternatives",
            "1",
        )
        assert result.exit_code == 1
        assert f"journal {journal} is in use by icpi pid {os.getpid()}" in text(result)
    assert not journal.exists()


def test_the_lock_file_names_no_holder_when_it_was_never_written(tmp_path):
    lock = FolderLock(tmp_path / "x.lock", "thing")
    assert lock.holder() == {}


# --------------------------------------------------------------------------- repair


def two_writers(tmp_path: Path) -> Path:
    """A folder whose results.jsonl two runs filled at once (before there was a lock)."""
    a, b = tmp_path / "a", tmp_path / "b"
    assert benchmark(a).exit_code == 0 and benchmark(b).exit_code == 0
    one, two = (f.joinpath("results.jsonl").read_text().splitlines() for f in (a, b))
    mixed = [line for pair in zip(one, two, strict=True) for line in pair]
    (a / "results.jsonl").write_text("\n".join(mixed[:-3]) + "\n")
    return a


def test_a_folder_with_duplicate_keys_is_refused_naming_repair_and_k(tmp_path):
    folder = two_writers(tmp_path)
    resumed = benchmark(folder)
    assert resumed.exit_code == 1
    message = text(resumed)
    assert "duplicated records; expected 0..3 at most (K = 3), each once and in order" in message
    assert f"`icpi repair {folder}` keeps the first record of each iteration" in message
    report = invoke("report", folder)
    assert report.exit_code == 1 and "icpi repair" in text(report)


def test_repair_keeps_the_first_record_of_each_key_and_the_folder_resumes(tmp_path):
    folder = two_writers(tmp_path)
    before = (folder / "results.jsonl").read_text().splitlines()
    result = invoke("repair", folder)
    assert result.exit_code == 0, result.output
    out = text(result)
    print(out)
    assert f"read {len(before)} records, kept" in out and "moved" in out
    moved = sorted(folder.glob("results.moved-*.jsonl"))
    assert len(moved) == 1 and str(moved[0]) in out
    after = (folder / "results.jsonl").read_text().splitlines()
    aside = moved[0].read_text().splitlines()
    assert sorted(after + aside) == sorted(before)  # nothing deleted, bytes kept
    firsts = {}
    for line in before:
        record = json.loads(line)
        firsts.setdefault((record["method"], record["instance"], record["iteration"]), line)
    assert sorted(after) == sorted(firsts.values())
    resumed = benchmark(folder)
    assert resumed.exit_code == 0, resumed.output
    keys = [(r["method"], r["instance"], r["iteration"]) for r in lines(folder)]
    assert len(keys) == len(set(keys)) == 2 * 2 * 4
    again = invoke("repair", folder)
    assert again.exit_code == 0 and "nothing to repair" in text(again)


def test_repair_moves_records_after_a_gap(tmp_path):
    folder = tmp_path / "run"
    assert benchmark(folder).exit_code == 0
    rows = (folder / "results.jsonl").read_text().splitlines()
    gone = next(i for i, line in enumerate(rows) if json.loads(line)["iteration"] == 1)
    (folder / "results.jsonl").write_text("\n".join(rows[:gone] + rows[gone + 1 :]) + "\n")
    repaired = repair_run(folder)
    assert repaired.duplicates == 0 and repaired.after_gap == 2  # iterations 2 and 3
    assert benchmark(folder).exit_code == 0
