"""Executors of real systems: a real subprocess that simulates with roll-gc (states and video),
malformed replies, timeouts, and a manual operator driven by scripted input."""

from __future__ import annotations

import io
import json
import sys
import textwrap
import time
from functools import partial
from pathlib import Path

import numpy as np
import pytest

import icpi.tasks
from icpi.errors import InputError
from icpi.tasks.real.executor import (
    CommandExecutor,
    ExecutorError,
    ManualExecutor,
    OperatorStopped,
    StateSpec,
    make_executor,
    request_for,
)
from icpi.tasks.real.roll_real import RollRealTask
from icpi.tasks.real.tracker import BallTracker, track_video
from icpi.tasks.roll import IMAGE_SIZE
from icpi.tasks.trajectory import POLICY_SPACE

SIM = f"{sys.executable} -m icpi.tasks.real.executor_sim"
THETA = np.array([0.1, 0.3, 0.9])
#: roll-gc-real's states: pixels of its camera's image
PIXELS = StateSpec.pixels(IMAGE_SIZE)


def request(goal=(300.0, 170.0)):
    goal = None if goal is None else np.array(goal)
    return request_for("roll-gc-real", POLICY_SPACE.names, POLICY_SPACE.units, THETA, goal)


def script(tmp_path: Path, body: str, name: str = "executor.py") -> str:
    """A small executor program; returns its command line."""
    path = tmp_path / name
    path.write_text(textwrap.dedent(body))
    return f"{sys.executable} {path}"


@pytest.fixture(scope="module")
def twin_final() -> np.ndarray:
    """The final pixel of THETA on the simulated twin, in this process."""
    return icpi.tasks.make("roll-gc").instance(None).rollout(THETA).states[-1]


def test_subprocess_executor_returns_the_twins_states(twin_final: np.ndarray) -> None:
    executor = CommandExecutor(SIM, state=PIXELS)
    execution = executor.execute(request())
    np.testing.assert_array_equal(execution.states[-1], twin_final)
    assert execution.info["source"] == "states" and execution.times is None
    assert execution.info["executor"] == SIM


def test_video_from_rendered_frames_is_tracked_by_icpi(
    tmp_path: Path, twin_final: np.ndarray
) -> None:
    # the real task's executor tracks videos with the twin camera's tracker
    executor = RollRealTask().attach(f"{SIM} --video {tmp_path / 'videos'} --fps 5")
    execution = executor.execute(request())
    assert execution.info["source"] == "video"
    assert Path(execution.info["video"]).is_file()
    assert execution.info["video_frames"] == len(execution.states)
    # the last frame is the ball at rest: icpi's tracking of the lossless video gives the pixel
    # the twin tracks in its own rendered frame
    np.testing.assert_allclose(execution.states[-1], twin_final, atol=0.05)
    np.testing.assert_allclose(np.diff(execution.times), 0.2)
    assert np.all(np.diff(execution.states[:, 0]) >= -0.2)  # rolls away from the robot


BAD_REPLIES = {
    "not json": ("print('ball at 3 4')", "not one JSON object"),
    "json list": ("print('[1, 2]')", "JSON that is not an object"),
    "both keys": ("print(json.dumps({'states': [[1, 2]], 'video': 'x.mp4'}))", "exactly one"),
    "unknown key": ("print(json.dumps({'state': [[1, 2]]}))", "unknown keys \\['state'\\]"),
    "empty states": ("print(json.dumps({'states': []}))", "non-empty list"),
    "wrong shape": ("print(json.dumps({'states': [[1, 2, 3]]}))", "states\\[0\\] must be a pair"),
    "a string": ("print(json.dumps({'states': [['1', 2]]}))", "states\\[0\\] must be a pair"),
    "not finite": ("print('{\"states\": [[1, 2], [NaN, 3]]}')", "states\\[1\\] is not finite"),
    "outside image": ("print(json.dumps({'states': [[700, 2]]}))", "outside the 640x360 image"),
    "missing video": ("print(json.dumps({'video': 'nowhere.avi'}))", "does not exist"),
    "exit status": (
        "sys.stderr.write('arm fault'); sys.exit(3)",
        "exited with status 3.*arm fault",
    ),
    "bad times": (
        "print(json.dumps({'states': [[1, 2], [3, 4]], 'times': [1.0, 0.5]}))",
        "'times' must be 2 finite, non-decreasing seconds",
    ),
    "times alone": ("print(json.dumps({'video': 'v.avi', 'times': [0]}))", "goes with"),
}


@pytest.mark.parametrize("case", sorted(BAD_REPLIES))
def test_malformed_replies_are_one_clear_error_naming_the_executor(
    tmp_path: Path, case: str
) -> None:
    body, message = BAD_REPLIES[case]
    command = script(tmp_path, f"import json, sys\nsys.stdin.read()\n{body}\n")
    video = partial(track_video, tracker=BallTracker())
    executor = CommandExecutor(command, state=PIXELS, video=video)
    with pytest.raises(ExecutorError, match=message) as caught:
        executor.execute(request())
    text = str(caught.value)
    assert text.startswith(f"executor {command!r}") and "\n" not in text.strip()


