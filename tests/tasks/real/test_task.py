"""RealTask, the template of a task on hardware: a 3-D state in metres, its executor in process
(what icpi sends, what it accepts back), goals, hindsight guides and the interface check."""

from __future__ import annotations

import sys

import numpy as np
import pytest

import icpi.tasks
from icpi.tasks.base import PolicySpace, TaskError
from icpi.tasks.real.executor import (
    NOT_STARTED,
    Execution,
    Executor,
    ExecutorError,
    StateSpec,
    request_for,
)
from icpi.tasks.real.roll_real import RollRealTask
from icpi.tasks.real.task import RealTask


class Reach(RealTask):
    """A gripper moved to a point in its workspace (x, y, z metres)."""

    name = "reach-real"
    goal_conditioned = True
    space = PolicySpace(("dx", "dy", "dz"), ("m", "m", "m"), np.full(3, -0.5), np.full(3, 0.5))
    theta_0 = np.zeros(3)
    error_bound = 2.0
    state_dim = 3
    state_labels = ("x (forward)", "y (left)", "z (up)")
    state_bounds = ((-1.0, -1.0, 0.0), (1.0, 1.0, 1.0))
    goal_region = ((-0.3, -0.3, 0.2), (0.3, 0.3, 0.6))


class Robot(Executor):
    """Moves from (0, 0, 0.5) by theta; `answer` replaces what it says."""

    spec = "in-process robot"

    def __init__(self, answer=None) -> None:
        self.requests, self.answer = [], answer

    def execute(self, request):
        self.requests.append(request)
        end = np.array([0.0, 0.0, 0.5]) + np.array(request.theta)
        states = np.vstack([[0.0, 0.0, 0.5], end]) if self.answer is None else self.answer
        return Execution(states=np.asarray(states, dtype=float), times=None, info={"arm": 1})


def test_a_3d_real_task_rolls_out_through_its_executor_and_scores_the_final_state():
    task = Reach()
    assert task.state_spec == StateSpec(3, "m", ("x", "y", "z"), task.state_bounds,
                                        "the states of task 'reach-real'")  # fmt: skip
    with pytest.raises(ExecutorError, match="give --executor") as caught:
        task.sample(0).rollout(task.theta_0)
    assert caught.value.call_state == NOT_STARTED
    task.executor = robot = Robot()
    instance = task.sample(4)
    low, high = (np.array(c) for c in task.goal_region)
    assert np.all(instance.goal >= low) and np.all(instance.goal <= high)
    assert instance.tau == dict(zip(("goal_x", "goal_y", "goal_z"), instance.goal, strict=True))
    rollout = instance.rollout([0.1, 0.9, -0.2])  # dy clipped to 0.5 before it is sent
    assert robot.requests[-1].theta == (0.1, 0.5, -0.2) and rollout.clipped
    assert robot.requests[-1].goal == tuple(instance.goal)
    np.testing.assert_allclose(rollout.error, [0.1, 0.5, 0.3] - instance.goal)
    assert rollout.cost == pytest.approx(np.linalg.norm(rollout.error))
    assert rollout.info["tau"] == instance.tau and rollout.info["arm"] == 1
    np.testing.assert_array_equal(rollout.times, [0.0, 1.0])  # the executor gave none
    guide = task.instance(None, seed=7).rollout([0.2, 0.2, 0.2])
    assert robot.requests[-1].goal is None and guide.cost == 0.0
    np.testing.assert_allclose(guide.goal, [0.2, 0.2, 0.7])


def test_states_of_another_shape_or_outside_the_box_and_bad_goals_are_refused_by_name():
    task = Reach()
    task.executor = Robot(answer=[[0.0, 0.5]])
    with pytest.raises(ExecutorError, match=r"states\[0\] must be 3 number\(s\) \[x, y, z\]"):
        task.sample(0).rollout(task.theta_0)
    task.executor = Robot(answer=[[0.0, 0.0, 0.5], [0.0, 0.0, -0.1]])
    outside = r"'reach-real' \(x in \[-1, 1\], y in \[-1, 1\], z in \[0, 1\] m\)"
    with pytest.raises(
        ExecutorError, match=r"states\[1\].* lies outside the states of task " + outside
    ):
        task.sample(0).rollout(task.theta_0)
    with pytest.raises(TaskError, match="goal must be 3 finite coordinates"):
        task.instance([0.1, 0.2])
    with pytest.raises(TaskError, match=r"goal \[0.0, 0.0, 2.0\] lies outside"):
        task.instance([0.0, 0.0, 2.0])


def test_the_template_passes_the_interface_check_and_its_executor_checks_its_states(tmp_path):
    report = icpi.tasks.check(Reach())
    assert report.ok, report.lines()
    command = tmp_path / "robot.py"
    command.write_text("import sys\nsys.stdin.read()\nprint('{\"states\": [[0.1, 0.2]]}')\n")
    executor = Reach().attach(f"{sys.executable} {command}")
    assert executor.state == Reach().state_spec and executor.video is None
    space = Reach.space
    request = request_for("reach-real", space.names, space.units, np.zeros(3), np.zeros(3))
    with pytest.raises(ExecutorError, match=r"states\[0\] must be 3 number"):
        executor.execute(request)


def test_roll_gc_real_is_one_real_task_with_pixel_states_and_a_video_reader():
    task = RollRealTask()
    assert isinstance(task, RealTask) and task.state_spec == StateSpec.pixels((640, 360))
    assert task.video_reader() is not None and Reach().video_reader() is None
    assert task.instance([300.0, 170.0]).tau == {"goal_u": 300.0, "goal_v": 170.0}
    with pytest.raises(TaskError, match="outside the 640x360 image"):
        task.instance([700.0, 10.0])
