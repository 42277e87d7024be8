"""Executors: how a real system (the user's robot and camera) executes one policy.

A task whose rollouts happen on hardware (`roll-gc-real`) hands each policy to an executor and
gets back the tracked states. Two kinds, chosen with ``--executor``:

``--executor "COMMAND"`` (:class:`CommandExecutor`)
    For every rollout icpi starts COMMAND (split like a POSIX shell line, run without a
    shell, in the current directory), writes one JSON object to its stdin and closes it::

        {"task": "roll-gc-real", "theta": [0.1, 0.3, 0.8],
         "names": ["angle", "distance", "duration"], "units": ["rad", "m", "s"],
         "goal": [412.0, 188.5]}

    ``goal`` is the episode's goal pixel (u, v), or null when there is none (a hindsight
    guide: `icpi dataset collect`). The command executes theta and prints exactly one JSON
    object on stdout (logs go to stderr), either

    * ``{"states": [[u, v], ...]}``: the ball's tracked pixels, the final (rest) one last,
      optionally with ``"times": [t, ...]``: seconds from the strike, one per state; or
    * ``{"video": "PATH"}``: a video of the execution from the top-down camera; icpi tracks the
      ball in every frame itself (`icpi.tasks.real.tracker`), the last frame giving the final state.

    An optional ``"info": {...}`` object is kept with the rollout. The command must exit with
    status 0 within the timeout (``--executor-timeout``, default `DEFAULT_TIMEOUT_S` = 120 s:
    a strike, the ball rolling to rest and the camera's processing); a timeout (the command is
    killed with its process group), a non-zero exit, output that is not one such JSON object,
    a wrong shape, a pixel outside the image or a non-finite value each raise one
    :class:`ExecutorError` naming the command and what it returned.

``--executor manual`` (:class:`ManualExecutor`)
    icpi prints theta and asks the operator for the ball's final pixel "u v" (also "u,v"),
    asking again on bad input; end of input raises :class:`OperatorStopped`, which stops a
    run cleanly: everything recorded so far is kept and the same command resumes.

Both errors are deliberately not :class:`~icpi.errors.SimulationError`: a run records a
SimulationError as the policy's failed rollout and ends its episode, while a broken executor
says nothing about the policy. They stop the run instead; a rerun resumes at that rollout.
`python -m icpi.tasks.real.executor_sim` is an executor that simulates with `roll-gc`, for trying
the hardware path without hardware.
"""

from __future__ import annotations

import json
import math
import os
import shlex
import shutil
import signal
import subprocess
import sys
import time
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np

from icpi.errors import IcpiError, InputError
from icpi.tasks.real.tracker import BallTracker, TrackingError, track_video

#: seconds a command executor may take for one rollout (``--executor-timeout``)
DEFAULT_TIMEOUT_S = 120.0
#: the ``--executor`` value that asks the operator instead of running a command
MANUAL = "manual"
#: characters of a command's output or stderr quoted in an error message
_QUOTE = 300


class ExecutorError(IcpiError, RuntimeError):
    """An executor that failed or answered something that is not a valid execution."""


class OperatorStopped(IcpiError):
    """The operator ended the input (end of file) instead of giving an outcome."""


@dataclass(frozen=True)
class ExecutionRequest:
    """What an executor is asked to execute (sent to a command as JSON)."""

    task: str
    theta: tuple[float, ...]
    names: tuple[str, ...]
    units: tuple[str, ...]
    #: the episode's goal pixel (u, v), or None (a hindsight guide)
    goal: tuple[float, float] | None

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
    """What an executor returned: tracked states (T x 2 pixels, final last) and metadata."""

    states: np.ndarray
    #: seconds of each state from the start (a video's frame times), or None if not given
    times: np.ndarray | None
    info: dict = field(default_factory=dict)


def _quote(text: str) -> str:
    text = text.strip()
    return repr(text if len(text) <= _QUOTE else text[:_QUOTE] + " ...")


