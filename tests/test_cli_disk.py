"""A full disk, a read-only folder, no permission: one line naming the path and what was kept,
no temporary file left behind, and a resume after freeing space that is exact.

On a small tmpfs when this machine lets the tests mount one (root: ``mount -t tmpfs -o
size=2m``; a read-only remount for EROFS), and always with injected errors (EACCES cannot be
provoked with chmod as root, and CI may not mount)."""

from __future__ import annotations

import errno
import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from icpi.cli import app
from icpi.data import load, shipped_path

runner = CliRunner()
TIMING = ("propose_s", "rollout_s", "time")


def invoke(*args: object, input: str | None = None):
    return runner.invoke(app, [str(a) for a in args], input=input)


def one_error_line(result) -> str:
    """The command failed with exactly one error line and no traceback; that line."""
    assert result.exit_code == 1, result.output
    assert "Traceback" not in result.output
    lines = [line for line in result.output.splitlines() if line.strip()]
    errors = [line for line in lines if line.startswith("error:")]
    assert len(errors) == 1, result.output
    return errors[0]


def benchmark(out: Path):
    return invoke("benchmark", "--task", "slide", "--method", "random-shooting,knn-5",
                  "--instances", "3", "--iterations", "6", "--out", out)  # fmt: skip


def records(folder: Path) -> list[dict]:
    rows = [json.loads(line) for line in (folder / "results.jsonl").read_text().splitlines()]
    for row in rows:
        for key in TIMING:
            row.pop(key)
        (row["rollout_info"] or {}).pop("wall_time_s", None)
    return rows


def leftovers(folder: Path) -> list[Path]:
    return [p for p in folder.rglob("*") if p.name.endswith(".tmp")]


@pytest.fixture
def disk(tmp_path):
    """A 2 MB tmpfs (skipped where it cannot be mounted: the injected tests cover it)."""
    mount = tmp_path / "disk"
    mount.mkdir()
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(mount)],
                          capture_output=True, text=True)  # fmt: skip
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.strip()}")
    yield mount
    subprocess.run(["umount", "-l", str(mount)], check=False)


def fill(disk: Path, leave: int) -> Path:
    """Fill `disk` but `leave` bytes; returns the filler (delete it to free the space)."""
    filler = disk / "filler"
    stat = os.statvfs(disk)
    free = stat.f_bavail * stat.f_frsize
    with open(filler, "wb") as fh:
        fh.write(b"\0" * max(free - leave, 0))
    return filler


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> list[dict]:
    """The records of the same benchmark on a disk with room."""
    folder = tmp_path_factory.mktemp("reference") / "run"
    assert benchmark(folder).exit_code == 0
    return records(folder)


def test_a_full_disk_while_recording_is_one_line_and_the_resume_is_exact(disk, reference):
    filler = fill(disk, leave=24 * 1024)
    run = disk / "run"
    line = one_error_line(benchmark(run))
    print(line)
    assert f"cannot write {run / 'results.jsonl'}: no space left on the device (ENOSPC)" in line
    assert "record(s) before it are kept" in line
    assert f"once fixed, resume with: icpi benchmark --out {run}" in line
    assert not leftovers(disk)
    kept = (run / "results.jsonl").read_bytes()
    assert kept.endswith(b"\n") and kept  # whole records only
    partial = records(run)
    assert partial == reference[: len(partial)] and 0 < len(partial) < len(reference)
    filler.unlink()
    resumed = benchmark(run)
    assert resumed.exit_code == 0, resumed.output
    assert records(run) == reference


def test_a_full_disk_before_anything_is_written(disk):
    fill(disk, leave=0)
    line = one_error_line(benchmark(disk / "run"))
    print(line)
    assert "no space left on the device (ENOSPC)" in line
    assert "nothing" in line and not leftovers(disk)


def test_a_full_disk_while_writing_the_report_keeps_the_records(disk):
    run = disk / "run"
    assert benchmark(run).exit_code == 0
    before = (run / "results.jsonl").read_bytes()
    for png in run.glob("*.png"):
        png.unlink()
    fill(disk, leave=4096)
    line = one_error_line(invoke("report", run))
    print(line)
    assert f"cannot write {run}" in line and "no space left on the device (ENOSPC)" in line
    assert "the run's records are unchanged" in line
    assert (run / "results.jsonl").read_bytes() == before and not leftovers(disk)


def test_a_full_disk_when_a_collected_dataset_is_saved(disk, tmp_path):
    journal = tmp_path / "real.journal.jsonl"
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
        "--journal",
        journal,
        "--out",
        disk / "real.npz",
    ]
    filler = fill(disk, leave=0)
    line = one_error_line(invoke(*args, input="300 170\n310 168\n"))
    print(line)
    assert f"cannot write {disk / 'real.npz'}: no space left on the device (ENOSPC)" in line
    assert f"every execution so far is in {journal}" in line and not leftovers(disk)
    filler.unlink()
    done = invoke(*args)  # everything comes from the journal: nobody is asked again
    assert done.exit_code == 0, done.output
    assert "0 executed now, 2 from the journal" in " ".join(done.output.split())
    np.testing.assert_allclose(load(disk / "real.npz").error, [[10.0, -2.0]])


