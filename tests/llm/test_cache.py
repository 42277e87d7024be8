"""The persistent response cache: keys, hits, what is never stored, several processes."""

from __future__ import annotations

import json
import sqlite3
import subprocess
import sys
import textwrap
from dataclasses import replace

import pytest
from fake_server import FakeServer

from icpi.llm import make_model
from icpi.llm.base import Completion, CompletionRequest, LanguageModel, LLMError
from icpi.llm.cache import (
    CACHE_FILE,
    CachedModel,
    CacheError,
    CacheWarning,
    ResponseCache,
    cache_info,
    clear_cache,
    default_cache_dir,
    reply_checksum,
    request_key,
)
from icpi.llm.openai_compat import OpenAICompatible


class CountingModel(LanguageModel):
    """Answers 'reply N to <prompt>' and counts its calls; fails while `failures` > 0."""

    accepts_grammar = True

    def __init__(self, name: str = "counting") -> None:
        self.name = name
        self.calls = 0
        self.failures = 0

    def generate(self, request: CompletionRequest) -> Completion:
        if self.failures:
            self.failures -= 1
            raise LLMError("endpoint down")
        self.calls += 1
        return Completion(text=f"reply {self.calls} to {request.prompt}", timings={"prompt_n": 3})


REQUEST = CompletionRequest("INPUTS;", ("\n",), 48, 0.0, 7)
IDENTITY = {"backend": "x", "name": "m"}


def test_the_key_changes_with_everything_that_determines_a_reply():
    base = request_key(IDENTITY, REQUEST)
    variants = [
        replace(REQUEST, prompt="INPUTS; "),
        replace(REQUEST, stop=("\n", ";")),
        replace(REQUEST, max_tokens=49),
        replace(REQUEST, temperature=0.7),
        replace(REQUEST, grammar='root ::= "1"'),
    ]
    keys = {request_key(IDENTITY, v) for v in variants}
    keys |= {request_key({"backend": "x", "name": "m/threads=1"}, REQUEST)}
    keys |= {request_key({**IDENTITY, "decoding": {"top_k": 40}}, REQUEST)}
    assert base not in keys and len(keys) == 7


def test_greedy_replies_share_a_key_across_seeds_and_sampled_ones_do_not():
    assert request_key(IDENTITY, REQUEST) == request_key(IDENTITY, replace(REQUEST, seed=123))
    hot = replace(REQUEST, temperature=0.7)
    assert request_key(IDENTITY, hot) != request_key(IDENTITY, replace(hot, seed=123))


def test_a_second_ask_is_served_from_disk_and_survives_a_new_process_object(tmp_path):
    inner = CountingModel()
    model = CachedModel(inner, ResponseCache(tmp_path))
    first = model.generate(REQUEST)
    assert first == Completion("reply 1 to INPUTS;", cached=False, timings={"prompt_n": 3})
    served = model.generate(replace(REQUEST, seed=99))
    assert (served.text, served.cached, served.timings) == ("reply 1 to INPUTS;", True, None)
    again = CachedModel(CountingModel(), ResponseCache(tmp_path)).generate(REQUEST)
    assert (again.text, again.cached) == ("reply 1 to INPUTS;", True)
    assert inner.calls == 1
    assert model.name == "counting" and model.accepts_grammar
    assert model.complete("INPUTS;") == "reply 1 to INPUTS;"  # complete goes through generate


def test_errors_are_never_cached(tmp_path):
    inner = CountingModel()
    inner.failures = 1
    model = CachedModel(inner, ResponseCache(tmp_path))
    with pytest.raises(LLMError, match="endpoint down"):
        model.generate(REQUEST)
    assert cache_info(tmp_path).entries == 0
    assert model.generate(REQUEST).cached is False and inner.calls == 1


def test_the_cache_never_stores_an_api_key_a_header_or_url_credentials(tmp_path):
    server = FakeServer()
    try:
        url = server.url.replace("http://", "http://alice:pw-SECRET-1@") + "?token=SECRET-2"
        backend = OpenAICompatible("gemma", url, api_key="sk-SECRET-3", timeout=5, retries=0)
        model = CachedModel(backend, ResponseCache(tmp_path))
        assert model.generate(REQUEST).text == server.text
        assert model.generate(REQUEST).cached
    finally:
        server.close()
    assert server.requests[0]["auth"]  # credentials were sent ...
    assert len(server.requests) == 1
    stored = b"".join(p.read_bytes() for p in tmp_path.iterdir() if p.is_file())
    for secret in (b"SECRET", b"alice", b"Bearer", b"Authorization", b"token="):
        assert secret not in stored  # ... and never stored
    assert "SECRET" not in backend.name and "alice" not in backend.name
    (model_name,) = cache_info(tmp_path).by_model
    assert model_name == f"openai-text:gemma@{server.url}"


