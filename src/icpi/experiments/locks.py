"""One writer at a time: an OS-level lock on a run folder or a collection's journal.

``icpi benchmark``, ``icpi improve`` and ``icpi repair`` hold `RUN_LOCK` (``RUN/run.lock``)
for the life of the run, ``icpi dataset collect`` holds ``JOURNAL.lock`` beside its journal.
A second process that wants the same folder gets one line naming the holder's pid, host,
start time and command, and stops before it writes anything. Readers (``icpi report``,
``icpi figure``, ``--dry-run``) take no lock.

The lock is `fcntl.flock` on the lock file, taken without waiting; the holder writes its
pid, host, start time and command line into the file (JSON) for the message a contender
prints. The kernel releases it when the last descriptor of the open file closes: the process
ending, however it ends (kill -9 included). The executor guard of a real system inherits the
descriptor (`icpi.tasks.real.executor.held_by_executors`), so the folder stays locked until
the last process of a call has ended: a run resumed right after icpi was killed waits for the
old call to stop (up to `DEAD_HOLDER_WAIT_S`, saying so) instead of overlapping it. The file
itself is left in place (removing a lock file races with the next holder).

Why not the ``filelock`` package: it is here only as a dependency of the optional Ray extra;
it keeps the locked descriptor to itself (icpi passes it to the executor's guard and writes
the holder into it); and where flock is unavailable it falls back to a "soft" lock whose file
is not released by the kernel when the process dies. Platform limits: POSIX (Linux, macOS);
over NFS, Linux emulates flock with byte-range locks, which hold across hosts when the
server supports them. Where ``fcntl`` does not exist (Windows) runs are not locked and a
warning says so.
"""

from __future__ import annotations

import json
import os
import socket
import sys
import time
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

from icpi.errors import IcpiError, storage_error
from icpi.experiments.store import utc_now

try:
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None  # type: ignore[assignment]

#: the lock file of a run folder
RUN_LOCK = "run.lock"
#: seconds a process waits for a lock whose holder has died on this host (its executor's
#: processes are still stopping: the guard's grace, and a margin)
DEAD_HOLDER_WAIT_S = 12.0


class LockedError(IcpiError):
    """Another process holds the folder (or journal) this process would write."""


def _alive(pid: int) -> bool:
    """Whether process `pid` exists on this host and is not a zombie."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:
        with open(f"/proc/{pid}/stat", "rb") as fh:
            stat = fh.read()
    except OSError:
        return True
    return stat[stat.rfind(b")") + 2 :][:1] not in (b"Z", b"X")


class FolderLock:
    """An exclusive lock on `path` (a lock file) naming `what` it guards in messages."""

    def __init__(self, path: str | Path, what: str) -> None:
        self.path = Path(path)
        self.what = what
        self.fd: int | None = None

    def holder(self) -> dict[str, Any]:
        """What the lock file says about its holder ({} when it says nothing readable)."""
        try:
            value = json.loads(self.path.read_text(encoding="utf-8", errors="replace") or "{}")
        except (OSError, ValueError):
            return {}
        return value if isinstance(value, dict) else {}

    def _describe(self, holder: dict[str, Any]) -> str:
        if not holder:
            return "another process (its lock file names none)"
        command = holder.get("command")
        shown = f" ({command})" if command else ""
        return (
            f"icpi pid {holder.get('pid')} on host {holder.get('host')}, since "
            f"{holder.get('started')}{shown}"
        )

    def acquire(self, notify: Callable[[str], None] | None = None) -> FolderLock:
        """Take the lock, or raise LockedError naming the holder (module docstring)."""
        if fcntl is None:  # pragma: no cover - Windows
            warnings.warn(f"{self.what} is not locked: this platform has no fcntl", stacklevel=2)
            return self
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise storage_error(exc, self.path, "nothing was written") from None
        waited_since = None
        while True:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                holder = self.holder()
                here = holder.get("host") == socket.gethostname()
                pid = holder.get("pid")
                dead = here and isinstance(pid, int) and not _alive(pid)
                now = time.monotonic()
                if not dead:
                    os.close(fd)
                    raise LockedError(
                        f"{self.what} is in use by {self._describe(holder)}; one process writes "
                        f"it at a time: wait for that one to end, or stop it (lock file "
                        f"{self.path})"
                    ) from None
                if waited_since is None:
                    waited_since = now
                    if notify is not None:
                        notify(
                            f"{self.what}: its last holder, icpi pid {pid}, is gone; waiting up to "
                            f"{DEAD_HOLDER_WAIT_S:g} s for the processes it started (its "
                            "executor) to end"
                        )
                elif now - waited_since > DEAD_HOLDER_WAIT_S:
                    os.close(fd)
                    raise LockedError(
                        f"{self.what} is still locked {DEAD_HOLDER_WAIT_S:g} s after its holder, "
                        f"icpi pid {pid} on this host, ended: a process it started holds the "
                        f"lock file {self.path} (`fuser {self.path}` names it); stop it first"
                    ) from None
                time.sleep(0.1)
        holder = {
            "pid": os.getpid(),
            "host": socket.gethostname(),
            "started": utc_now(),
            "command": " ".join(["icpi", *sys.argv[1:]])[:500],
        }
        data = (json.dumps(holder) + "\n").encode()
        try:  # overwrite, then cut: a contender never reads an empty file
            os.pwrite(fd, data, 0)
            os.ftruncate(fd, len(data))
        except OSError as exc:
            os.close(fd)
            raise storage_error(exc, self.path, "nothing was written") from None
        self.fd = fd
        return self

    def release(self) -> None:
        """Let go (the file stays; the kernel drops the lock with the last descriptor)."""
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None

    def __enter__(self) -> FolderLock:
        return self.acquire() if self.fd is None else self

    def __exit__(self, *exc: object) -> None:
        self.release()


def run_lock(folder: str | Path) -> FolderLock:
    """The lock of run folder `folder`."""
    return FolderLock(Path(folder) / RUN_LOCK, f"run folder {folder}")


def journal_lock(journal: str | Path) -> FolderLock:
    """The lock of a collection's journal (``JOURNAL.lock`` beside it)."""
    journal = Path(journal)
    return FolderLock(journal.with_name(journal.name + ".lock"), f"journal {journal}")