def check_pixels(
    value: object, where: str, image_size: tuple[int, int] | None = None
) -> np.ndarray:
    """`value` as a (T >= 1, 2) array of finite pixels inside the image; ExecutorError naming
    `where` and the offending entry otherwise."""
    if not isinstance(value, list) or not value:
        raise ExecutorError(
            f"{where}: 'states' must be a non-empty list of [u, v] pixel pairs, "
            f"got {_quote(json.dumps(value))}"
        )
    rows = []
    for i, pair in enumerate(value):
        if (
            not isinstance(pair, list)
            or len(pair) != 2
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in pair)
        ):
            raise ExecutorError(
                f"{where}: states[{i}] must be a pair of numbers [u, v], got "
                f"{_quote(json.dumps(pair))}"
            )
        if not all(math.isfinite(v) for v in pair):
            raise ExecutorError(f"{where}: states[{i}] is not finite: {pair}")
        rows.append([float(pair[0]), float(pair[1])])
    states = np.array(rows)
    if image_size is not None:
        width, height = image_size
        outside = (
            (states[:, 0] < -0.5)
            | (states[:, 0] > width - 0.5)
            | (states[:, 1] < -0.5)
            | (states[:, 1] > height - 0.5)
        )
        if np.any(outside):
            i = int(np.argmax(outside))
            raise ExecutorError(
                f"{where}: states[{i}] = {rows[i]} lies outside the {width}x{height} image "
                f"(u in [0, {width - 1}], v in [0, {height - 1}] pixels)"
            )
    return states


def check_times(value: object, count: int, where: str) -> np.ndarray | None:
    """An executor's optional "times": `count` finite, non-decreasing seconds (or None)."""
    if value is None:
        return None
    if (
        not isinstance(value, list)
        or len(value) != count
        or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
        or not all(math.isfinite(v) for v in value)
        or any(b < a for a, b in zip(value, value[1:], strict=False))
    ):
        raise ExecutorError(
            f"{where}: 'times' must be {count} finite, non-decreasing seconds (one per state), "
            f"got {_quote(json.dumps(value))}"
        )
    return np.array(value, dtype=float)


class Executor(ABC):
    """Executes one policy on a real (or simulated) system and returns the tracked states."""

    #: how the user named it (``--executor``), recorded with the run
    spec: str

    @abstractmethod
    def execute(self, request: ExecutionRequest) -> Execution:
        """Execute `request.theta`; ExecutorError or OperatorStopped if that failed."""

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.spec!r})"


