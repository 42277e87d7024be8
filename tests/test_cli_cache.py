"""`icpi cache info|clear` and the benchmark's model options (--cache, --constrain, ...)."""

from __future__ import annotations

import json
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

sys.path.insert(0, str(Path(__file__).parent / "llm"))
from fake_server import FakeServer  # noqa: E402

from icpi.cli import app  # noqa: E402
from icpi.llm.base import Completion, CompletionRequest, LanguageModel  # noqa: E402
from icpi.llm.cache import (  # noqa: E402
    CACHE_FILE,
    CachedModel,
    CacheError,
    ResponseCache,
    cache_info,
)

runner = CliRunner()


class Echo(LanguageModel):
    def __init__(self, name):
        self.name = name

    def generate(self, request: CompletionRequest) -> Completion:
        return Completion(request.prompt)


def invoke(*args):
    return runner.invoke(app, [str(a) for a in args], catch_exceptions=False)


def test_cache_info_and_clear(tmp_path):
    result = invoke("cache", "info", "--cache", tmp_path)
    assert result.exit_code == 0 and "no response cache at" in result.output
    assert not (tmp_path / CACHE_FILE).exists()
    with ResponseCache(tmp_path) as cache:
        for name, prompts in (("model-a", "123"), ("model-b", "4")):
            for prompt in prompts:
                CachedModel(Echo(name), cache).generate(CompletionRequest(prompt))
    result = invoke("cache", "info", "--cache", tmp_path)
    assert result.exit_code == 0
    assert "replies" in result.output and "4" in result.output
    assert "model model-a" in result.output and "model model-b" in result.output
    result = invoke("cache", "clear", "--cache", tmp_path, "--model", "model-a")
    assert "deleted 3 cached replies of model model-a" in result.output
    result = invoke("cache", "clear", "--cache", tmp_path)
    assert "deleted 1 cached reply from" in result.output


def test_cache_info_of_a_corrupt_cache_is_one_error_line_and_clear_repairs_it(tmp_path):
    (tmp_path / CACHE_FILE).write_bytes(b"garbage" * 500)
    result = invoke("cache", "info", "--cache", tmp_path)
    assert result.exit_code == 1 and "error:" in result.output
    assert "icpi cache clear" in result.output
    assert "Traceback" not in result.output
    assert invoke("cache", "clear", "--cache", tmp_path).exit_code == 0
    assert "no response cache" in invoke("cache", "info", "--cache", tmp_path).output


def records(folder):
    rows = [json.loads(line) for line in (folder / "results.jsonl").read_text().splitlines()]
    for row in rows:
        for key in ("propose_s", "rollout_s", "time"):
            row.pop(key)
        row["rollout_info"].pop("wall_time_s", None)
    return rows


def completions(server) -> int:
    """Completion requests the server has answered (GET /models probes are not model calls)."""
    return sum(1 for r in server.requests if r.get("method") != "GET")


@pytest.fixture
def server():
    s = FakeServer()
    yield s
    s.close()


def benchmark(server, out, *extra, prefix="openai-text"):
    return invoke(
        "benchmark", "-t", "slide", "-m", "icpi", "--instances", "1", "--first-instance", "7",
        "--iterations", "2", "--model", f"{prefix}:gemma@{server.url}", "--out", out, *extra,
    )  # fmt: skip


