"""Executors: how a real system (the user's robot and its sensors) executes one policy.

A task whose rollouts happen on hardware (a `icpi.tasks.real.RealTask`: `roll-gc-real`, a
lab's own) hands each policy to an executor and gets back the states it observed. What a
state is, the task declares (`RealTask.state_spec`, a :class:`StateSpec`): `Task.state_dim`
coordinates in `Task.cost_unit`, named by the spec's short names, optionally inside a box
(`roll-gc-real`: 2 pixels (u, v) inside its camera's image; examples/throw's
``throw-gc-real``: 1 coordinate, the ball's distance in metres, between 0 and 60 m). Every
answer is checked against it. Two kinds of executor, chosen with ``--executor``:

``--executor "COMMAND"`` (:class:`CommandExecutor`)
    For every rollout icpi starts COMMAND (split like a POSIX shell line, run without a
    shell, in the current directory), writes one JSON object to its stdin and closes it::

        {"task": "roll-gc-real", "theta": [0.1, 0.3, 0.8],
         "names": ["angle", "distance", "duration"], "units": ["rad", "m", "s"],
         "goal": [412.0, 188.5]}

    ``task`` names the task (one command may serve several), ``theta`` is the policy to
    execute (clipped to the bounds; ``names`` and ``units`` are its coordinates'), ``goal``
    the episode's goal state (`state_dim` numbers in the task's unit), or null when there is
    none (a hindsight guide: `icpi dataset collect`). The command executes theta and prints
    exactly one JSON object on stdout (logs go to stderr), either

    * ``{"states": [[s_1, ..., s_D], ...]}``: the states it observed, D = `state_dim`
      numbers each, the final one last (`roll-gc-real`: ``[[u, v], ...]``, the ball's tracked
      pixels, the rest one last), optionally with ``"times": [t, ...]``: seconds from the
      start, one per state; or
    * ``{"video": "PATH"}``, for a task that reads videos itself (`RealTask.video_reader`;
      `roll-gc-real`: a video from the top-down camera, in whose every frame icpi tracks the
      ball, `icpi.tasks.real.tracker`, the last frame giving the final state). A task without
      a video reader refuses this answer by name.

    An optional ``"info": {...}`` object is kept with the rollout (up to `MAX_INFO_BYTES` of
    JSON; a larger one is replaced by a note, the execution is kept). The command must exit
    with status 0 within the timeout (``--executor-timeout``, default `DEFAULT_TIMEOUT_S` =
    120 s: a strike, the ball rolling to rest and the camera's processing).

    What a call may leave behind, and what icpi does with it (the one place this is written
    down; docs/real-systems.md says the same for users):

    * *Exit status.* 0 with a valid answer: the execution. Non-zero: the command says it did
      not execute theta (an arm fault, a camera that dropped out); the call is recorded as
      failed and a rerun executes the same policy again. Exit 0 with an answer that is not
      valid: the robot probably moved, so the call's outcome is unknown (below).
    * *Untrusted output.* stdout and stderr are bytes: they are decoded as UTF-8 with every
      invalid byte replaced by U+FFFD (never an error), and quoted with Python's repr in
      messages (one line, at most `_QUOTE` characters). stdout is read up to
      `MAX_REPLY_BYTES`; more stops the command. The answer is parsed as JSON nested at
      most `MAX_JSON_DEPTH` levels, with no number longer than `MAX_NUMBER_CHARS`
      characters (checked before any conversion); NaN and infinities are refused by name.
      Anything else that is not one answer above (unknown keys, a state of another
      dimension, a state outside the task's box, a video that cannot be read) is one
      :class:`ExecutorError` line naming the command and quoting what it returned.
    * *Processes.* The command runs under a guard (`icpi.tasks.real.guard`) in a process
      group of its own. When the command exits, whatever it left running in its group (a
      helper that still holds stdout) gets SIGTERM and, `STOP_GRACE_S` later, SIGKILL, and
      the answer already printed is used. A call that is stopped -- the timeout, Ctrl-C,
      SIGTERM or SIGHUP of icpi -- has its whole group sent SIGTERM and, after
      `STOP_GRACE_S`, SIGKILL; icpi waits for that (so a driver has `STOP_GRACE_S` seconds to
      bring the robot to a safe stop on SIGTERM) and then says what happened. If icpi itself
      is killed (kill -9), the guard sees its watch pipe close and does the same. A command
      that answered but has not exited at the timeout is stopped and its answer kept.

    Every call ends in one of the `CALL_STATES`, carried by the exception that ended it
    (`call_state`): "not started" (the command never ran), "failed" (it exited non-zero),
    "unknown" (it ran, and no usable answer came back: stopped or nonsense) -- or it returned
    an :class:`Execution` ("executed"). The journals of runs (`icpi.experiments.executions`)
    and collections (`icpi.data.hindsight`) record the call's intent before it starts and
    this outcome after it; a call whose outcome is unknown is not executed again without
    asking (``--reexecute-unfinished`` / ``--skip-unfinished``).

``--executor manual`` (:class:`ManualExecutor`)
    icpi prints theta and asks the operator for the final state, its coordinates separated
    by spaces or commas (`roll-gc-real`: the ball's final pixel "u v"), asking again on bad
    input; end of input raises :class:`OperatorStopped`, which stops a run cleanly:
    everything recorded so far is kept and the same command resumes.

Both errors are deliberately not :class:`~icpi.errors.SimulationError`: a run records a
SimulationError as the policy's failed rollout and ends its episode, while a broken executor
says nothing about the policy. They stop the run instead; a rerun resumes at that rollout.
`python -m icpi.tasks.real.executor_sim` is an executor that simulates with `roll-gc`, for trying
the hardware path without hardware (examples/throw has one for ``throw-gc-real``).
"""