def test_info_counts_by_model_and_clear_empties(tmp_path):
    with ResponseCache(tmp_path) as cache:
        a, b = CachedModel(CountingModel("a"), cache), CachedModel(CountingModel("b"), cache)
        for prompt in ("1", "2", "3"):
            a.generate(replace(REQUEST, prompt=prompt))
        b.generate(REQUEST)
    info = cache_info(tmp_path)
    assert info.exists and info.entries == 4 and info.by_model == {"a": 3, "b": 1}
    assert info.size_bytes > 0 and info.oldest <= info.newest
    assert clear_cache(tmp_path, model="a") == 3 and cache_info(tmp_path).by_model == {"b": 1}
    assert clear_cache(tmp_path) == 1 and cache_info(tmp_path).entries == 0


def test_info_of_a_missing_cache_creates_nothing(tmp_path):
    info = cache_info(tmp_path / "none")
    assert not info.exists and info.entries == 0 and not (tmp_path / "none").exists()


def test_a_corrupt_cache_file_is_a_clear_error_and_clear_removes_it(tmp_path):
    (tmp_path / CACHE_FILE).write_bytes(b"this is not a database" * 100)
    with pytest.raises(CacheError, match=f"{CACHE_FILE}.*icpi cache clear"):
        ResponseCache(tmp_path)
    clear_cache(tmp_path)
    assert not (tmp_path / CACHE_FILE).exists()
    assert CachedModel(CountingModel(), ResponseCache(tmp_path)).generate(REQUEST).text


def test_a_cache_of_another_format_is_refused(tmp_path):
    ResponseCache(tmp_path).close()
    with sqlite3.connect(tmp_path / CACHE_FILE) as db:
        db.execute("UPDATE meta SET value = '999' WHERE name = 'format'")
    with pytest.raises(CacheError, match="format 999"):
        ResponseCache(tmp_path)


def test_the_default_directory_follows_the_environment(tmp_path, monkeypatch):
    monkeypatch.setenv("ICPI_CACHE_DIR", str(tmp_path / "c"))
    assert default_cache_dir() == tmp_path / "c"
    monkeypatch.delenv("ICPI_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    if sys.platform.startswith("linux"):
        assert default_cache_dir() == tmp_path / "xdg" / "icpi"


def test_make_model_wraps_a_backend_in_the_cache_only_when_asked(tmp_path):
    server = FakeServer()
    try:
        spec = f"openai-text:gemma@{server.url}"
        assert isinstance(make_model(spec), OpenAICompatible)
        cached = make_model(spec, cache=tmp_path)
        assert isinstance(cached, CachedModel) and cached.cache.directory == tmp_path
        assert cached.name == f"openai-text:gemma@{server.url}"
    finally:
        server.close()


WRITER = textwrap.dedent(
    """
    import json, sys
    from icpi.llm.base import Completion, CompletionRequest, LanguageModel
    from icpi.llm.cache import CachedModel, ResponseCache

    class Model(LanguageModel):
        name = "shared"
        def generate(self, request):
            return Completion(text=f"{sys.argv[2]}:{request.prompt}")

    model = CachedModel(Model(), ResponseCache(sys.argv[1]))
    print("ready", flush=True)
    sys.stdin.readline()  # start together
    texts = {str(i): model.generate(CompletionRequest(str(i))).text for i in range(300)}
    print(json.dumps(texts), flush=True)
    """
)


def test_several_processes_writing_at_once_agree_on_every_reply(tmp_path):
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", WRITER, str(tmp_path), f"p{n}"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for n in range(4)
    ]
    for proc in procs:
        if proc.stdout.readline().strip() != "ready":
            proc.kill()
            pytest.fail(f"a writer did not start: {proc.communicate()[1]}")
    for proc in procs:
        proc.stdin.write("go\n")
        proc.stdin.flush()
    results = []
    for proc in procs:
        out, err = proc.communicate(timeout=300)
        assert proc.returncode == 0, err
        results.append(json.loads(out.strip().splitlines()[-1]))
    with ResponseCache(tmp_path) as cache:
        assert cache.info().entries == 300
    for i in map(str, range(300)):
        answers = {r[i] for r in results}
        assert len(answers) == 1  # the first reply stored wins, and everybody returns it
        (answer,) = answers
        assert answer.endswith(f":{i}") and answer.split(":")[0] in {"p0", "p1", "p2", "p3"}


