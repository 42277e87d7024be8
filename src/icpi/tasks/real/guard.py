"""The guard between icpi and an executor command: nothing of a call outlives icpi.

icpi starts every executor command (`icpi.tasks.real.executor.CommandExecutor`) through this
small program, run by its path with icpi's Python in isolated mode (``-I``; standard library
only, so it starts in milliseconds)::

    python -I guard.py WATCH_FD GRACE_S -- COMMAND [ARGS...]

icpi starts the guard in a new session, so the guard leads a process group that COMMAND and
everything it starts join, and a terminal's Ctrl-C reaches icpi alone: icpi decides what
happens to a call. The guard runs COMMAND with icpi's pipes as its stdin, stdout and stderr,
then waits for the first of:

* COMMAND exits. Whatever it left running in the group (a helper holding stdout, say) is sent
  SIGTERM and, after GRACE_S seconds, SIGKILL; the guard then exits with COMMAND's status
  (128 + N when signal N ended it). One call leaves nothing running.
* End of file on WATCH_FD, the read end of a pipe whose only write end icpi holds: icpi is
  gone, however it died (kill -9 included), or it closed the pipe to stop the call (Ctrl-C,
  SIGTERM, SIGHUP, a timeout). The guard sends the group SIGTERM, waits up to GRACE_S seconds
  for COMMAND and what it started to end, and sends whatever is left SIGKILL (itself
  included); it exits with `STOPPED` when nothing was left.

The guard itself notes SIGINT, SIGTERM and SIGHUP and goes on waiting, so that a signal to the
whole group gives COMMAND its grace to stop the robot safely. Any descriptor icpi passes
beyond WATCH_FD (a run folder's lock) is held by the guard alone and released by the kernel
when the guard ends: after the last process of the call.

Platform limits. POSIX only (process groups, sessions). On Linux the guard is the subreaper
of COMMAND's descendants (PR_SET_CHILD_SUBREAPER: orphans are reaped, not left as zombies),
reads the group's members from /proc (zombies excluded), and COMMAND gets SIGTERM if the
guard itself is killed (PR_SET_PDEATHSIG; what COMMAND started does not). Elsewhere leftovers
of a finished command are sent SIGTERM and icpi sends the group SIGKILL after GRACE_S. A
process that leaves the group (``setsid``) is beyond reach, as it is for any shell.
"""

from __future__ import annotations

import os
import select
import signal
import subprocess
import sys
import time

#: exit status of the guard when COMMAND could not be started (stderr starts with `PREFIX`)
CANNOT_START = 127
#: exit status of the guard when it stopped the call and everything ended within the grace
#: (else it ends by SIGKILL with the rest of the group)
STOPPED = 128 + signal.SIGTERM
#: how the guard's own messages on stderr start
PREFIX = "icpi executor guard:"
#: seconds between two looks at the command and the watch pipe
POLL_S = 0.02

_PR_SET_PDEATHSIG = 1
_PR_SET_CHILD_SUBREAPER = 36


def group_members(pgid: int) -> list[int] | None:
    """The live (not zombie) processes of process group `pgid`, from /proc; None where there
    is no /proc to read."""
    if not os.path.isdir("/proc/self"):
        return None
    found = []
    for name in os.listdir("/proc"):
        if not name.isdigit():
            continue
        try:
            with open(f"/proc/{name}/stat", "rb") as fh:
                stat = fh.read()
        except OSError:
            continue
        # "pid (comm) state ppid pgrp ...": comm may hold spaces and parentheses
        fields = stat[stat.rfind(b")") + 2 :].split()
        if len(fields) > 2 and int(fields[2]) == pgid and fields[0] not in (b"Z", b"X"):
            found.append(int(name))
    return found


def group_alive(pgid: int, exclude: tuple[int, ...] = ()) -> bool:
    """Whether process group `pgid` holds a live process other than those in `exclude`
    (without /proc: whether any process of the group exists, `exclude` ignored)."""
    members = group_members(pgid)
    if members is not None:
        return any(pid not in exclude for pid in members)
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # pragma: no cover - a member we may not signal still exists
        return True
    return True