from __future__ import annotations

import json
import math
import os
import re
import selectors
import shlex
import shutil
import signal
import subprocess
import sys
import time
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np

from icpi.errors import IcpiError, InputError
from icpi.tasks.real import guard
from icpi.tasks.real.interrupts import Interrupted, interruptible
from icpi.tasks.real.tracker import TrackedVideo, TrackingError

#: seconds a command executor may take for one rollout (``--executor-timeout``)
DEFAULT_TIMEOUT_S = 120.0
#: seconds between SIGTERM and SIGKILL when a call is stopped (or its leftovers are)
STOP_GRACE_S = 5.0
#: the most bytes of stdout read from a command (an answer is far smaller)
MAX_REPLY_BYTES = 4 * 1024 * 1024
#: the most bytes of stderr kept (its end: the last lines say what went wrong)
MAX_STDERR_BYTES = 64 * 1024
#: how deeply an answer's JSON may nest ({"states": [[u, v]]} is 3; "info" may add some)
MAX_JSON_DEPTH = 32
#: the longest number literal accepted in an answer, characters (checked before conversion)
MAX_NUMBER_CHARS = 40
#: the most bytes of JSON an answer's "info" may take in a record
MAX_INFO_BYTES = 64 * 1024
#: the ``--executor`` value that asks the operator instead of running a command
MANUAL = "manual"
#: characters of a command's output or stderr quoted in an error message
_QUOTE = 300
#: seconds icpi reads a pipe that is still open after the command's guard has ended
_DRAIN_S = 1.0
#: seconds between two looks at a running command
_POLL_S = 0.05

#: how an executor call ended: executed (an Execution), or the `ExecutorError.call_state` /
#: `Interrupted.call_state` of the exception that ended it
NOT_STARTED, FAILED, UNKNOWN, EXECUTED = "not started", "failed", "unknown", "executed"
CALL_STATES = (NOT_STARTED, FAILED, UNKNOWN, EXECUTED)


class ExecutorError(IcpiError, RuntimeError):
    """An executor that failed or answered something that is not a valid execution.

    `call_state` says whether the policy may have been executed: "not started", "failed"
    (the executor said it did not execute it: a non-zero exit) or "unknown"."""

    def __init__(self, message: str, call_state: str = UNKNOWN) -> None:
        super().__init__(message)
        self.call_state = call_state

    def __reduce__(self) -> tuple:
        return (type(self), (str(self), self.call_state))


class OperatorStopped(IcpiError):
    """The operator ended the input (end of file) instead of giving an outcome."""

    call_state = FAILED


@dataclass(frozen=True)
class ExecutionRequest:
    """What an executor is asked to execute (sent to a command as JSON)."""

    task: str
    theta: tuple[float, ...]
    names: tuple[str, ...]
    units: tuple[str, ...]
    #: the episode's goal state (`state_dim` coordinates, task units), or None (a hindsight
    #: guide)
    goal: tuple[float, ...] | None

    def as_json(self) -> dict[str, Any]:
        return {
            "task": self.task,
            "theta": [float(v) for v in self.theta],
            "names": list(self.names),
            "units": list(self.units),
            "goal": None if self.goal is None else [float(v) for v in self.goal],
        }


