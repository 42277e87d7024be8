"""Executor output is untrusted input, and an executor never outlives icpi.

Arbitrary bytes on stdout and stderr (hypothesis, on the parser and through a real process),
the outputs that crashed icpi after the robot moved (a non-UTF-8 byte, a 401-digit pixel,
100,000 nested brackets), an executor that answered but left a child holding stdout, one that
answered and never exited, one that floods stdout; and icpi stopped by SIGINT, SIGTERM,
SIGHUP or SIGKILL while an executor (and a child of it) runs: both end, and what happened is
said. Timings are printed, never asserted (the machine is shared)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from icpi.tasks.real import executor as ex
from icpi.tasks.real.executor import (
    FAILED,
    MAX_JSON_DEPTH,
    NOT_STARTED,
    UNKNOWN,
    CallOutput,
    CommandExecutor,
    ExecutorError,
    request_for,
)
from icpi.tasks.real.interrupts import (
    Interrupted,
    deferred_interrupts,
    handle_signals,
    interruptible,
)
from icpi.tasks.roll import IMAGE_SIZE
from icpi.tasks.trajectory import POLICY_SPACE

#: roll-gc-real's states: pixels of its camera's image
PIXELS = ex.StateSpec.pixels(IMAGE_SIZE)

THETA = np.array([0.1, 0.3, 0.9])
REQUEST = request_for("roll-gc-real", POLICY_SPACE.names, POLICY_SPACE.units, THETA, None)
EXECUTOR = CommandExecutor(sys.executable, state=PIXELS)


def script(tmp_path: Path, body: str, name: str = "executor.py") -> str:
    path = tmp_path / name
    path.write_text(textwrap.dedent(body))
    return f"{sys.executable} {path}"


def alive(pid: int) -> bool:
    """Running (not gone, not a zombie)."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as fh:
            stat = fh.read()
    except FileNotFoundError:
        return False
    return stat[stat.rfind(b")") + 2 :][:1] not in (b"Z", b"X")


def wait_gone(pids: list[int], limit_s: float = 30.0) -> float:
    """Seconds until every pid is gone (fails the test after `limit_s`: they never end)."""
    started = time.monotonic()
    while any(alive(p) for p in pids):
        assert time.monotonic() - started < limit_s, f"still running: {pids}"
        time.sleep(0.01)
    return time.monotonic() - started


# ------------------------------------------------------------------- arbitrary bytes


def _json_values():
    scalars = st.one_of(
        st.none(),
        st.booleans(),
        st.integers(min_value=-(10**60), max_value=10**60),
        st.floats(allow_nan=True, allow_infinity=True),
        st.text(max_size=20),
    )
    return st.recursive(
        scalars,
        lambda inner: st.one_of(
            st.lists(inner, max_size=4),
            st.dictionaries(
                st.sampled_from(["states", "times", "video", "info", "x"]), inner, max_size=4
            ),
        ),
        max_leaves=20,
    )


def _stdout():
    answers = st.builds(
        lambda value, cut, noise: (json.dumps(value).encode() + noise)[: cut or None],
        _json_values(),
        st.integers(min_value=0, max_value=200),
        st.binary(max_size=8),
    )
    return st.one_of(st.binary(max_size=2000), answers)


@settings(max_examples=600, suppress_health_check=[HealthCheck.too_slow])
@given(stdout=_stdout(), stderr=st.binary(max_size=500), code=st.sampled_from([0, 0, 1, 127]))
def test_arbitrary_output_is_an_execution_or_one_executor_error(stdout, stderr, code):
    output = CallOutput(stdout, stderr, code, 0.1)
    try:
        execution = EXECUTOR.answer(output)
    except ExecutorError as exc:
        message = str(exc)
        assert "\n" not in message and "\r" not in message
        assert exc.call_state in (NOT_STARTED, FAILED, UNKNOWN)
        assert len(message) < 2000
    else:
        assert execution.states.ndim == 2 and np.all(np.isfinite(execution.states))


@settings(max_examples=25, suppress_health_check=[HealthCheck.too_slow])
@given(stdout=_stdout(), stderr=st.binary(max_size=300))
def test_arbitrary_bytes_from_a_real_process(tmp_path_factory, stdout, stderr):
    folder = tmp_path_factory.mktemp("bytes")
    (folder / "out.bin").write_bytes(stdout)
    (folder / "err.bin").write_bytes(stderr)
    command = script(
        folder,
        f"""
        import sys
        sys.stdin.read()
        sys.stdout.buffer.write(open({str(folder / "out.bin")!r}, "rb").read())
        sys.stderr.buffer.write(open({str(folder / "err.bin")!r}, "rb").read())
        """,
    )
    try:
        CommandExecutor(command, state=PIXELS, timeout_s=60).execute(REQUEST)
    except ExecutorError as exc:
        assert "\n" not in str(exc)