def test_a_full_disk_when_a_figure_is_rendered(disk):
    fill(disk, leave=0)
    out = disk / "push.png"
    line = one_error_line(invoke("render", "--task", "slide", "--theta", "0.0,0.3,0.6",
                                 "--out", out, "--width", "64", "--height", "48",
                                 "--frames", "1"))  # fmt: skip
    print(line)
    assert f"cannot write {out}: no space left on the device (ENOSPC)" in line
    assert not out.exists() and not list(disk.glob(".push*"))


def test_a_read_only_folder(disk, tmp_path):
    run = disk / "run"
    assert benchmark(run).exit_code == 0
    subprocess.run(["mount", "-o", "remount,ro", str(disk)], check=True)
    fresh = one_error_line(benchmark(disk / "new"))
    print(fresh)
    assert f"cannot write {disk / 'new'}" in fresh
    assert "the file system is read-only (EROFS); nothing was written" in fresh
    resumed = one_error_line(benchmark(run))
    assert "read-only (EROFS)" in resumed and str(run) in resumed
    report = one_error_line(invoke("report", run))
    assert "read-only (EROFS)" in report and "the run's records are unchanged" in report
    elsewhere = invoke("report", run, "--out", tmp_path / "report")  # reading needs no write
    assert elsewhere.exit_code == 0, elsewhere.output


# ------------------------------------------------------------------ injected errors


def test_no_permission_to_the_results_file(tmp_path, monkeypatch):
    real_open = os.open

    def refusing(path, *args, **kwargs):
        if str(path).endswith("results.jsonl"):
            raise PermissionError(errno.EACCES, "Permission denied", str(path))
        return real_open(path, *args, **kwargs)

    monkeypatch.setattr(os, "open", refusing)
    line = one_error_line(benchmark(tmp_path / "run"))
    assert f"cannot write {tmp_path / 'run' / 'results.jsonl'}: permission denied (EACCES)" in line


def test_an_injected_full_disk_mid_run_and_the_exact_resume(tmp_path, monkeypatch, reference):
    from icpi.experiments import store

    real_write, calls = os.write, {"n": 0}

    def filling(fd, data):
        calls["n"] += 1
        if calls["n"] == 10:
            real_write(fd, bytes(data)[:100])  # part of the line reaches the disk
            raise OSError(errno.ENOSPC, "No space left on device")
        return real_write(fd, data)

    monkeypatch.setattr(store.os, "write", filling)
    run = tmp_path / "run"
    line = one_error_line(benchmark(run))
    assert "no space left on the device (ENOSPC); the 9 record(s) before it are kept" in line
    monkeypatch.undo()
    assert records(run) == reference[:9]  # the partial line was cut back off
    assert benchmark(run).exit_code == 0 and records(run) == reference


def test_a_shipped_dataset_saved_where_it_cannot_be(tmp_path, monkeypatch):
    from icpi.errors import StorageError

    data = load(shipped_path("slide"))

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(np, "savez_compressed", full)
    with pytest.raises(StorageError, match="no space left on the device.*is unchanged"):
        data.save(tmp_path / "copy.npz")
    assert list(tmp_path.iterdir()) == []


def test_a_full_disk_under_the_response_cache(disk):
    from icpi.llm.base import Completion, CompletionRequest, LanguageModel
    from icpi.llm.cache import CachedModel, CacheError, ResponseCache

    class Long(LanguageModel):
        name = "long"

        def generate(self, request):
            return Completion("0.1 0.2 0.3" + " " * 3000)

    cache = ResponseCache(disk / "cache")
    fill(disk, leave=0)
    model = CachedModel(Long(), cache)
    with pytest.raises(CacheError) as caught:
        for prompt in range(1000):
            model.generate(CompletionRequest(str(prompt)))
    message = str(caught.value)
    print(message)
    assert caught.value.kind == "full" and "\n" not in message
    assert "no space left on its device: free space" in message and "cache clear" not in message
    with pytest.raises(CacheError, match="no space left on its device"):
        ResponseCache(disk / "other")


def test_render_into_a_folder_that_is_a_file_says_so(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "afile").write_text("not a folder")
    args = ["render", "--task", "slide", "--theta", "0.0,0.3,0.6", "--frames", "1"]
    line = one_error_line(invoke(*args, "--out", "afile/z.png"))
    assert line == "error: cannot write 'afile/z.png': 'afile' is a file, not a folder"
    deeper = one_error_line(invoke(*args, "--out", "afile/sub/z.png"))
    assert "'afile' is a file, not a folder" in deeper
    missing = one_error_line(invoke(*args, "--out", "nowhere/z.png"))
    assert missing == "error: cannot write 'nowhere/z.png': folder 'nowhere' does not exist"
