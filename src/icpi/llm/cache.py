"""A persistent response cache: the same request to the same model gives the stored reply.

Where: one SQLite file, ``responses.sqlite3``, in the cache directory: `default_cache_dir()`
(``$ICPI_CACHE_DIR``, else the user cache directory: ``$XDG_CACHE_HOME/icpi`` or
``~/.cache/icpi`` on Linux, ``~/Library/Caches/icpi`` on macOS, ``%LOCALAPPDATA%\\icpi`` on
Windows), or a directory given explicitly (``icpi benchmark --cache DIR``).

Key: the SHA-256 of everything that determines a reply (`request_key`): the backend's
`cache_identity()` (backend kind, model name, endpoint URL without credentials, decoding
settings; the embedded model's name holds its thread count, which changes greedy replies) and
the request: what the model reads and how it decodes (stop strings, max_tokens, temperature,
seed and grammar). What the model reads depends on the API (`LanguageModel.api`):

* raw completion: the prompt. These keys are computed exactly as before chat existed (key
  version `KEY_VERSION`), so replies cached by an older icpi stay valid;
* chat: ``api: "chat"`` and the messages sent (`LanguageModel.messages`: any system message
  and the prompt as the user message) instead of the prompt, so a chat reply is never served
  for a raw request of the same prompt, nor for a chat request with another system message.

A greedy request (temperature 0) does not depend on its seed, so its key holds seed 0: every
greedy ask of one prompt shares one entry. A sampled request is keyed by its seed: a seeded
rerun gets the reply of the first run, even from an endpoint whose seeded sampling is not
repeatable (clear the cache for fresh samples).

What is stored: the key, the model's name, the reply text, the time and the reply's
``details``: its ``finish_reason``, ``usage`` (token counts) and ``system_fingerprint`` as the
model gave them (JSON, null when the backend reported none); never the prompt, an API key, a
request header or a URL's credentials. Errors (an endpoint that is down, a refused request)
are never stored: only replies. A reply served from the cache carries those details (of the
call that produced it) and ``cached=True``: it cost no model call.

Table format (`CACHE_FORMAT`, in the ``meta`` table): 1, ``replies(key, model, reply,
created)``; 2, the same plus the column ``details``. A format-1 file is migrated in place on
open (the column is added, its old entries have no details; their keys are unchanged); a file
of a newer format is refused with a message to clear it or choose another directory.

Several threads and processes may read and write one cache at once (SQLite in WAL mode with a
busy timeout). When two of them ask the same new question at the same moment, the first reply
stored wins and both return it, so every run that used the cache agrees with it. The file
must be on a local disk (SQLite's WAL does not work over network file systems).
"""

from __future__ import annotations

import hashlib
import json
import os
import sqlite3
import sys
import threading
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

from icpi.llm.base import Completion, CompletionRequest, LanguageModel, LLMError

#: environment variable naming the cache directory
CACHE_DIR_ENV = "ICPI_CACHE_DIR"
#: the cache's file inside its directory
CACHE_FILE = "responses.sqlite3"
#: version of the table layout (module docstring); older files are migrated, newer refused
CACHE_FORMAT = 2
#: version of the key payload; raw-completion keys are unchanged since version 1
KEY_VERSION = 1
#: the fields of a reply's stored details
DETAIL_FIELDS = ("finish_reason", "usage", "system_fingerprint")
#: seconds a writer waits for another process's lock before giving up
BUSY_TIMEOUT_S = 60.0


class CacheError(LLMError):
    """The response cache cannot be used (unwritable directory, corrupt or foreign file)."""


def default_cache_dir() -> Path:
    """``$ICPI_CACHE_DIR``, else the platform's user cache directory + ``icpi``."""
    env = os.environ.get(CACHE_DIR_ENV, "").strip()
    if env:
        return Path(env).expanduser()
    home = Path.home()
    if sys.platform == "darwin":
        base = home / "Library" / "Caches"
    elif os.name == "nt":
        base = Path(os.environ.get("LOCALAPPDATA") or home / "AppData" / "Local")
    else:
        base = Path(os.environ.get("XDG_CACHE_HOME") or home / ".cache")
    return base / "icpi"


