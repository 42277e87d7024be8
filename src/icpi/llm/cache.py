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

What is stored: the key, the model's name, the reply text (at most
`icpi.llm.base.MAX_REPLY_CHARS` characters: a longer reply is cut before it is stored, and
``truncated_from`` keeps its length), the time, the reply's ``details``: its
``finish_reason``, ``usage`` (token counts) and ``system_fingerprint`` as the model gave them
(JSON, null when the backend reported none), and a checksum: the SHA-256 of the key, the
reply, its length and its details (`reply_checksum`); never the prompt, an API key, a request
header or a URL's credentials. Errors (an endpoint that is down, a refused request) are never
stored: only replies. A reply served from the cache carries those details (of the call that
produced it) and ``cached=True``: it cost no model call.

Integrity. Every read checks the reply against its checksum: a reply changed on disk is
never used -- it is dropped, a `CacheWarning` (one line) says so, and the model is asked
again.

Table format (`CACHE_FORMAT`, in the ``meta`` table): 1, ``replies(key, model, reply,
created)``; 2, the same plus the column ``details``; 3, plus ``checksum`` and
``truncated_from``. A file of format 1 or 2 is migrated in place on open (the columns are
added, old entries have no details; their keys are unchanged, and their replies are
checksummed as they are then: what an older icpi stored is trusted once); a file of a newer
format is refused.

