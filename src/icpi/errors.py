"""The one error root of icpi, and its two kinds.

Every error icpi raises on purpose is an :class:`IcpiError`; the command line catches this
one type and prints its message on one line, so anything else (a bug) still shows its
traceback. Each layer subclasses one of the kinds below (e.g. ``TaskError``,
``DatasetError``, ``MethodError``, ``LLMError``, ``StoreError``).

* :class:`InputError` -- a value, name or file that icpi refuses: the message names the bad
  value and what would be accepted. Also a ``ValueError``.
* :class:`SimulationError` -- a rollout whose result cannot be trusted (a MuJoCo warning, a
  diverged or stalled simulation, an executor that returned nonsense). Also a
  ``RuntimeError``.

Errors that are neither (a language-model endpoint that is down, a resumed run that does not
reproduce its records) subclass :class:`IcpiError` directly.

A file that cannot be written (a full disk, a read-only file system, no permission) is a
:class:`StorageError` (`storage_error`): one line naming the path, the reason and what was
kept. `write_atomically` writes a file whole or not at all (a temporary file beside it,
fsynced, then renamed; removed again when anything fails).
"""

from __future__ import annotations

import errno
import os
import uuid
from collections.abc import Callable
from pathlib import Path
from typing import IO


class IcpiError(Exception):
    """Root of every error icpi raises on purpose."""


class InputError(IcpiError, ValueError):
    """Bad input (a value, a name, a file); the message names it and what is accepted."""


class SimulationError(IcpiError, RuntimeError):
    """A rollout that cannot be trusted (MuJoCo warning, divergence, puck never at rest)."""


class StorageError(IcpiError):
    """A file that could not be written: the message names it, why, and what was kept."""


#: the reasons a write fails that a user can act on, as messages say them
_REASONS = {
    errno.ENOSPC: "no space left on the device (ENOSPC)",
    errno.EDQUOT: "the disk quota is exceeded (EDQUOT)",
    errno.EROFS: "the file system is read-only (EROFS)",
    errno.EACCES: "permission denied (EACCES)",
    errno.EPERM: "operation not permitted (EPERM)",
    errno.ENOTDIR: "a part of the path is a file, not a folder (ENOTDIR)",
    errno.EISDIR: "it is a folder (EISDIR)",
    errno.ENAMETOOLONG: "the name is too long (ENAMETOOLONG)",
    errno.EIO: "an input/output error of the device (EIO)",
}


def storage_error(exc: OSError, path: str | os.PathLike, kept: str) -> StorageError:
    """`exc`, raised while writing `path`, as one line saying why and what was `kept`."""
    code = exc.errno
    reason = _REASONS.get(code) if code is not None else None
    if reason is None:
        name = errno.errorcode.get(code, "") if code is not None else ""
        reason = f"{exc.strerror or exc}" + (f" ({name})" if name else "")
    return StorageError(f"cannot write {path}: {reason}; {kept}")


def write_atomically(
    path: str | os.PathLike, content: str | bytes | Callable[[IO[bytes]], None], *, kept: str
) -> Path:
    """Write `path` whole or not at all: `content` (text as UTF-8, bytes, or a function that
    writes into the open binary file) goes to a temporary file beside it, is fsynced and
    renamed over `path`. Any failure removes the temporary file; an OSError becomes a
    `StorageError` saying what was `kept`."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{uuid.uuid4().hex[:8]}.tmp")
    try:
        with open(tmp, "wb") as fh:
            if callable(content):
                content(fh)
            else:
                fh.write(content.encode("utf-8") if isinstance(content, str) else content)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        _remove(tmp)
        raise storage_error(exc, path, kept) from None
    except BaseException:
        _remove(tmp)
        raise
    return path


def _remove(path: Path) -> None:
    try:
        path.unlink(missing_ok=True)
    except OSError:  # pragma: no cover - a read-only folder never got the file
        pass