@dataclass
class Execution:
    """What an executor returned: the observed states (T x `state_dim`, task units, final
    last) and metadata."""

    states: np.ndarray
    #: seconds of each state from the start (a video's frame times), or None if not given
    times: np.ndarray | None
    info: dict = field(default_factory=dict)


def _quote(text: str) -> str:
    text = text.strip()
    return repr(text if len(text) <= _QUOTE else text[:_QUOTE] + " ...")


def _clip(text: str) -> str:
    """Text already on one line (a repr), cut to `_QUOTE` characters."""
    return text if len(text) <= _QUOTE else text[:_QUOTE] + " ..."


def _json(value: object) -> str:
    try:
        return json.dumps(value)
    except (TypeError, ValueError):  # pragma: no cover - parsed JSON always dumps
        return repr(value)


def _is_number(v: object) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


#: what reads an executor's ``{"video": PATH}`` answer into states (`RealTask.video_reader`)
VideoReader = Callable[[Path], TrackedVideo]


@dataclass(frozen=True)
class StateSpec:
    """What a real task's state is: `dim` coordinates in `unit`, called `names` in messages,
    optionally inside the box `bounds` -- what its executor's answers (and an operator's
    input) must hold, checked on every one (`RealTask.state_spec`)."""

    dim: int
    unit: str
    #: short names of the coordinates, in messages and the manual prompt ("u", "v"; "x")
    names: tuple[str, ...]
    #: the box every state lies in, (lowest corner, highest corner) in `unit`; None: any
    #: finite state
    bounds: tuple[tuple[float, ...], tuple[float, ...]] | None = None
    #: what the box is, in messages ("the 640x360 image")
    region: str = "the task's states"
    #: what a state is called when the operator is asked for one ("pixel")
    noun: str = "state"

    def __post_init__(self) -> None:
        if isinstance(self.dim, bool) or not isinstance(self.dim, int) or self.dim < 1:
            raise InputError(f"a state has 1 or more coordinates, got dim={self.dim!r}")
        if len(self.names) != self.dim:
            raise InputError(f"a {self.dim}-D state needs {self.dim} names, got {self.names!r}")
        if self.bounds is not None:
            low, high = (np.asarray(c, dtype=float) for c in self.bounds)
            if low.shape != (self.dim,) or high.shape != (self.dim,) or np.any(low >= high):
                raise InputError(
                    f"state bounds must be (low, high) corners of {self.dim} numbers with low < "
                    f"high, got {self.bounds!r}"
                )

    @classmethod
    def pixels(cls, image_size: tuple[int, int], names: tuple[str, str] = ("u", "v")) -> StateSpec:
        """A pixel (u, v) inside a `image_size` = (width, height) image: u in
        [-0.5, width - 0.5], v in [-0.5, height - 0.5] (pixel centres are integers)."""
        width, height = int(image_size[0]), int(image_size[1])
        return cls(2, "px", tuple(names), ((-0.5, -0.5), (width - 0.5, height - 0.5)),
                   f"the {width}x{height} image", "pixel")  # fmt: skip

    @classmethod
    def of(cls, dim: int) -> StateSpec:
        """Any finite state of `dim` coordinates (an executor made without its task's spec)."""
        names = ("x", "y", "z")[:dim] if dim <= 3 else tuple(f"s{i}" for i in range(dim))
        return cls(dim, "", names)

    @property
    def row(self) -> str:
        """One state as a message describes it: "a pair of numbers [u, v]"."""
        count = "a pair of numbers" if self.dim == 2 else f"{self.dim} number(s)"
        return f"{count} [{', '.join(self.names)}]"

    def outside(self, state: np.ndarray) -> str | None:
        """Why `state` lies outside the box (a message's end), or None if it lies inside."""
        if self.bounds is None:
            return None
        low, high = (np.asarray(c, dtype=float) for c in self.bounds)
        if np.all(state >= low) and np.all(state <= high):
            return None
        ranges = ", ".join(f"{n} in [{lo:g}, {hi:g}]" for n, lo, hi in
                           zip(self.names, low, high, strict=True))  # fmt: skip
        return f"lies outside {self.region} ({ranges} {self.unit})".rstrip()

    def check(self, value: object, where: str) -> np.ndarray:
        """`value` as a (T >= 1, dim) array of finite states inside the box; ExecutorError
        naming `where` and the offending entry otherwise."""
        if not isinstance(value, list) or not value:
            raise ExecutorError(
                f"{where}: 'states' must be a non-empty list of states, each {self.row}, "
                f"got {_quote(_json(value))}"
            )
        rows = []
        for i, state in enumerate(value):
            if (
                not isinstance(state, list)
                or len(state) != self.dim
                or not all(map(_is_number, state))
            ):
                raise ExecutorError(
                    f"{where}: states[{i}] must be {self.row}, got {_quote(_json(state))}"
                )
            if not all(math.isfinite(v) for v in state):
                raise ExecutorError(f"{where}: states[{i}] is not finite: {state}")
            rows.append([float(v) for v in state])
        states = np.array(rows)
        for i, state in enumerate(states):
            why = self.outside(state)
            if why is not None:
                raise ExecutorError(f"{where}: states[{i}] = {rows[i]} {why}")
        return states

    def parse(self, text: str) -> np.ndarray:
        """An operator's "s_1 s_2 ..." (spaces or commas) as one state; InputError naming the
        text if it is not `dim` finite numbers inside the box."""
        parts = text.replace(",", " ").split()
        try:
            values = [float(p) for p in parts]
        except ValueError:
            values = []
        if len(values) != self.dim or not all(math.isfinite(v) for v in values):
            wanted = "two numbers" if self.dim == 2 else f"{self.dim} number(s)"
            raise InputError(
                f"{text.strip()!r} is not a {self.noun}: give {wanted} '{' '.join(self.names)}'"
            )
        state = np.array(values)
        why = self.outside(state)
        if why is not None:
            raise InputError(f"{text.strip()!r} {why}")
        return state

    def show(self, state: Sequence[float]) -> str:
        """A state for the operator: "(300.0, 170.0)" (pixels to 0.1, other units to 0.001)."""
        digits = 1 if self.unit == "px" else 3
        return "(" + ", ".join(f"{float(v):.{digits}f}" for v in state) + ")"