# --------------------------------------------------------- what crashed icpi after a move

HOSTILE = {
    "non-UTF-8 on stdout": (
        "sys.stdout.buffer.write(b'\\xff\\xfe{not json')",
        "not one JSON object.*2 byte\\(s\\) that are not UTF-8 shown as U\\+FFFD",
    ),
    "a 401-digit pixel": (
        "print('{\"states\": [[' + '9' * 401 + ', 2]]}')",
        "a number of 401 characters \\(at most 40 accepted\\)",
    ),
    "100,000 nested brackets": (
        "print('[' * 100000)",
        f"nested deeper than {MAX_JSON_DEPTH} levels",
    ),
    "deep nesting inside info": (
        "print('{\"states\": [[1, 2]], \"info\": ' + '[' * 5000 + ']' * 5000 + '}')",
        f"nested deeper than {MAX_JSON_DEPTH} levels",
    ),
    "a huge exponent": (
        "print('{\"states\": [[1e999999, 2]]}')",
        "states\\[0\\] is not finite",
    ),
}


@pytest.mark.parametrize("case", sorted(HOSTILE))
def test_hostile_output_is_one_line_and_says_the_robot_may_have_moved(tmp_path, case):
    body, message = HOSTILE[case]
    command = script(tmp_path, f"import sys\nsys.stdin.read()\n{body}\n")
    with pytest.raises(ExecutorError, match=message) as caught:
        CommandExecutor(command, state=PIXELS).execute(REQUEST)
    assert "\n" not in str(caught.value) and caught.value.call_state == UNKNOWN


def test_non_utf8_bytes_are_replaced_and_a_valid_answer_is_kept(tmp_path):
    command = script(
        tmp_path,
        """
        import sys
        sys.stdin.read()
        sys.stderr.buffer.write(b"camera \\xff\\xfe warm")
        sys.stdout.buffer.write(b'{"states": [[10, 20]], "info": {"label": "\\xffok"}}')
        """,
    )
    execution = CommandExecutor(command, state=PIXELS).execute(REQUEST)
    assert execution.info["executor_info"] == {"label": "\ufffdok"}
    assert execution.info["executor_stdout_replaced_bytes"] == 1
    np.testing.assert_array_equal(execution.states, [[10.0, 20.0]])


def test_a_nonzero_exit_says_the_executor_did_not_execute(tmp_path):
    command = script(tmp_path, "import sys\nsys.stdin.read()\nsys.stderr.write('\\xe9\\n')\n"
                     "sys.exit(5)\n")  # fmt: skip
    with pytest.raises(ExecutorError, match="exited with status 5") as caught:
        CommandExecutor(command).execute(REQUEST)
    assert caught.value.call_state == FAILED


def test_an_oversized_info_is_replaced_by_a_note_and_the_execution_kept(tmp_path):
    command = script(
        tmp_path,
        """
        import json, sys
        sys.stdin.read()
        print(json.dumps({"states": [[1, 2]], "info": {"frames": ["x" * 100] * 2000}}))
        """,
    )
    execution = CommandExecutor(command).execute(REQUEST)
    assert "exceeded" in execution.info["executor_info"]["icpi_note"]


def test_a_flood_on_stdout_is_stopped(tmp_path, monkeypatch):
    monkeypatch.setattr(ex, "MAX_REPLY_BYTES", 100_000)
    command = script(
        tmp_path,
        """
        import sys
        sys.stdin.read()
        while True:
            sys.stdout.write("[" * 4096)
        """,
    )
    with pytest.raises(ExecutorError, match="more than 100000 bytes on stdout.*was stopped"):
        CommandExecutor(command, timeout_s=60).execute(REQUEST)


# ------------------------------------------------------------------- processes


def test_an_answer_left_with_a_child_holding_stdout_is_used_and_the_child_stopped(tmp_path):
    pids = tmp_path / "child.pid"
    command = script(
        tmp_path,
        f"""
        import json, subprocess, sys
        sys.stdin.read()
        print(json.dumps({{"states": [[10, 20]]}}), flush=True)
        child = subprocess.Popen(["sleep", "60"])  # inherits stdout and never closes it
        open({str(pids)!r}, "w").write(str(child.pid))
        """,
    )
    started = time.monotonic()
    execution = CommandExecutor(command, timeout_s=30).execute(REQUEST)
    print(f"answered with a child holding stdout: {time.monotonic() - started:.2f} s")
    np.testing.assert_array_equal(execution.states, [[10.0, 20.0]])
    assert "executor_note" not in execution.info
    assert not alive(int(pids.read_text()))  # the call left nothing running