def test_a_runaway_reply_is_cut_to_the_maximum_before_it_is_stored(tmp_path):
    from icpi.llm.base import MAX_REPLY_CHARS

    class Runaway(LanguageModel):
        name = "runaway"

        def generate(self, request):
            return Completion(text="0.1 0.2 0.3" + " " * (3 * 1024 * 1024))

    model = CachedModel(Runaway(), ResponseCache(tmp_path))
    fresh = model.generate(REQUEST)
    assert len(fresh.text) == MAX_REPLY_CHARS and fresh.truncated_from == 3 * 1024 * 1024 + 11
    assert len(model.generate(REQUEST).text) == MAX_REPLY_CHARS
    assert cache_info(tmp_path).size_bytes < 1024 * 1024


def test_a_changed_reply_is_dropped_with_one_warning_line(tmp_path):
    inner = CountingModel()
    model = CachedModel(inner, ResponseCache(tmp_path))
    model.generate(REQUEST)
    with sqlite3.connect(tmp_path / CACHE_FILE) as db:
        db.execute("UPDATE replies SET reply = '-0.999'")
    with pytest.warns(CacheWarning, match="does not match its checksum") as caught:
        again = model.generate(REQUEST)
    assert again.text == "reply 2 to INPUTS;" and not again.cached and inner.calls == 2
    assert "\n" not in str(caught[0].message)
    assert model.generate(REQUEST).cached  # the fresh reply is stored again


def test_a_busy_cache_is_busy_not_corrupt(tmp_path):
    ResponseCache(tmp_path).close()
    holder = sqlite3.connect(tmp_path / CACHE_FILE, isolation_level=None)
    holder.execute("BEGIN IMMEDIATE")
    try:
        with pytest.raises(CacheError, match="another process holds its write lock") as caught:
            ResponseCache(tmp_path, busy_timeout_s=0.2)
        assert caught.value.kind == "busy" and "icpi cache clear" not in str(caught.value)
    finally:
        holder.execute("ROLLBACK")
        holder.close()


def test_a_wal_switch_refused_as_busy_is_tried_again_until_the_timeout(tmp_path, monkeypatch):
    # SQLite refuses `PRAGMA journal_mode=WAL` with SQLITE_BUSY at once, without its busy
    # timeout, while another process opens the same new file (about 1 open in 1,000 with 4
    # processes creating one cache); the refusal is replayed here on demand.
    refusals = {"left": 3}

    class Refusing(sqlite3.Connection):
        def execute(self, sql, *args):
            if sql == "PRAGMA journal_mode=WAL" and refusals["left"]:
                refusals["left"] -= 1
                exc = sqlite3.OperationalError("database is locked")
                exc.sqlite_errorname = "SQLITE_BUSY"
                raise exc
            return super().execute(sql, *args)

    connect = sqlite3.connect
    monkeypatch.setattr(sqlite3, "connect", lambda *a, **k: connect(*a, factory=Refusing, **k))
    with ResponseCache(tmp_path) as cache:
        assert refusals["left"] == 0
        assert cache._db.execute("PRAGMA journal_mode").fetchone() == ("wal",)
    refusals["left"] = 10**9  # refused for good: after the timeout, one busy line
    (tmp_path / "new").mkdir()
    with pytest.raises(CacheError, match="another process holds its write lock") as caught:
        ResponseCache(tmp_path / "new", busy_timeout_s=0.3)
    assert caught.value.kind == "busy"


# ----------------------------------------------------------------------------- chat and format