def check_times(value: object, count: int, where: str) -> np.ndarray | None:
    """An executor's optional "times": `count` finite, non-decreasing seconds (or None)."""
    if value is None:
        return None
    if (
        not isinstance(value, list)
        or len(value) != count
        or not all(map(_is_number, value))
        or not all(math.isfinite(v) for v in value)
        or any(b < a for a, b in zip(value, value[1:], strict=False))
    ):
        raise ExecutorError(
            f"{where}: 'times' must be {count} finite, non-decreasing seconds (one per state), "
            f"got {_quote(_json(value))}"
        )
    return np.array(value, dtype=float)


# --------------------------------------------------------------- the answer: untrusted bytes

#: a JSON string (possibly unterminated) or a bracket: what `json_depth` counts
_STRUCTURE = re.compile(r'"(?:[^"\\]++|\\.)*+"?|[\[\]{}]', re.DOTALL)


class _TooLong(Exception):
    def __init__(self, literal: str) -> None:
        self.literal = literal


def _bounded_number(convert: type) -> Any:
    def parse(literal: str) -> Any:
        if len(literal) > MAX_NUMBER_CHARS:
            raise _TooLong(literal)
        return convert(literal)

    return parse


def json_depth(text: str, limit: int = MAX_JSON_DEPTH) -> int:
    """How deeply `text` nests arrays and objects (brackets inside strings do not count);
    counting stops above `limit`."""
    depth = deepest = 0
    for match in _STRUCTURE.finditer(text):
        char = match.group()
        if char in "[{":
            depth += 1
            if depth > deepest:
                deepest = depth
                if deepest > limit:
                    break
        elif char in "]}":
            depth -= 1
    return deepest


def decode_output(data: bytes) -> tuple[str, int]:
    """`data` as text (UTF-8, every invalid byte replaced by U+FFFD) and how many bytes
    were replaced."""
    text = data.decode("utf-8", errors="replace")
    replaced = text.count("\ufffd") - data.decode("utf-8", errors="ignore").count("\ufffd")
    return text, replaced