@pytest.mark.parametrize("prefix", ["openai-text", "openai"])
def test_an_identical_rerun_into_a_new_folder_asks_the_model_nothing(server, tmp_path, prefix):
    cache = tmp_path / "cache"
    first = benchmark(server, tmp_path / "a", "--cache", cache, prefix=prefix)
    assert first.exit_code == 0, first.output
    asked = completions(server)
    assert asked >= 2
    second = benchmark(server, tmp_path / "b", "--cache", cache, prefix=prefix)
    assert second.exit_code == 0, second.output
    assert completions(server) == asked  # 0 model calls
    a, b = records(tmp_path / "a"), records(tmp_path / "b")
    attempts_a = [att for r in a if r["proposal"] for att in r["proposal"]["attempts"]]
    attempts_b = [att for r in b if r["proposal"] for att in r["proposal"]["attempts"]]
    assert [x["cached"] for x in attempts_b] == [True] * len(attempts_b)
    assert not any(x["cached"] for x in attempts_a[:1])
    # what the proposals cost: the rerun made no query and spent no token
    usage_b = [r["proposal"]["usage"] for r in b if r["proposal"]]
    assert {u["queries"] for u in usage_b} == {0} and {u["prompt_tokens"] for u in usage_b} == {0}
    assert sum(r["proposal"]["usage"]["queries"] for r in a if r["proposal"]) == asked
    for rows in (a, b):  # the same records but for the cached flags and the costs
        for r in rows:
            (r["proposal"] or {}).pop("usage", None)
            for att in (r["proposal"] or {}).get("attempts", []):
                att.pop("cached")
    assert a == b  # the stored finish_reason, usage and fingerprint come back with the reply
    api = "chat" if prefix == "openai" else "completions"
    assert {r["api"] for r in b if r["method"] == "icpi"} == {api}
    config = json.loads((tmp_path / "b" / "config.json").read_text())
    assert config["constrain"] == "auto"


def test_no_cache_asks_again_and_a_changed_constrain_refuses_the_resume(server, tmp_path):
    assert benchmark(server, tmp_path / "a", "--no-cache", "--constrain", "off").exit_code == 0
    asked = completions(server)
    assert benchmark(server, tmp_path / "b", "--no-cache", "--constrain", "off").exit_code == 0
    assert completions(server) == 2 * asked
    assert json.loads((tmp_path / "a" / "config.json").read_text())["constrain"] == "off"
    result = invoke("benchmark", "--out", tmp_path / "a", "--constrain", "auto", "--no-cache")
    assert result.exit_code == 1 and "config differs in constrain" in result.output


@pytest.mark.parametrize(
    "args, message",
    [
        (("--constrain", "maybe"), "--constrain must be one of auto, on, off, got 'maybe'"),
        (("--no-cache", "--cache", "x"), "give --cache DIR or --no-cache, not both"),
        (("--request-timeout", "0"), "--request-timeout must be a positive number"),
        (("--request-retries", "-1"), "--request-retries must be an integer >= 0"),
    ],
)
def test_bad_model_options_are_one_error_line(server, tmp_path, args, message):
    result = benchmark(server, tmp_path / "a", *args)
    assert result.exit_code == 1 and message in result.output
    assert completions(server) == 0


def test_constrain_on_refuses_a_server_without_grammars_before_running(server, tmp_path):
    result = benchmark(server, tmp_path / "a", "--constrain", "on", "--request-retries", "0")
    assert result.exit_code == 1 and "constrain is on" in result.output
    assert not (tmp_path / "a" / "results.jsonl").exists()


# ------------------------------------------------------------------------- integrity

HOLD_WRITE_LOCK = """
import sqlite3, sys, time
db = sqlite3.connect(sys.argv[1], isolation_level=None)
db.execute("BEGIN IMMEDIATE")
db.execute("INSERT INTO replies (key, model, reply, created) VALUES ('k', 'm', 'r', 't')")
print("locked", flush=True)
time.sleep(float(sys.argv[2]))
db.execute("COMMIT")
"""


def filled_cache(directory):
    with ResponseCache(directory) as cache:
        for prompt in "123":
            CachedModel(Echo("model-a"), cache).generate(CompletionRequest(prompt))


def one_line(result) -> str:
    """The one error line of a failed command (no traceback)."""
    assert result.exit_code == 1 and "Traceback" not in result.output, result.output
    (line,) = [line for line in result.output.splitlines() if line.startswith("error:")]
    return line