def _libc_prctl() -> object | None:
    """Linux prctl(2) through ctypes, or None (elsewhere, or without a C library)."""
    if not sys.platform.startswith("linux"):
        return None
    try:
        import ctypes

        return ctypes.CDLL(None, use_errno=True).prctl
    except (OSError, AttributeError):  # pragma: no cover - no libc prctl
        return None


_PRCTL = None


def _prctl(option: int, value: int) -> None:
    """prctl(option, value), best effort."""
    if _PRCTL is not None:
        _PRCTL(option, value, 0, 0, 0)


def _die_with_guard() -> None:
    """In COMMAND before exec: SIGTERM when the guard dies (Linux)."""
    _prctl(_PR_SET_PDEATHSIG, int(signal.SIGTERM))


def _reap(child: int) -> int | None:
    """Reap every ended child (COMMAND and orphans handed to us); COMMAND's exit status
    (shell convention) once it has ended, else None."""
    status = None
    while True:
        try:
            pid, raw = os.waitpid(-1, os.WNOHANG)
        except ChildProcessError:
            return status
        if pid == 0:
            return status
        if pid == child:
            code = os.waitstatus_to_exitcode(raw)
            status = code if code >= 0 else 128 - code


def _wait_group(pgid: int, child: int, deadline: float) -> int | None:
    """Reap until only the guard is left in the group or `deadline` passes; COMMAND's status
    if it ended meanwhile."""
    status = None
    me = (os.getpid(),)
    while True:
        ended = _reap(child)
        status = ended if ended is not None else status
        alive = group_members(pgid)
        if alive is not None and not any(p not in me for p in alive):
            return status
        if time.monotonic() >= deadline:
            return status
        time.sleep(POLL_S)


def main(argv: list[str]) -> int:
    if len(argv) < 5 or argv[3] != "--":
        sys.stderr.write(f"{PREFIX} usage: guard.py WATCH_FD GRACE_S -- COMMAND [ARGS...]\n")
        return CANNOT_START
    watch, grace, command = int(argv[1]), float(argv[2]), argv[4:]
    pgid = os.getpgrp()
    global _PRCTL
    _PRCTL = _libc_prctl()
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, lambda signum, frame: None)  # noted; reset to default in COMMAND
    _prctl(_PR_SET_CHILD_SUBREAPER, 1)
    try:
        # close_fds (the default): COMMAND gets neither WATCH_FD nor what icpi passed beside it
        child = subprocess.Popen(command, preexec_fn=_die_with_guard)
    except OSError as exc:
        sys.stderr.write(f"{PREFIX} cannot start {command[0]!r}: {exc}\n")
        return CANNOT_START
    status = None
    while status is None:
        status = _reap(child.pid)
        if status is not None:
            break
        ready, _, _ = select.select([watch], [], [], POLL_S)
        if ready:
            try:
                data = os.read(watch, 64)
            except OSError:
                data = b""
            if not data:  # icpi is gone, or it stops the call
                os.killpg(pgid, signal.SIGTERM)
                _wait_group(pgid, child.pid, time.monotonic() + grace)
                if group_members(pgid) is None or group_alive(pgid, exclude=(os.getpid(),)):
                    os.killpg(pgid, signal.SIGKILL)  # the guard included
                return STOPPED
    child.returncode = status
    # COMMAND has ended: stop what it left in the group
    if group_members(pgid) is None:
        os.killpg(pgid, signal.SIGTERM)  # no /proc: icpi sends SIGKILL after the grace
    elif group_alive(pgid, exclude=(os.getpid(),)):
        os.killpg(pgid, signal.SIGTERM)
        _wait_group(pgid, child.pid, time.monotonic() + grace)
        for pid in group_members(pgid) or []:
            if pid != os.getpid():
                try:
                    os.kill(pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
        _wait_group(pgid, child.pid, time.monotonic() + 1.0)
    return status


if __name__ == "__main__":
    sys.exit(main(sys.argv))
