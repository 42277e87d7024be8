"""A persistent response cache: the same request to the same model gives the stored reply.

Where: one SQLite file, ``responses.sqlite3``, in the cache directory: `default_cache_dir()`
(``$ICPI_CACHE_DIR``, else the user cache directory: ``$XDG_CACHE_HOME/icpi`` or
``~/.cache/icpi`` on Linux, ``~/Library/Caches/icpi`` on macOS, ``%LOCALAPPDATA%\\icpi`` on
Windows), or a directory given explicitly (``icpi benchmark --cache DIR``).

Key: the SHA-256 of everything that determines a reply: the backend's `cache_identity()`
(backend kind, model name, endpoint URL without credentials, decoding settings; the embedded
model's name holds its thread count, which changes greedy replies) and the request's prompt,
stop strings, max_tokens, temperature, seed and grammar. A greedy request (temperature 0)
does not depend on its seed, so its key holds seed 0: every greedy ask of one prompt shares one
entry. A sampled request is keyed by its seed: a seeded rerun gets the reply of the first run,
even from an endpoint whose seeded sampling is not repeatable (clear the cache for fresh
samples).

What is stored: the key, the model's name, the reply text and the time; never the prompt,
an API key, a request header or a URL's credentials. Errors (an endpoint that is down, a
refused request) are never stored: only replies.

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

from icpi.llm.base import Completion, CompletionRequest, LanguageModel, LLMError, bounded

#: environment variable naming the cache directory
CACHE_DIR_ENV = "ICPI_CACHE_DIR"
#: the cache's file inside its directory
CACHE_FILE = "responses.sqlite3"
#: version of the key and the table layout; a file of another version is refused
CACHE_FORMAT = 1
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


def request_key(identity: dict, request: CompletionRequest) -> str:
    """The cache key of `request` to the backend described by `identity` (module docstring)."""
    greedy = request.temperature <= 0
    payload = {
        "format": CACHE_FORMAT,
        "model": identity,
        "prompt": request.prompt,
        "stop": list(request.stop),
        "max_tokens": int(request.max_tokens),
        "temperature": 0.0 if greedy else float(request.temperature),
        "seed": 0 if greedy else int(request.seed),
        "grammar": request.grammar,
    }
    text = json.dumps(payload, sort_keys=True, ensure_ascii=False, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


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
                "reply TEXT NOT NULL, created TEXT NOT NULL)"
            )
            (found,) = self._db.execute("SELECT value FROM meta WHERE name = 'format'").fetchone()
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

    def get(self, key: str) -> str | None:
        """The stored reply for `key`, or None."""
        with self._lock:
            row = self._run("SELECT reply FROM replies WHERE key = ?", (key,)).fetchone()
        return None if row is None else row[0]

    def put(self, key: str, model: str, reply: str) -> str:
        """Store `reply` unless `key` is already stored; return the stored reply."""
        created = datetime.now(UTC).isoformat(timespec="seconds")
        with self._lock:
            self._run(
                "INSERT OR IGNORE INTO replies (key, model, reply, created) VALUES (?, ?, ?, ?)",
                (key, model, reply, created),
            )
            row = self._run("SELECT reply FROM replies WHERE key = ?", (key,)).fetchone()
        return reply if row is None else row[0]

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

    Its `name`, `accepts_grammar` and `cache_identity()` are the wrapped model's. A served
    reply is a `Completion` with ``cached=True``.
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

    def cache_identity(self) -> dict:
        return self.model.cache_identity()

    def generate(self, request: CompletionRequest) -> Completion:
        if self._identity is None:
            self._identity = self.model.cache_identity()
        key = request_key(self._identity, request)
        stored = self.cache.get(key)
        if stored is not None:
            return Completion(text=stored, cached=True)
        fresh = bounded(self.model.generate(request))  # a runaway reply is cut before storing
        text = self.cache.put(key, self.model.name, fresh.text)
        if text != fresh.text:  # another process stored its reply first: use that one
            return Completion(text=text, cached=True)
        return fresh

    def __repr__(self) -> str:
        return f"CachedModel({self.model!r}, {self.cache!r})"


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