def parse_reply(out: bytes, where: str) -> dict[str, Any]:
    """A command's stdout as one answer object (checked keys), or one ExecutorError line."""
    text, replaced = decode_output(out)
    shown = _quote(text)
    if replaced:
        shown += f" ({replaced} byte(s) that are not UTF-8 shown as U+FFFD)"
    if not text.strip():
        raise ExecutorError(f"{where} printed nothing on stdout (it must print one JSON object)")
    if json_depth(text) > MAX_JSON_DEPTH:
        raise ExecutorError(
            f"{where} printed JSON nested deeper than {MAX_JSON_DEPTH} levels (the most "
            f"accepted): {shown}"
        )
    try:
        reply = json.loads(text, parse_int=_bounded_number(int), parse_float=_bounded_number(float))
    except _TooLong as exc:
        raise ExecutorError(
            f"{where} printed a number of {len(exc.literal)} characters (at most "
            f"{MAX_NUMBER_CHARS} accepted): {_quote(exc.literal)}"
        ) from None
    except (ValueError, RecursionError):
        raise ExecutorError(
            f"{where} printed output that is not one JSON object (print logs to stderr): {shown}"
        ) from None
    if not isinstance(reply, dict):
        raise ExecutorError(f"{where} printed JSON that is not an object: {shown}")
    unknown = sorted(set(reply) - {"states", "times", "video", "info"})
    if unknown:
        raise ExecutorError(
            f'{where} returned unknown keys {_clip(repr(unknown))}; expected {{"states": '
            f'[[u, v], ...]}} or {{"video": "PATH"}} (and optionally "info"): {shown}'
        )
    if ("states" in reply) == ("video" in reply):
        raise ExecutorError(f'{where} must return exactly one of "states" and "video", got {shown}')
    if "times" in reply and "states" not in reply:
        raise ExecutorError(f'{where}: "times" goes with "states", got {shown}')
    if "video" in reply and not (isinstance(reply["video"], str) and reply["video"].strip()):
        raise ExecutorError(f'{where}: "video" must be a file path, got {shown}')
    if "info" in reply and not isinstance(reply["info"], dict):
        raise ExecutorError(f'{where}: "info" must be a JSON object, got {shown}')
    return reply


def bounded_info(info: dict) -> dict:
    """An answer's "info", or a note in its place when its JSON exceeds `MAX_INFO_BYTES`."""
    size = len(json.dumps(info, allow_nan=True))
    if size <= MAX_INFO_BYTES:
        return info
    return {"icpi_note": f"the executor's info ({size} bytes of JSON) exceeded {MAX_INFO_BYTES} "
            "bytes and was not kept"}  # fmt: skip


# ------------------------------------------------------------------------- the processes

_HELD: list[int] = []


@contextmanager
def held_by_executors(fd: int) -> Iterator[None]:
    """While inside, every command executor's guard also holds file descriptor `fd` open,
    until the last process of its call has ended (a run folder's lock: a run resumed at once
    after icpi was killed waits until the old call's processes are gone)."""
    _HELD.append(fd)
    try:
        yield
    finally:
        _HELD.remove(fd)


@dataclass
class CallOutput:
    """What a command call left: its output, exit status and how it ended."""

    stdout: bytes
    stderr: bytes
    #: the command's exit status (128 + N for signal N), None when icpi stopped it
    returncode: int | None
    wall_s: float
    #: how icpi stopped the call, when it did (a sentence), else None
    stopped: str | None = None
    #: why icpi stopped it: "timeout" or "stdout" (more than MAX_REPLY_BYTES)
    reason: str | None = None