@pytest.mark.parametrize(
    "body, message",
    [
        ("{'states': [[1.5, 2]]}", r"states\[0\] must be 1 number\(s\) \[x\]"),
        ("{'states': [[1.5], [61]]}", r"states\[1\] = \[61.0\] lies outside .*x in \[0, 60\] m"),
        ("{'video': 'v.avi'}", 'reads no videos: answer {"states"'),
    ],
)
def test_a_task_of_other_states_checks_every_answer_against_its_own(tmp_path, body, message):
    # a 1-D state in metres (examples/throw's throw-gc-real), no video reader
    metres = StateSpec(1, "m", ("x",), ((0.0,), (60.0,)))
    command = script(tmp_path, f"import json, sys\nsys.stdin.read()\nprint(json.dumps({body}))\n")
    with pytest.raises(ExecutorError, match=message):
        CommandExecutor(command, state=metres).execute(request(goal=(7.5,)))
    good = script(tmp_path, "import sys\nsys.stdin.read()\nprint('{\"states\": [[0], [7.25]]}')\n",
                  "good.py")  # fmt: skip
    np.testing.assert_array_equal(CommandExecutor(good, state=metres).execute(
        request(goal=(7.5,))).states, [[0.0], [7.25]])  # fmt: skip
    typed, shown = io.StringIO("7.5 1\n70\n7.125\n"), io.StringIO()
    manual = ManualExecutor(input_stream=typed, output_stream=shown, state=metres)
    np.testing.assert_array_equal(manual.execute(request(goal=(7.5,))).states, [[7.125]])
    assert "(goal state (7.500))" in shown.getvalue() and "final state 'x'" in shown.getvalue()
    assert shown.getvalue().count("try again") == 2


def test_the_executor_receives_the_request_as_json(tmp_path: Path) -> None:
    seen = tmp_path / "seen.json"
    command = script(
        tmp_path,
        f"""
        import json, sys
        request = json.loads(sys.stdin.read())
        open({str(seen)!r}, "w").write(json.dumps(request))
        print(json.dumps({{"states": [[10.5, 20.25]], "times": [2.5], "info": {{"battery": 0.9}}}}))
    """,
    )
    execution = CommandExecutor(command).execute(request(goal=None))
    assert json.loads(seen.read_text()) == {
        "task": "roll-gc-real",
        "theta": THETA.tolist(),
        "names": ["angle", "distance", "duration"],
        "units": ["rad", "m", "s"],
        "goal": None,
    }
    np.testing.assert_array_equal(execution.states, [[10.5, 20.25]])
    np.testing.assert_array_equal(execution.times, [2.5])
    assert execution.info["executor_info"] == {"battery": 0.9}


def test_a_hanging_executor_is_killed_at_the_timeout(tmp_path: Path) -> None:
    command = script(
        tmp_path,
        "import time, sys\nsys.stderr.write('moving')\nsys.stderr.flush()\ntime.sleep(60)\n",
    )
    executor = CommandExecutor(command, timeout_s=1.0)
    started = time.perf_counter()
    stopped = "did not answer within 1 s and was stopped.*SIGTERM.*moving"
    with pytest.raises(ExecutorError, match=stopped):
        executor.execute(request())
    assert time.perf_counter() - started < 20


def test_bad_executor_commands_are_refused_when_given() -> None:
    with pytest.raises(InputError, match="not found"):
        make_executor("no-such-program-xyz --flag")
    with pytest.raises(InputError, match="empty"):
        make_executor("  ")
    with pytest.raises(InputError, match="not a valid command line"):
        make_executor("python 'unclosed")
    with pytest.raises(InputError, match="timeout"):
        make_executor(SIM, timeout_s=0)
    assert isinstance(make_executor("manual"), ManualExecutor)


def test_manual_operator_is_asked_again_on_bad_input() -> None:
    typed = io.StringIO("I don't know\n12 x\n700 10\n 320.5, 181 \n")
    shown = io.StringIO()
    executor = ManualExecutor(input_stream=typed, output_stream=shown, state=PIXELS)
    execution = executor.execute(request())
    np.testing.assert_array_equal(execution.states, [[320.5, 181.0]])
    text = shown.getvalue()
    assert "angle = 0.1000 rad, distance = 0.3000 m, duration = 0.9000 s" in text
    assert "goal pixel (300.0, 170.0)" in text
    assert text.count("try again") == 3 and "outside the 640x360 image" in text


def test_manual_end_of_input_stops_cleanly() -> None:
    executor = ManualExecutor(input_stream=io.StringIO("bad\n"), output_stream=io.StringIO())
    with pytest.raises(OperatorStopped, match="end of input"):
        executor.execute(request())


def test_real_task_rolls_out_through_its_executor(twin_final: np.ndarray) -> None:
    task = RollRealTask()
    with pytest.raises(ExecutorError, match="give --executor"):
        task.sample(0).rollout(THETA)
    task.attach(SIM)
    assert not task.deterministic and task.cost_unit == "px"
    instance = task.instance([300.0, 170.0])
    rollout = instance.rollout([9.0, 0.3, 0.9])  # clipped before it is sent
    assert rollout.clipped and rollout.theta[0] == POLICY_SPACE.high[0]
    guide = task.instance(None).rollout(THETA)
    np.testing.assert_array_equal(guide.states[-1], twin_final)
    np.testing.assert_array_equal(guide.goal, twin_final)
    assert guide.cost == 0.0
    fixed = RollRealTask(goal=(250.0, 150.0))
    assert np.array_equal(fixed.sample(3).goal, [250.0, 150.0])
    assert fixed.describe([250.0, 150.0]) == icpi.tasks.make("roll-gc").describe([250.0, 150.0])