Errors. Every failure is one `CacheError` line saying what to do, by its cause (`kind`):
"busy" (another process holds the write lock longer than `BUSY_TIMEOUT_S`: wait, or use
another directory), "read-only" (no permission, a read-only or immutable file), "full" (no
space left), "corrupt" (not an SQLite database, or damaged: ``icpi cache clear`` deletes
it), "format" (a newer icpi's file), "io". `clear_cache` empties the cache through SQLite
(waiting at most `CLEAR_BUSY_TIMEOUT_S` for a writer); it deletes the file only when it is
corrupt *and* no process holds a lock on it (the file, its WAL and its shared memory), and
never turns a busy or permission error into "corrupt".

Several threads and processes may read and write one cache at once (SQLite in WAL mode with a
busy timeout). When two of them ask the same new question at the same moment, the first reply
stored wins and both return it, so every run that used the cache agrees with it. The file
must be on a local disk (SQLite's WAL does not work over network file systems).
"""

from __future__ import annotations

import errno
import hashlib
import json
import os
import random
import sqlite3
import sys
import threading
import time
import warnings
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

from icpi.llm.base import Completion, CompletionRequest, LanguageModel, LLMError, bounded

#: environment variable naming the cache directory
CACHE_DIR_ENV = "ICPI_CACHE_DIR"
#: the cache's file inside its directory
CACHE_FILE = "responses.sqlite3"
#: version of the table layout (module docstring); older files are migrated, newer refused
CACHE_FORMAT = 3
#: version of the key payload; raw-completion keys are unchanged since version 1
KEY_VERSION = 1
#: the fields of a reply's stored details
DETAIL_FIELDS = ("finish_reason", "usage", "system_fingerprint")
#: seconds a writer waits for another process's lock before giving up
BUSY_TIMEOUT_S = 60.0
#: seconds `clear_cache` waits for another process's write lock before saying it is busy
CLEAR_BUSY_TIMEOUT_S = 5.0


class CacheError(LLMError):
    """The response cache cannot be used; `kind` says why (module docstring, "Errors")."""

    def __init__(self, message: str, kind: str = "io") -> None:
        super().__init__(message)
        self.kind = kind

    def __reduce__(self) -> tuple:
        return (type(self), (str(self), self.kind))


class CacheWarning(UserWarning):
    """A stored reply failed its checksum: it was dropped and the model asked again."""


def reply_checksum(
    key: str, reply: str, truncated_from: int | None, details: str | None = None
) -> str:
    """The SHA-256 that a stored reply carries: its key, text, original length and details
    (their JSON text as stored)."""
    length = "" if truncated_from is None else str(int(truncated_from))
    text = f"{key}\0{reply}\0{length}\0{'' if details is None else details}"
    return hashlib.sha256(text.encode("utf-8", errors="surrogatepass")).hexdigest()


#: SQLite result codes (`sqlite3.Error.sqlite_errorname`, primary part) -> error kind
_KINDS = {
    "SQLITE_BUSY": "busy",
    "SQLITE_LOCKED": "busy",
    "SQLITE_READONLY": "read-only",
    "SQLITE_PERM": "read-only",
    "SQLITE_AUTH": "read-only",
    "SQLITE_CANTOPEN": "read-only",
    "SQLITE_FULL": "full",
    "SQLITE_CORRUPT": "corrupt",
    "SQLITE_NOTADB": "corrupt",
}


def _kind(exc: BaseException) -> str:
    if isinstance(exc, sqlite3.Error):
        name = str(getattr(exc, "sqlite_errorname", "") or "")
        primary = "_".join(name.split("_")[:2])
        return _KINDS.get(primary, "io")
    if isinstance(exc, OSError):
        kinds = {errno.ENOSPC: "full", errno.EDQUOT: "full", errno.EROFS: "read-only",
                 errno.EACCES: "read-only", errno.EPERM: "read-only"}  # fmt: skip
        return kinds.get(exc.errno, "io")
    return "io"


def cache_error(exc: BaseException, path: Path, doing: str) -> CacheError:
    """`exc` (SQLite's or the file system's), met while `doing` with the cache at `path`,
    as one line saying what to do about it."""
    kind = _kind(exc)
    directory = path.parent
    where = f"the response cache {path}"
    advice = {
        "busy": "another process holds its write lock: wait for it, or choose another --cache DIR",
        "read-only": "it cannot be written (no permission, or a read-only or immutable "
        "file): make it writable, choose another --cache DIR or run with --no-cache",
        "full": "no space left on its device: free space, choose another --cache DIR or run "
        "with --no-cache",
        "corrupt": f"it is damaged or not a cache: `icpi cache clear --cache {directory}` "
        "deletes it (its replies are asked for again)",
        "io": "choose another --cache DIR or run with --no-cache",
    }[kind]
    detail = " ".join(str(exc).split()) or type(exc).__name__
    return CacheError(f"{where} failed while {doing} ({detail}): {advice}", kind)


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
    #: the reply's length before it was cut to MAX_REPLY_CHARS, None when it was not
    truncated_from: int | None = None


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

    def __init__(
        self, directory: str | os.PathLike | None = None, *, busy_timeout_s: float = BUSY_TIMEOUT_S
    ) -> None:
        self.directory = Path(directory) if directory is not None else default_cache_dir()
        self.path = self.directory / CACHE_FILE
        self._lock = threading.Lock()
        try:
            self.directory.mkdir(parents=True, exist_ok=True)
            self._db = sqlite3.connect(
                self.path, timeout=busy_timeout_s, isolation_level=None, check_same_thread=False
            )
        except (OSError, sqlite3.Error) as exc:
            raise cache_error(exc, self.path, "opening it") from None
        try:
            self._enable_wal(busy_timeout_s)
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
                "reply TEXT NOT NULL, created TEXT NOT NULL, details TEXT, checksum TEXT, "
                "truncated_from INTEGER)"
            )
            found = self._migrate()
        except (OSError, sqlite3.Error) as exc:
            self._db.close()
            raise cache_error(exc, self.path, "opening it") from None
        if found != str(CACHE_FORMAT):
            self._db.close()
            raise CacheError(
                f"the response cache {self.path} has format {found}, written by a newer icpi "
                f"(this one reads formats 1..{CACHE_FORMAT}); upgrade icpi, choose another "
                "--cache DIR or run with --no-cache",
                "format",
            )

    def _enable_wal(self, busy_timeout_s: float) -> None:
        """Put the file in WAL mode (once: the mode is stored in the file). SQLite answers
        ``PRAGMA journal_mode=WAL`` with SQLITE_BUSY at once, without waiting on the busy
        timeout, while another connection opens the same new file; measured here: 1 open in
        about 1,000 failed that way with 4 processes creating one cache together. So the
        switch is retried until the busy timeout has passed."""
        deadline = time.monotonic() + busy_timeout_s
        while True:
            try:
                (mode,) = self._db.execute("PRAGMA journal_mode").fetchone()
                if str(mode).lower() != "wal":
                    (mode,) = self._db.execute("PRAGMA journal_mode=WAL").fetchone()
                if str(mode).lower() == "wal" or time.monotonic() >= deadline:
                    return  # not switched in time: rollback mode, slower but as correct
            except sqlite3.OperationalError as exc:
                if _kind(exc) != "busy" or time.monotonic() >= deadline:
                    raise
            time.sleep(0.01 + 0.04 * random.random())

    def _migrate(self) -> str:
        """Bring a file of format 1 or 2 to `CACHE_FORMAT` in one transaction (the columns
        added, its replies checksummed as they are); the file's format afterwards. Of several
        processes opening an old file at once, the first migrates it."""
        self._db.execute("BEGIN IMMEDIATE")
        try:
            (found,) = self._db.execute("SELECT value FROM meta WHERE name = 'format'").fetchone()
            if found in ("1", "2"):
                columns = {row[1] for row in self._db.execute("PRAGMA table_info(replies)")}
                for column, kind in (
                    ("details", "TEXT"), ("checksum", "TEXT"), ("truncated_from", "INTEGER")
                ):  # fmt: skip
                    if column not in columns:
                        self._db.execute(f"ALTER TABLE replies ADD COLUMN {column} {kind}")
                rows = self._db.execute("SELECT key, reply, details FROM replies").fetchall()
                self._db.executemany(
                    "UPDATE replies SET checksum = ? WHERE key = ?",
                    [(reply_checksum(key, reply, None, details), key)
                     for key, reply, details in rows],
                )  # fmt: skip
                self._db.execute(
                    "UPDATE meta SET value = ? WHERE name = 'format'", (str(CACHE_FORMAT),)
                )
                found = str(CACHE_FORMAT)
            self._db.execute("COMMIT")
        except BaseException:
            self._db.execute("ROLLBACK")
            raise
        return found

    _SELECT = "SELECT reply, details, checksum, truncated_from FROM replies WHERE key = ?"

    def _checked(self, key: str, row: tuple | None) -> StoredReply | None:
        """A row (reply, details, checksum, truncated_from) if it passes its checksum; else
        the row is dropped with a CacheWarning and None is returned (the model is asked
        again)."""
        if row is None:
            return None
        reply, details, checksum, truncated_from = row
        sound = isinstance(reply, str) and (details is None or isinstance(details, str))
        if sound and checksum == reply_checksum(key, reply, truncated_from, details):
            return StoredReply(reply, _details(details), truncated_from)
        self._run("DELETE FROM replies WHERE key = ? AND checksum IS ?", (key, checksum))
        warnings.warn(
            f"the response cache {self.path}: the reply stored under key {key[:16]}... does not "
            "match its checksum (changed on disk?); it was dropped and the model is asked "
            "again",
            CacheWarning,
            stacklevel=3,
        )
        return None

    def get(self, key: str) -> StoredReply | None:
        """The stored reply for `key` (checked against its checksum), or None."""
        with self._lock:
            return self._checked(key, self._run(self._SELECT, (key,)).fetchone())

    def put(
        self,
        key: str,
        model: str,
        reply: str,
        details: dict | None = None,
        truncated_from: int | None = None,
    ) -> StoredReply:
        """Store `reply` (with its `details`) unless `key` holds a sound one already; return
        what is stored under `key`."""
        created = datetime.now(UTC).isoformat(timespec="seconds")
        text = None if details is None else json.dumps(details, sort_keys=True, allow_nan=False)
        checksum = reply_checksum(key, reply, truncated_from, text)
        with self._lock:
            for _ in range(2):  # a damaged entry in the way is dropped, then ours goes in
                self._run(
                    "INSERT OR IGNORE INTO replies (key, model, reply, created, details, "
                    "checksum, truncated_from) VALUES (?, ?, ?, ?, ?, ?, ?)",
                    (key, model, reply, created, text, checksum, truncated_from),
                )
                stored = self._checked(key, self._run(self._SELECT, (key,)).fetchone())
                if stored is not None:
                    return stored
        return StoredReply(reply, details, truncated_from)  # pragma: no cover - dropped twice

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
            doing = "reading it" if sql.startswith("SELECT") else "writing it"
            raise cache_error(exc, self.path, doing) from None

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
        fresh = bounded(self.model.generate(request))  # a runaway reply is cut before storing
        details = {
            "finish_reason": fresh.finish_reason,
            "usage": dict(fresh.usage) if fresh.usage is not None else None,
            "system_fingerprint": fresh.system_fingerprint,
        }
        kept = self.cache.put(key, self.model.name, fresh.text, details, fresh.truncated_from)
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
            truncated_from=stored.truncated_from,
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
    entries went. A busy, read-only or full cache is a CacheError saying so and nothing is
    deleted; a corrupt file is deleted whole, but only when no other process has it open
    (module docstring)."""
    directory = Path(directory) if directory is not None else default_cache_dir()
    path = directory / CACHE_FILE
    if not path.exists():
        return 0
    try:
        with ResponseCache(directory, busy_timeout_s=CLEAR_BUSY_TIMEOUT_S) as cache:
            return cache.clear(model)
    except CacheError as exc:
        if exc.kind != "corrupt" or model is not None:
            raise
    _delete_unused(path)
    return 0


def _delete_unused(path: Path) -> None:
    """Delete a corrupt cache file (and its WAL and shared-memory files) after taking an
    exclusive lock on each: a file another process has open or cannot be opened is kept."""
    import fcntl

    files = [p for p in (path, *(path.with_name(path.name + s) for s in ("-wal", "-shm")))
             if p.exists()]  # fmt: skip
    held = []
    try:
        for file in files:
            try:
                fd = os.open(file, os.O_RDWR)
            except OSError as exc:
                raise CacheError(
                    f"the response cache {path} is damaged, but {file} cannot be opened to "
                    f"delete it ({exc.strerror}); nothing was deleted",
                    _kind(exc),
                ) from None
            held.append(fd)
            try:
                fcntl.lockf(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                raise CacheError(
                    f"the response cache {path} is damaged, but another process is using "
                    f"{file} (it holds a lock on it); nothing was deleted: stop it, then clear "
                    "again",
                    "busy",
                ) from None
        for file in files:
            try:
                file.unlink()
            except FileNotFoundError:
                pass
            except OSError as exc:
                raise CacheError(
                    f"the response cache {path} is damaged, but {file} cannot be deleted "
                    f"({exc.strerror}: an immutable file, or a folder without write "
                    "permission); delete it yourself or choose another --cache DIR",
                    _kind(exc),
                ) from None
    finally:
        for fd in held:
            os.close(fd)