def _stop(proc: subprocess.Popen, watch: int | None) -> str:
    """Stop a running call: close the guard's watch pipe (SIGTERM to the group, SIGKILL after
    `STOP_GRACE_S`), wait for it, bounded; another signal meanwhile sends SIGKILL at once.
    Returns what happened, as a sentence."""
    started = time.monotonic()
    pgid = proc.pid
    forced = False
    if watch is not None:
        os.close(watch)
    else:  # pragma: no cover - every call has its watch pipe
        _signal_group(pgid, signal.SIGTERM)
    deadline = started + STOP_GRACE_S + 2.0
    while proc.poll() is None and time.monotonic() < deadline:
        try:
            proc.wait(timeout=_POLL_S)
        except subprocess.TimeoutExpired:
            pass
        except KeyboardInterrupt:  # a second Ctrl-C: no more grace
            forced = True
            _signal_group(pgid, signal.SIGKILL)
    if proc.poll() is None or guard.group_alive(pgid):
        forced = True
        _signal_group(pgid, signal.SIGKILL)
        try:
            proc.wait(timeout=2.0)
        except subprocess.TimeoutExpired:  # pragma: no cover - SIGKILL is not refused
            pass
    seconds = time.monotonic() - started
    if forced or proc.returncode == -signal.SIGKILL:
        return (
            f"its process group did not end within {STOP_GRACE_S:g} s of SIGTERM and was "
            f"killed (SIGKILL); gone after {seconds:.2f} s"
        )
    return f"its process group was sent SIGTERM and was gone after {seconds:.2f} s"


def _signal_group(pgid: int, sig: int) -> None:
    try:
        os.killpg(pgid, sig)
    except (ProcessLookupError, PermissionError):
        pass


def _read(proc: subprocess.Popen, deadline: float) -> tuple[bytes, bytes, str | None]:
    """Read stdout and stderr until both close (or the guard ended and `_DRAIN_S` passed),
    `deadline` passes ("timeout") or stdout exceeds MAX_REPLY_BYTES ("stdout")."""
    out, err = bytearray(), bytearray()
    streams = {proc.stdout.fileno(): out, proc.stderr.fileno(): err}
    with selectors.DefaultSelector() as selector:
        for fd in streams:
            selector.register(fd, selectors.EVENT_READ)
        ended_at = None
        while streams:
            now = time.monotonic()
            if ended_at is None and proc.poll() is not None:
                ended_at = now
            if ended_at is not None and now - ended_at > _DRAIN_S:
                break  # a pipe held open by something the guard could not reach
            if now >= deadline:
                return bytes(out), bytes(err[-MAX_STDERR_BYTES:]), "timeout"
            for key, _ in selector.select(min(_POLL_S, deadline - now)):
                chunk = os.read(key.fd, 65536)
                if not chunk:
                    selector.unregister(key.fd)
                    del streams[key.fd]
                    continue
                buffer = streams[key.fd]
                buffer += chunk
                if buffer is out and len(out) > MAX_REPLY_BYTES:
                    return bytes(out[:MAX_REPLY_BYTES]), bytes(err[-MAX_STDERR_BYTES:]), "stdout"
                if buffer is err and len(err) > 2 * MAX_STDERR_BYTES:
                    del err[:-MAX_STDERR_BYTES]
    return bytes(out), bytes(err[-MAX_STDERR_BYTES:]), None


class Executor(ABC):
    """Executes one policy on a real (or simulated) system and returns the tracked states."""

    #: how the user named it (``--executor``), recorded with the run
    spec: str

    @abstractmethod
    def execute(self, request: ExecutionRequest) -> Execution:
        """Execute `request.theta`; ExecutorError or OperatorStopped if that failed (their
        `call_state` says whether it may have been executed), Interrupted on a signal."""

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.spec!r})"