def test_a_reply_changed_on_disk_is_dropped_and_asked_again(server, tmp_path):
    cache = tmp_path / "cache"
    assert benchmark(server, tmp_path / "a", "--cache", cache).exit_code == 0
    asked = completions(server)
    with sqlite3.connect(cache / CACHE_FILE) as db:
        (key,) = db.execute("SELECT key FROM replies LIMIT 1").fetchone()
        db.execute("UPDATE replies SET reply = '-0.999 -0.999 -0.999' WHERE key = ?", (key,))
    second = benchmark(server, tmp_path / "b", "--cache", cache)
    assert second.exit_code == 0, second.output
    said = " ".join(second.output.split())
    assert "does not match its checksum (changed on disk?); it was dropped" in said
    assert completions(server) == asked + 1  # the damaged reply alone was asked again
    a, b = records(tmp_path / "a"), records(tmp_path / "b")
    for rows in (a, b):
        for r in rows:
            (r["proposal"] or {}).pop("usage", None)  # queries asked vs served: differ
            for att in (r["proposal"] or {}).get("attempts", []):
                att.pop("cached")
    assert a == b  # the run is the one a sound cache gives
    assert "-0.999" not in (tmp_path / "b" / "results.jsonl").read_text()


def test_clear_never_deletes_a_cache_another_process_is_writing(tmp_path):
    filled_cache(tmp_path)
    holder = subprocess.Popen([sys.executable, "-c", HOLD_WRITE_LOCK, str(tmp_path / CACHE_FILE),
                               "12"], stdout=subprocess.PIPE, text=True)  # fmt: skip
    assert holder.stdout.readline().strip() == "locked"
    line = one_line(invoke("cache", "clear", "--cache", tmp_path))
    assert "another process holds its write lock: wait for it" in line
    assert "corrupt" not in line and (tmp_path / CACHE_FILE).exists()
    assert holder.wait(timeout=60) == 0
    with sqlite3.connect(tmp_path / CACHE_FILE) as db:  # its commit went into the live file
        assert db.execute("SELECT COUNT(*) FROM replies").fetchone() == (4,)


def test_clear_on_an_immutable_file_is_one_line_and_deletes_nothing(tmp_path):
    filled_cache(tmp_path)
    path = tmp_path / CACHE_FILE
    if subprocess.run(["chattr", "+i", str(path)], capture_output=True).returncode != 0:
        pytest.skip("chattr +i is not available here")
    try:
        line = one_line(invoke("cache", "clear", "--cache", tmp_path))
        assert "cannot be written (no permission, or a read-only or immutable file)" in line
        assert "corrupt" not in line
    finally:
        subprocess.run(["chattr", "-i", str(path)], check=True)
    assert cache_info(tmp_path).entries == 3


def test_a_corrupt_cache_in_use_by_another_process_is_not_deleted(tmp_path):
    path = tmp_path / CACHE_FILE
    path.write_bytes(b"not a database" * 300)
    holder = subprocess.Popen(
        [sys.executable, "-c", "import fcntl, os, sys, time; fd = os.open(sys.argv[1], "
         "os.O_RDWR); fcntl.lockf(fd, fcntl.LOCK_SH); print('held', flush=True); "
         "time.sleep(30)", str(path)],
        stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        assert holder.stdout.readline().strip() == "held"
        line = one_line(invoke("cache", "clear", "--cache", tmp_path))
        assert "is damaged, but another process is using" in line and path.exists()
    finally:
        holder.kill()
        holder.wait()
    assert invoke("cache", "clear", "--cache", tmp_path).exit_code == 0
    assert not path.exists()


def test_config_records_the_cache_and_a_cache_error_resume_names_it(server, tmp_path, monkeypatch):
    cache = tmp_path / "cache"

    def full(self, *args, **kwargs):
        raise CacheError(f"the response cache {self.path} failed while writing it (database "
                         "or disk is full): no space left on its device", "full")  # fmt: skip

    monkeypatch.setattr(ResponseCache, "put", full)
    line = one_line(benchmark(server, tmp_path / "a", "--cache", cache))
    assert f"once fixed, resume with: icpi benchmark --out {tmp_path / 'a'} --cache {cache}" in line
    config = json.loads((tmp_path / "a" / "config.json").read_text())
    assert config["cache"] == str(cache)
    monkeypatch.undo()
    assert benchmark(server, tmp_path / "b", "--no-cache").exit_code == 0
    assert json.loads((tmp_path / "b" / "config.json").read_text())["cache"] is None