def request_key(
    identity: dict,
    request: CompletionRequest,
    *,
    api: str = "completions",
    messages: list[dict[str, str]] | None = None,
) -> str:
    """The cache key of `request` to the backend described by `identity` (module docstring):
    for ``api="chat"``, `messages` (the chat messages sent) stand for the prompt."""
    greedy = request.temperature <= 0
    payload: dict = {"format": KEY_VERSION, "model": identity}
    if api == "chat":
        if messages is None:
            raise CacheError("a chat request's cache key needs the messages it is sent as")
        payload |= {"api": "chat", "messages": messages}
    elif api == "completions":
        payload["prompt"] = request.prompt
    else:
        raise CacheError(f"unknown API {api!r}; known: completions, chat")
    payload |= {
        "stop": list(request.stop),
        "max_tokens": int(request.max_tokens),
        "temperature": 0.0 if greedy else float(request.temperature),
        "seed": 0 if greedy else int(request.seed),
        "grammar": request.grammar,
    }
    text = json.dumps(payload, sort_keys=True, ensure_ascii=False, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


@dataclass(frozen=True)
class StoredReply:
    """A reply as the cache holds it."""

    text: str
    #: finish_reason, usage and system_fingerprint of the call that produced it (None when
    #: stored without them: by the backend, or by a format-1 cache)
    details: dict | None = None


@dataclass(frozen=True)
class CacheInfo:
    """What `icpi cache info` prints."""

    path: Path
    exists: bool
    entries: int
    #: bytes on disk (the database and its write-ahead log)
    size_bytes: int
    #: entries per model name, most first
    by_model: dict[str, int]
    oldest: str | None
    newest: str | None


class ResponseCache:
    """The reply store in `directory` (default `default_cache_dir()`); see the module docstring.

    Safe to share between threads; several processes may open the same directory.
    """

    def __init__(self, directory: str | os.PathLike | None = None) -> None:
        self.directory = Path(directory) if directory is not None else default_cache_dir()
        self.path = self.directory / CACHE_FILE
        self._lock = threading.Lock()
        try:
            self.directory.mkdir(parents=True, exist_ok=True)
            self._db = sqlite3.connect(
                self.path, timeout=BUSY_TIMEOUT_S, isolation_level=None, check_same_thread=False
            )
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute("PRAGMA synchronous=NORMAL")
            self._db.execute(
                "CREATE TABLE IF NOT EXISTS meta (name TEXT PRIMARY KEY, value TEXT NOT NULL)"
            )
            self._db.execute(
                "INSERT OR IGNORE INTO meta (name, value) VALUES ('format', ?)",
                (str(CACHE_FORMAT),),
            )
            self._db.execute(
                "CREATE TABLE IF NOT EXISTS replies (key TEXT PRIMARY KEY, model TEXT NOT NULL, "
                "reply TEXT NOT NULL, created TEXT NOT NULL, details TEXT)"
            )
            found = self._migrate()
        except (OSError, sqlite3.Error) as exc:
            raise CacheError(
                f"cannot use the response cache {self.path}: {exc}; run `icpi cache clear "
                f"--cache {self.directory}`, choose another --cache DIR or run with --no-cache"
            ) from exc
        if found != str(CACHE_FORMAT):
            self._db.close()
            raise CacheError(
                f"the response cache {self.path} has format {found}, this icpi reads format "
                f"{CACHE_FORMAT}; run `icpi cache clear --cache {self.directory}` or choose "
                "another --cache DIR"
            )

    def _migrate(self) -> str:
        """Bring a format-1 file to `CACHE_FORMAT` (add the ``details`` column) in one
        transaction; return the file's format afterwards. Several processes may open an old
        file at once: the first one migrates it, the others find it migrated."""
        self._db.execute("BEGIN IMMEDIATE")
        try:
            (found,) = self._db.execute("SELECT value FROM meta WHERE name = 'format'").fetchone()
            if found == "1":
                columns = {row[1] for row in self._db.execute("PRAGMA table_info(replies)")}
                if "details" not in columns:
                    self._db.execute("ALTER TABLE replies ADD COLUMN details TEXT")
                self._db.execute(
                    "UPDATE meta SET value = ? WHERE name = 'format'", (str(CACHE_FORMAT),)
                )
                found = str(CACHE_FORMAT)
            self._db.execute("COMMIT")
        except BaseException:
            self._db.execute("ROLLBACK")
            raise
        return found

    def get(self, key: str) -> StoredReply | None:
        """The stored reply for `key`, or None."""
        with self._lock:
            row = self._run("SELECT reply, details FROM replies WHERE key = ?", (key,)).fetchone()
        return None if row is None else StoredReply(row[0], _details(row[1]))

    def put(self, key: str, model: str, reply: str, details: dict | None = None) -> StoredReply:
        """Store `reply` (with its `details`) unless `key` is already stored; return what is
        stored under `key`."""
        created = datetime.now(UTC).isoformat(timespec="seconds")
        text = None if details is None else json.dumps(details, sort_keys=True, allow_nan=False)
        with self._lock:
            self._run(
                "INSERT OR IGNORE INTO replies (key, model, reply, created, details) "
                "VALUES (?, ?, ?, ?, ?)",
                (key, model, reply, created, text),
            )
            row = self._run("SELECT reply, details FROM replies WHERE key = ?", (key,)).fetchone()
        return StoredReply(reply, details) if row is None else StoredReply(row[0], _details(row[1]))

    def info(self) -> CacheInfo:
        with self._lock:
            (entries,) = self._run("SELECT COUNT(*) FROM replies").fetchone()
            rows = self._run(
                "SELECT model, COUNT(*) AS n FROM replies GROUP BY model ORDER BY n DESC, model"
            ).fetchall()
            oldest, newest = self._run("SELECT MIN(created), MAX(created) FROM replies").fetchone()
        size = sum(
            p.stat().st_size
            for p in (self.path, self.path.with_name(self.path.name + "-wal"))
            if p.exists()
        )
        return CacheInfo(self.path, True, int(entries), size, dict(rows), oldest, newest)

    def clear(self, model: str | None = None) -> int:
        """Delete every entry (or those of the model named `model`); return how many."""
        with self._lock:
            if model is None:
                count = self._run("DELETE FROM replies").rowcount
            else:
                count = self._run("DELETE FROM replies WHERE model = ?", (model,)).rowcount
            self._run("VACUUM")
        return int(count)

    def close(self) -> None:
        with self._lock:
            self._db.close()

    def _run(self, sql: str, args: tuple = ()) -> sqlite3.Cursor:
        try:
            return self._db.execute(sql, args)
        except sqlite3.Error as exc:
            raise CacheError(
                f"the response cache {self.path} failed: {exc}; run `icpi cache clear --cache "
                f"{self.directory}` or run with --no-cache"
            ) from exc

    def __enter__(self) -> ResponseCache:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"ResponseCache({str(self.directory)!r})"


class CachedModel(LanguageModel):
    """`model` behind a `ResponseCache`: a reply is asked for once, then served from disk.

    Its `name`, `accepts_grammar`, `api` and `cache_identity()` are the wrapped model's. A
    served reply is a `Completion` with ``cached=True``, the stored details and the request
    body the wrapped model would send.
    """

    def __init__(self, model: LanguageModel, cache: ResponseCache) -> None:
        self.model = model
        self.cache = cache
        self._identity: dict | None = None

    @property
    def name(self) -> str:  # type: ignore[override]
        return self.model.name

    @property
    def accepts_grammar(self) -> bool:  # type: ignore[override]
        return self.model.accepts_grammar

    @property
    def api(self) -> str:  # type: ignore[override]
        return self.model.api

    def messages(self, request: CompletionRequest) -> list[dict[str, str]] | None:
        return self.model.messages(request)

    def request_body(self, request: CompletionRequest) -> dict | None:
        return self.model.request_body(request)

    def cache_identity(self) -> dict:
        return self.model.cache_identity()

    def key(self, request: CompletionRequest) -> str:
        """The cache key of `request` to the wrapped model."""
        if self._identity is None:
            self._identity = self.model.cache_identity()
        api = self.model.api
        messages = self.model.messages(request) if api == "chat" else None
        return request_key(self._identity, request, api=api, messages=messages)

    def generate(self, request: CompletionRequest) -> Completion:
        key = self.key(request)
        stored = self.cache.get(key)
        if stored is not None:
            return self._served(stored, request)
        fresh = self.model.generate(request)
        details = {
            "finish_reason": fresh.finish_reason,
            "usage": dict(fresh.usage) if fresh.usage is not None else None,
            "system_fingerprint": fresh.system_fingerprint,
        }
        kept = self.cache.put(key, self.model.name, fresh.text, details)
        if kept.text != fresh.text:  # another process stored its reply first: use that one
            return self._served(kept, request)
        return fresh

    def _served(self, stored: StoredReply, request: CompletionRequest) -> Completion:
        details = stored.details or {}
        usage = details.get("usage")
        return Completion(
            text=stored.text,
            cached=True,
            finish_reason=details.get("finish_reason"),
            usage=usage if isinstance(usage, dict) else None,
            system_fingerprint=details.get("system_fingerprint"),
            api=self.model.api,
            request=self.model.request_body(request),
        )

    def __repr__(self) -> str:
        return f"CachedModel({self.model!r}, {self.cache!r})"


def _details(text: str | None) -> dict | None:
    """Stored details (JSON text) as a dict; None for none or for text that is not an object."""
    if text is None:
        return None
    try:
        value = json.loads(text)
    except ValueError:
        return None
    return value if isinstance(value, dict) else None


def cache_info(directory: str | os.PathLike | None = None) -> CacheInfo:
    """Describe the cache in `directory` without creating one where there is none."""
    directory = Path(directory) if directory is not None else default_cache_dir()
    path = directory / CACHE_FILE
    if not path.exists():
        return CacheInfo(path, False, 0, 0, {}, None, None)
    with ResponseCache(directory) as cache:
        return cache.info()


def clear_cache(directory: str | os.PathLike | None = None, model: str | None = None) -> int:
    """Empty the cache in `directory` (only `model`'s entries when given); return how many
    entries went. A file that SQLite cannot read (corrupt, another format) is deleted whole."""
    directory = Path(directory) if directory is not None else default_cache_dir()
    path = directory / CACHE_FILE
    if not path.exists():
        return 0
    try:
        with ResponseCache(directory) as cache:
            return cache.clear(model)
    except CacheError:
        if model is not None:
            raise
        for suffix in ("", "-wal", "-shm"):
            path.with_name(path.name + suffix).unlink(missing_ok=True)
        return 0