def test_an_answer_whose_executor_never_exits_is_kept_at_the_timeout(tmp_path):
    command = script(
        tmp_path,
        """
        import json, sys, time
        sys.stdin.read()
        print(json.dumps({"states": [[10, 20]]}), flush=True)
        time.sleep(60)
        """,
    )
    execution = CommandExecutor(command, timeout_s=2).execute(REQUEST)
    assert "answered, then had not exited after 2 s: stopped" in execution.info["executor_note"]
    np.testing.assert_array_equal(execution.states, [[10.0, 20.0]])


def test_a_command_that_ignores_sigterm_is_killed_after_the_grace(tmp_path, monkeypatch):
    monkeypatch.setattr(ex, "STOP_GRACE_S", 1.0)
    command = script(
        tmp_path,
        """
        import signal, sys, time
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        sys.stdin.read()
        time.sleep(60)
        """,
    )
    with pytest.raises(ExecutorError, match="did not end within 1 s of SIGTERM and was killed"):
        CommandExecutor(command, timeout_s=1).execute(REQUEST)


PARENT = textwrap.dedent(
    """
    import sys
    import numpy as np
    from icpi.tasks.real.executor import CommandExecutor, request_for
    from icpi.tasks.real.interrupts import handle_signals
    from icpi.tasks.trajectory import POLICY_SPACE
    request = request_for("roll-gc-real", POLICY_SPACE.names, POLICY_SPACE.units,
                          np.array([0.1, 0.3, 0.9]), None)
    with handle_signals():
        try:
            CommandExecutor(sys.argv[1], timeout_s=100).execute(request)
        except KeyboardInterrupt as exc:
            print(exc.call_state, "|", " ".join(exc.__notes__), flush=True)
            sys.exit(exc.exit_code)
    """
)


@pytest.mark.parametrize("sig", ["SIGINT", "SIGTERM", "SIGHUP", "SIGKILL"])
def test_the_executor_and_its_children_end_with_icpi_on_every_signal(tmp_path, sig):
    pids = tmp_path / "pids"
    command = script(
        tmp_path,
        f"""
        import os, subprocess, sys, time
        sys.stdin.read()
        child = subprocess.Popen(["sleep", "120"])
        open({str(pids)!r}, "w").write(f"{{os.getpid()}} {{child.pid}}")
        time.sleep(120)
        """,
    )
    parent = subprocess.Popen(
        [sys.executable, "-c", PARENT, command], stdout=subprocess.PIPE, text=True
    )
    while not (pids.exists() and pids.read_text().count(" ") == 1):
        assert parent.poll() is None, parent.stdout.read()
        time.sleep(0.02)
    executor, child = map(int, pids.read_text().split())
    sent = time.monotonic()
    parent.send_signal(getattr(signal, sig))
    out, _ = parent.communicate(timeout=60)
    icpi_s = time.monotonic() - sent
    gone_s = wait_gone([executor, child]) + icpi_s
    print(f"{sig}: icpi exited after {icpi_s:.2f} s, executor and child gone after {gone_s:.2f} s")
    number = getattr(signal, sig)
    if sig == "SIGKILL":
        assert parent.returncode == -number
    else:
        assert parent.returncode == 128 + number
        assert out.startswith("unknown |") and "was stopped" in out
        assert "whether the policy was executed is not known" in out


# ----------------------------------------------------------------- deferred signals


def test_a_signal_in_a_deferred_section_waits_for_its_end():
    reached = []
    with handle_signals(), pytest.raises(Interrupted) as caught:
        with deferred_interrupts():
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(0.05)
            reached.append("after the signal")  # the section goes on
    assert reached == ["after the signal"] and caught.value.exit_code == 143


def test_interruptible_raises_a_noted_signal_before_anything_starts():
    started = []
    with handle_signals(), pytest.raises(Interrupted) as caught:
        with deferred_interrupts():
            os.kill(os.getpid(), signal.SIGHUP)
            time.sleep(0.05)
            with interruptible():
                started.append("the executor")
    assert started == [] and caught.value.signum == signal.SIGHUP


def test_an_interrupted_call_that_had_not_started_says_so(tmp_path):
    command = script(tmp_path, "print('never')\n")
    with handle_signals(), pytest.raises(Interrupted) as caught:
        with deferred_interrupts():
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.05)
            CommandExecutor(command).execute(REQUEST)
    assert caught.value.call_state == NOT_STARTED
    assert "was not started" in " ".join(caught.value.__notes__)