class CommandExecutor(Executor):
    """Runs a command per rollout: JSON request on stdin, JSON states or video on stdout.

    `state` is what each answer's states must be (the task's `StateSpec`; None: any finite
    states of one dimension); `video` reads a ``{"video": PATH}`` answer (None: refused)."""

    def __init__(
        self,
        command: str,
        *,
        timeout_s: float = DEFAULT_TIMEOUT_S,
        state: StateSpec | None = None,
        video: VideoReader | None = None,
    ) -> None:
        try:
            argv = shlex.split(command)
        except ValueError as exc:
            raise InputError(f"--executor {command!r} is not a valid command line: {exc}") from exc
        if not argv:
            raise InputError("--executor needs a command (or 'manual'), got an empty string")
        if shutil.which(argv[0]) is None:
            raise InputError(
                f"--executor {command!r}: program {argv[0]!r} is not found (not on PATH and "
                "not an executable file)"
            )
        if not (isinstance(timeout_s, (int, float)) and math.isfinite(timeout_s) and timeout_s > 0):
            raise InputError(
                f"executor timeout must be a positive number of seconds, got {timeout_s!r}"
            )
        self.spec = command
        self.argv = argv
        self.timeout_s = float(timeout_s)
        self.state = state
        self.video = video

    @property
    def where(self) -> str:
        return f"executor {self.spec!r}"

    def execute(self, request: ExecutionRequest) -> Execution:
        try:
            with interruptible():  # a signal that came before: nothing starts
                output = self.call(json.dumps(request.as_json()).encode() + b"\n", request)
        except Interrupted as exc:
            if exc.call_state is None:
                exc.call_state = NOT_STARTED
                exc.add_note(f"{self.where} was not started for theta {list(request.theta)}")
            raise
        return self.answer(output)

    def call(self, payload: bytes, request: ExecutionRequest | None = None) -> CallOutput:
        """Run the command once under its guard with `payload` on stdin; what it left.
        A signal meanwhile stops the call and is raised again (`Interrupted.call_state`
        "unknown", with a note saying what became of it)."""
        read_end, watch = os.pipe()
        started = time.monotonic()
        try:
            proc = subprocess.Popen(
                [sys.executable, "-I", guard.__file__, str(read_end), repr(STOP_GRACE_S), "--",
                 *self.argv],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                start_new_session=True,  # its own process group, out of the terminal's reach
                pass_fds=(read_end, *_HELD),
            )  # fmt: skip
        except OSError as exc:
            os.close(watch)
            raise ExecutorError(f"{self.where} could not be started: {exc}", NOT_STARTED) from exc
        finally:
            os.close(read_end)
        try:
            try:
                proc.stdin.write(payload)
                proc.stdin.close()
            except BrokenPipeError:  # the command did not read its request
                pass
            out, err, reason = _read(proc, started + self.timeout_s)
            if reason is not None:
                how = _stop(proc, watch)
                watch = None
                return CallOutput(out, err, None, time.monotonic() - started, how, reason)
            proc.wait(timeout=STOP_GRACE_S + 2.0)
            if guard.group_alive(proc.pid):  # leftovers the guard could not see (no /proc)
                _stop(proc, None)
            return CallOutput(out, err, proc.returncode, time.monotonic() - started)
        except BaseException as exc:
            how = "it had ended, its answer was not read"
            if proc.poll() is None or guard.group_alive(proc.pid):
                how = _stop(proc, watch)
                watch = None
            if isinstance(exc, Interrupted):
                exc.call_state = UNKNOWN
                doing = "running" if request is None else f"executing theta {list(request.theta)}"
                exc.add_note(f"{self.where} was {doing} and was stopped: {how}; "
                             "whether the policy was executed is not known")  # fmt: skip
            raise
        finally:
            if watch is not None:
                os.close(watch)
            for stream in (proc.stdout, proc.stderr):
                stream.close()

    def answer(self, output: CallOutput) -> Execution:
        """The execution a call's output describes, or one ExecutorError line (its
        `call_state` says whether theta may have been executed)."""
        where = self.where
        err, _ = decode_output(output.stderr)
        if output.reason == "stdout":
            raise ExecutorError(
                f"{where} printed more than {MAX_REPLY_BYTES} bytes on stdout (the most read) "
                f"and was stopped: {output.stopped}; its stdout began "
                f"{_quote(decode_output(output.stdout)[0])}"
            )
        note = None
        if output.reason == "timeout":
            try:
                reply = parse_reply(output.stdout, where)
            except ExecutorError:
                raise ExecutorError(
                    f"{where} did not answer within {self.timeout_s:g} s and was stopped "
                    f"({output.stopped}; raise the limit with --executor-timeout); its stderr: "
                    f"{_quote(err)}"
                ) from None
            note = (f"answered, then had not exited after {self.timeout_s:g} s: stopped "
                    f"({output.stopped})")  # fmt: skip
        elif output.returncode == guard.CANNOT_START and err.startswith(guard.PREFIX):
            raise ExecutorError(f"{where} could not be started: {_quote(err)}", NOT_STARTED)
        elif output.returncode != 0:
            raise ExecutorError(
                f"{where} exited with status {output.returncode}; its stderr: {_quote(err)}"
                f"; its stdout: {_quote(decode_output(output.stdout)[0])}",
                FAILED,
            )
        else:
            reply = parse_reply(output.stdout, where)
        info: dict[str, Any] = {"executor": self.spec, "executor_wall_s": round(output.wall_s, 3)}
        if note is not None:
            info["executor_note"] = note
        replaced = decode_output(output.stdout)[1]
        if replaced:
            info["executor_stdout_replaced_bytes"] = replaced
        if "info" in reply:
            info["executor_info"] = bounded_info(reply["info"])
        if "states" in reply:
            states = self.spec_for(reply["states"]).check(reply["states"], where)
            times = check_times(reply.get("times"), len(states), where)
            return Execution(states=states, times=times, info=info | {"source": "states"})
        path = Path(reply["video"])
        if self.video is None:
            raise ExecutorError(
                f"{where} returned video {_quote(str(path))}, but this task reads no videos: "
                'answer {"states": [...]} instead'
            )
        try:
            video = self.video(path)
        except (TrackingError, OSError, ValueError) as exc:
            raise ExecutorError(f"{where} returned video {_quote(str(path))}: {exc}") from exc
        where_video = f"{where}, video {_quote(str(path))}"
        states = self.spec_for(video.states.tolist()).check(video.states.tolist(), where_video)
        info |= {
            "source": "video",
            "video": str(path),
            "video_frames": video.frames,
            "video_frames_without_ball": video.missing,
        }
        return Execution(states=states, times=video.times, info=info)

    def spec_for(self, states: object) -> StateSpec:
        """The spec an answer's states are checked against: the task's, else any finite
        states of the first state's dimension."""
        if self.state is not None:
            return self.state
        first = states[0] if isinstance(states, list) and states else None
        return StateSpec.of(len(first) if isinstance(first, list) and first else 1)