class CommandExecutor(Executor):
    """Runs a command per rollout: JSON request on stdin, JSON states or video on stdout."""

    def __init__(
        self,
        command: str,
        *,
        timeout_s: float = DEFAULT_TIMEOUT_S,
        image_size: tuple[int, int] | None = None,
        tracker: BallTracker | None = None,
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
        self.image_size = image_size
        self.tracker = tracker or BallTracker()

    def execute(self, request: ExecutionRequest) -> Execution:
        where = f"executor {self.spec!r}"
        started = time.perf_counter()
        try:
            proc = subprocess.Popen(
                self.argv,
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                text=True,
                start_new_session=True,  # its own process group: a timeout kills it all
            )
        except OSError as exc:
            raise ExecutorError(f"{where} could not be started: {exc}") from exc
        try:
            out, err = proc.communicate(json.dumps(request.as_json()) + "\n", self.timeout_s)
        except subprocess.TimeoutExpired:
            _kill_group(proc)
            out, err = proc.communicate()
            raise ExecutorError(
                f"{where} did not answer within {self.timeout_s:g} s and was killed (raise the "
                f"limit with --executor-timeout); its stderr: {_quote(err or '')}"
            ) from None
        wall = time.perf_counter() - started
        if proc.returncode != 0:
            raise ExecutorError(
                f"{where} exited with status {proc.returncode}; its stderr: {_quote(err or '')}"
                f"; its stdout: {_quote(out or '')}"
            )
        reply = _parse_reply(out, where)
        info: dict[str, Any] = {"executor": self.spec, "executor_wall_s": round(wall, 3)}
        if "info" in reply:
            info["executor_info"] = reply["info"]
        if "states" in reply:
            states = check_pixels(reply["states"], where, self.image_size)
            times = check_times(reply.get("times"), len(states), where)
            return Execution(states=states, times=times, info=info | {"source": "states"})
        path = Path(reply["video"])
        try:
            video = track_video(path, self.tracker)
        except TrackingError as exc:
            raise ExecutorError(f"{where} returned video {str(path)!r}: {exc}") from exc
        states = check_pixels(
            video.states.tolist(), f"{where}, video {str(path)!r}", self.image_size
        )
        info |= {
            "source": "video",
            "video": str(path),
            "video_frames": video.frames,
            "video_frames_without_ball": video.missing,
        }
        return Execution(states=states, times=video.times, info=info)


def _kill_group(proc: subprocess.Popen) -> None:
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        proc.kill()


def _parse_reply(out: str, where: str) -> dict[str, Any]:
    try:
        reply = json.loads(out)
    except json.JSONDecodeError:
        raise ExecutorError(
            f"{where} printed output that is not one JSON object (print logs to stderr): "
            f"{_quote(out)}"
        ) from None
    if not isinstance(reply, dict):
        raise ExecutorError(f"{where} printed JSON that is not an object: {_quote(out)}")
    unknown = sorted(set(reply) - {"states", "times", "video", "info"})
    if unknown:
        raise ExecutorError(
            f'{where} returned unknown keys {unknown}; expected {{"states": [[u, v], ...]}} '
            f'or {{"video": "PATH"}} (and optionally "info"): {_quote(out)}'
        )
    if ("states" in reply) == ("video" in reply):
        raise ExecutorError(
            f'{where} must return exactly one of "states" and "video", got {_quote(out)}'
        )
    if "times" in reply and "states" not in reply:
        raise ExecutorError(f'{where}: "times" goes with "states", got {_quote(out)}')
    if "video" in reply and not (isinstance(reply["video"], str) and reply["video"]):
        raise ExecutorError(f'{where}: "video" must be a file path, got {_quote(out)}')
    if "info" in reply and not isinstance(reply["info"], dict):
        raise ExecutorError(f'{where}: "info" must be a JSON object, got {_quote(out)}')
    return reply


class ManualExecutor(Executor):
    """Asks the operator: prints theta, reads the ball's final pixel "u v" from the input."""

    spec = MANUAL

    def __init__(
        self,
        *,
        input_stream: IO[str] | None = None,
        output_stream: IO[str] | None = None,
        image_size: tuple[int, int] | None = None,
    ) -> None:
        self.input = input_stream
        self.output = output_stream
        self.image_size = image_size

    def _say(self, text: str) -> None:
        stream = self.output if self.output is not None else sys.stdout
        stream.write(text)
        stream.flush()

    def execute(self, request: ExecutionRequest) -> Execution:
        policy = ", ".join(
            f"{n} = {v:.4f} {u}"
            for n, v, u in zip(request.names, request.theta, request.units, strict=True)
        )
        goal = "none" if request.goal is None else f"({request.goal[0]:.1f}, {request.goal[1]:.1f})"
        self._say(f"execute {request.task}: {policy} (goal pixel {goal})\n")
        stream = self.input if self.input is not None else sys.stdin
        while True:
            self._say("final ball pixel 'u v': ")
            line = stream.readline()
            if not line:
                self._say("\n")
                raise OperatorStopped(
                    "end of input: the operator gave no outcome for this policy; nothing "
                    "of it was recorded (run the same command again to resume)"
                )
            try:
                pixel = parse_pixel(line, self.image_size)
            except InputError as exc:
                self._say(f"{exc}; try again\n")
                continue
            return Execution(states=pixel[None, :], times=None, info={"source": "manual"})


def parse_pixel(text: str, image_size: tuple[int, int] | None = None) -> np.ndarray:
    """ "u v" or "u,v" -> array([u, v]); InputError naming the text if it is not two finite
    numbers inside the image."""
    parts = text.replace(",", " ").split()
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = []
    if len(values) != 2 or not all(math.isfinite(v) for v in values):
        raise InputError(f"{text.strip()!r} is not a pixel: give two numbers 'u v'")
    pixel = np.array(values)
    if image_size is not None:
        width, height = image_size
        if not (-0.5 <= pixel[0] <= width - 0.5 and -0.5 <= pixel[1] <= height - 0.5):
            raise InputError(
                f"{text.strip()!r} lies outside the {width}x{height} image (u in "
                f"[0, {width - 1}], v in [0, {height - 1}])"
            )
    return pixel


def make_executor(
    spec: str,
    *,
    timeout_s: float = DEFAULT_TIMEOUT_S,
    image_size: tuple[int, int] | None = None,
    tracker: BallTracker | None = None,
) -> Executor:
    """The executor named by ``--executor``: "manual" or a command line."""
    if spec.strip() == MANUAL:
        return ManualExecutor(image_size=image_size)
    return CommandExecutor(spec, timeout_s=timeout_s, image_size=image_size, tracker=tracker)


def request_for(
    task_name: str,
    names: Sequence[str],
    units: Sequence[str],
    theta: np.ndarray,
    goal: np.ndarray | None,
) -> ExecutionRequest:
    """The request of one rollout of `theta` (task units) towards `goal` (pixels or None)."""
    return ExecutionRequest(
        task=task_name,
        theta=tuple(float(v) for v in theta),
        names=tuple(names),
        units=tuple(units),
        goal=None if goal is None else (float(goal[0]), float(goal[1])),
    )