def format1_key(identity, request):
    """The key as icpi computed it before chat existed (cache format 1)."""
    import hashlib

    greedy = request.temperature <= 0
    payload = {
        "format": 1,
        "model": identity,
        "prompt": request.prompt,
        "stop": list(request.stop),
        "max_tokens": int(request.max_tokens),
        "temperature": 0.0 if greedy else float(request.temperature),
        "seed": 0 if greedy else int(request.seed),
        "grammar": request.grammar,
    }
    text = json.dumps(payload, sort_keys=True, ensure_ascii=False, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def test_chat_keys_hold_the_api_and_the_messages_and_raw_keys_are_unchanged():
    raw = request_key(IDENTITY, REQUEST)
    assert raw == format1_key(IDENTITY, REQUEST)  # replies cached before chat stay valid
    user = [{"role": "user", "content": REQUEST.prompt}]
    chat = request_key(IDENTITY, REQUEST, api="chat", messages=user)
    system = [{"role": "system", "content": "Be brief."}, *user]
    keys = {raw, chat, request_key(IDENTITY, REQUEST, api="chat", messages=system)}
    assert len(keys) == 3
    with pytest.raises(CacheError, match="needs the messages"):
        request_key(IDENTITY, REQUEST, api="chat")


def test_a_chat_rerun_is_served_from_the_cache_with_its_details(tmp_path):
    server = FakeServer()
    try:
        spec = f"openai:gemma@{server.url}"
        first = make_model(spec, cache=tmp_path, retries=0).generate(REQUEST)
        again = make_model(spec, cache=tmp_path, retries=0).generate(REQUEST)
        other = make_model(spec, cache=tmp_path, retries=0, system="Be brief.").generate(REQUEST)
        raw = make_model(f"openai-text:gemma@{server.url}", cache=tmp_path).generate(REQUEST)
    finally:
        server.close()
    posts = [r for r in server.requests if r.get("method") != "GET"]
    assert [r["path"] for r in posts] == ["/v1/chat/completions"] * 2 + ["/v1/completions"]
    assert first.cached is False and again.cached is True and other.cached is False
    assert raw.cached is False  # the same prompt through the other API is another question
    assert again.text == first.text and again.usage == first.usage
    assert again.finish_reason == "stop" and again.system_fingerprint == "fp_fake"
    assert again.request == first.request and again.request["messages"][0]["role"] == "user"
    assert again.api == "chat" and again.timings is None
    assert cache_info(tmp_path).entries == 3


def test_a_format1_cache_is_migrated_and_its_replies_still_served(tmp_path):
    path = tmp_path / CACHE_FILE
    with sqlite3.connect(path) as db:  # the layout icpi wrote before chat existed
        db.execute("CREATE TABLE meta (name TEXT PRIMARY KEY, value TEXT NOT NULL)")
        db.execute("INSERT INTO meta VALUES ('format', '1')")
        db.execute(
            "CREATE TABLE replies (key TEXT PRIMARY KEY, model TEXT NOT NULL, "
            "reply TEXT NOT NULL, created TEXT NOT NULL)"
        )
        key = format1_key(CountingModel().cache_identity(), REQUEST)
        db.execute("INSERT INTO replies VALUES (?, 'counting', 'old reply', 'then')", (key,))
    inner = CountingModel()
    served = CachedModel(inner, ResponseCache(tmp_path)).generate(REQUEST)
    assert (served.text, served.cached, served.usage) == ("old reply", True, None)
    assert inner.calls == 0
    with sqlite3.connect(path) as db:
        assert db.execute("SELECT value FROM meta").fetchone() == ("3",)
        columns = [row[1] for row in db.execute("PRAGMA table_info(replies)")]
        (checksum,) = db.execute("SELECT checksum FROM replies").fetchone()
    assert columns == ["key", "model", "reply", "created", "details", "checksum", "truncated_from"]
    assert checksum == reply_checksum(key, "old reply", None)  # checksummed as it was
    ResponseCache(tmp_path).close()  # opening a migrated file again changes nothing
    fresh = CachedModel(inner, ResponseCache(tmp_path)).generate(replace(REQUEST, prompt="new"))
    assert fresh.cached is False and inner.calls == 1


def test_a_format2_cache_is_migrated_and_its_details_checksummed(tmp_path):
    path = tmp_path / CACHE_FILE
    details = '{"finish_reason": "stop", "system_fingerprint": null, "usage": null}'
    with sqlite3.connect(path) as db:  # the layout icpi wrote before checksums
        db.execute("CREATE TABLE meta (name TEXT PRIMARY KEY, value TEXT NOT NULL)")
        db.execute("INSERT INTO meta VALUES ('format', '2')")
        db.execute("CREATE TABLE replies (key TEXT PRIMARY KEY, model TEXT NOT NULL, "
                   "reply TEXT NOT NULL, created TEXT NOT NULL, details TEXT)")  # fmt: skip
        key = request_key(CountingModel().cache_identity(), REQUEST)
        db.execute("INSERT INTO replies VALUES (?, 'counting', 'old', 'then', ?)", (key, details))
    served = CachedModel(CountingModel(), ResponseCache(tmp_path)).generate(REQUEST)
    assert (served.text, served.finish_reason) == ("old", "stop")
    with sqlite3.connect(path) as db:  # a changed detail fails the checksum like a reply
        db.execute('UPDATE replies SET details = \'{"finish_reason": "length"}\'')
    with pytest.warns(CacheWarning):
        assert CachedModel(CountingModel(), ResponseCache(tmp_path)).generate(REQUEST).text == (
            "reply 1 to INPUTS;"
        )