class ManualExecutor(Executor):
    """Asks the operator: prints theta, reads the final state (`roll-gc-real`: the ball's
    final pixel "u v") from the input."""

    spec = MANUAL

    def __init__(
        self,
        *,
        input_stream: IO[str] | None = None,
        output_stream: IO[str] | None = None,
        state: StateSpec | None = None,
    ) -> None:
        self.input = input_stream
        self.output = output_stream
        self.state = state

    def _say(self, text: str) -> None:
        stream = self.output if self.output is not None else sys.stdout
        stream.write(text)
        stream.flush()

    def execute(self, request: ExecutionRequest) -> Execution:
        spec = self.state
        if spec is None:
            spec = StateSpec.of(len(request.goal) if request.goal is not None else 2)
        policy = ", ".join(
            f"{n} = {v:.4f} {u}"
            for n, v, u in zip(request.names, request.theta, request.units, strict=True)
        )
        goal = "none" if request.goal is None else spec.show(request.goal)
        self._say(f"execute {request.task}: {policy} (goal {spec.noun} {goal})\n")
        stream = self.input if self.input is not None else sys.stdin
        while True:
            self._say(f"final {spec.noun} '{' '.join(spec.names)}': ")
            try:
                with interruptible():
                    line = stream.readline()
            except Interrupted as exc:
                exc.call_state = UNKNOWN
                exc.add_note(
                    f"the operator was asked to execute theta {list(request.theta)} and gave "
                    "no outcome; whether it was executed is not known"
                )
                raise
            if not line:
                self._say("\n")
                raise OperatorStopped(
                    "end of input: the operator gave no outcome for this policy; nothing "
                    "of it was recorded (run the same command again to resume)"
                )
            try:
                state = spec.parse(line)
            except InputError as exc:
                self._say(f"{exc}; try again\n")
                continue
            return Execution(states=state[None, :], times=None, info={"source": "manual"})


def make_executor(
    spec: str,
    *,
    timeout_s: float = DEFAULT_TIMEOUT_S,
    state: StateSpec | None = None,
    video: VideoReader | None = None,
) -> Executor:
    """The executor named by ``--executor``: "manual" or a command line, for states of
    `state` (the task's) and, for a command, videos read by `video` (None: refused)."""
    if spec.strip() == MANUAL:
        return ManualExecutor(state=state)
    return CommandExecutor(spec, timeout_s=timeout_s, state=state, video=video)


def request_for(
    task_name: str,
    names: Sequence[str],
    units: Sequence[str],
    theta: np.ndarray,
    goal: np.ndarray | None,
) -> ExecutionRequest:
    """The request of one rollout of `theta` (task units) towards `goal` (a state, or None)."""
    return ExecutionRequest(
        task=task_name,
        theta=tuple(float(v) for v in theta),
        names=tuple(names),
        units=tuple(units),
        goal=None if goal is None else tuple(float(v) for v in np.ravel(goal)),
    )
