"""The In-Weights task descriptions (`Task.describe`) and the declared task interface.

`slide`'s text must be the paper appendix's ("In-Weights Reasoning") byte for byte; every
task's text must carry exactly the numbers of its simulation: they are parsed back out of the
text and compared with what the task executes (bounds, start positions from a rollout or the
compiled model, the instance's goal).
"""

from __future__ import annotations

import re

import numpy as np
import pytest

import icpi.tasks
from icpi.tasks import TaskError, rope_swing, slide
from icpi.tasks.arms import ur5e

#: the appendix's slide task text, from "A robot is positioned" through "list of values."
APPENDIX_SLIDE = "\n".join(
    [
        "A robot is positioned in front of a table. The robot has an arm which is extended over "
        "the table. The tool connected to the robot is a cylinder, starting perpendicular to the "
        "tabletop. In front of the robot arm on the table is a puck, which is also a cylinder, "
        "and it can move freely on the tabletop. The task is to use the robot arm to slide the "
        "puck on the table to a goal position. The robot tool and the puck start so that planar "
        "motions over the tabletop will cause the two to collide (i.e., no vertical motion of the "
        "robot tool is required). The robot has a single action to complete the task - it cannot "
        "take multiple actions.",
        "The robot tool starts at location (0.000, 0.000) on the tabletop. The puck starts at "
        "location (0.100, 0.000) on the tabletop. The goal is to move the puck to (0.800, "
        "0.000).",
        "The action space of the robot is the polar coordinates for a planar motion of the robot "
        "tool relative to its starting position and the time it takes to complete the motion. "
        "The first term is the angle of motion, where 0 degrees moves straight forward along the "
        "x dimension. The second term is the distance in that direction the robot will move. The "
        "third term is the time it will take to complete the motion.",
        "The actions are bounded. The angle of motion must lie between -0.464 and 0.464 radians. "
        "The distance must be between 0.112 and 0.350 meters. The motion can take between 0.500 "
        "and 5.000 seconds to complete. The provided actions will be clipped into this range. "
        "The action is mapped to a dense set of tool locations via linear interpolation and "
        "executed on the system.",
        "The robot has already interacted with the system several times. You will receive a set "
        "of descriptions of these interactions. You should consider the previous interactions "
        "and how to improve upon them when selecting the next action to attempt.",
        "The previous interactions will be provided with one interaction per line. Each line "
        "will describe the interaction as the action taken and the final position of the puck "
        "relative to the goal location, separated by a semi-colon. Each item is provided as a "
        "space-separated list of values.",
    ]
)

NUMBER = re.compile(r"-?\d+(?:\.\d+)?")
TASKS = ["slide", "slide-gc", "rope-swing", "rope-swing-gc"]


def numbers(text: str) -> list[float]:
    return [float(n) for n in NUMBER.findall(text)]


def bounds(task: icpi.tasks.Task) -> list[float]:
    return [v for lo, hi in zip(task.theta_min, task.theta_max, strict=True) for v in (lo, hi)]


def test_slide_is_the_appendix_text_byte_for_byte() -> None:
    task = icpi.tasks.make("slide")
    assert task.describe(task.sample(0).goal) == APPENDIX_SLIDE


def test_slide_numbers_are_the_simulated_ones() -> None:
    task = icpi.tasks.make("slide")
    instance = task.sample(3)
    rollout = instance.rollout(task.theta_0)
    tool_start = task.tool_start(0.0)
    expected = [*tool_start, *rollout.states[0], *instance.goal, 0.0, *bounds(task)]
    np.testing.assert_allclose(numbers(task.describe(instance.goal)), expected, atol=5e-4)


def test_slide_gc_numbers_are_the_simulated_ones() -> None:
    task = icpi.tasks.make("slide-gc")
    instance = task.sample(4)
    rollout = instance.rollout(task.theta_0)
    # the described approach distance is where the tool really starts, for any angle
    for angle in (-0.3, 0.0, 0.2):
        assert np.linalg.norm(task.tool_start(angle) - rollout.states[0]) == pytest.approx(
            slide.GC_APPROACH
        )
    expected = [*rollout.states[0], slide.GC_APPROACH, *instance.goal, 0.0, *bounds(task)]
    text = task.describe(instance.goal)
    np.testing.assert_allclose(numbers(text), expected, atol=5e-4)
    assert "approach angle" in text


@pytest.mark.parametrize("name", ["rope-swing", "rope-swing-gc"])
def test_rope_numbers_are_the_simulated_ones(name: str) -> None:
    task = icpi.tasks.make(name)
    instance = task.sample(2)
    data = instance.sim.data  # the compiled model at its start pose
    flange = data.body(ur5e.PREFIX + ur5e.FLANGE_BODY).xpos[1:]
    base = data.body(ur5e.PREFIX + "base").xpos[1:]
    # and the kinematics agree: the base turned +90 deg about z maps its x to the world's y
    dh_flange = ur5e.flange_pose(rope_swing.START_POSE)[:3, 3]
    np.testing.assert_allclose(flange, [dh_flange[0], dh_flange[2]], atol=1e-9)
    elbow, wrist = (rope_swing.START_POSE[j] for j in rope_swing.MOVED_JOINTS)
    expected = [
        *base,
        *flange,
        *instance.goal,
        rope_swing.ACCELERATION,
        elbow,
        wrist,
        instance.sim.nstep * instance.sim.timestep,
        *bounds(task),
    ]
    text = task.describe(instance.goal)
    # exactly these numbers: in particular the hidden rod and rope lengths are not told
    np.testing.assert_allclose(numbers(text), expected, atol=5e-4)


@pytest.mark.parametrize("name", TASKS)
def test_description_shape_and_goal(name: str) -> None:
    task = icpi.tasks.make(name)
    goals = {tuple(task.sample(seed).goal) for seed in range(3)}
    for goal in goals:
        text = task.describe(np.array(goal))
        # paragraphs end at one line break, as the appendix's blank LaTeX lines read
        paragraphs = text.split("\n")
        assert len(paragraphs) == 6 and all(p and p == p.strip() for p in paragraphs)
        assert paragraphs[-1].startswith("The previous interactions will be provided")
        assert paragraphs[-1].endswith("Each item is provided as a space-separated list of values.")
        assert f"({goal[0]:.3f}, {goal[1]:.3f})" in text
    if task.goal_conditioned:
        assert len({task.describe(np.array(g)) for g in goals}) == len(goals)
    for bad in ([0.5], [np.nan, 0.0], "far"):
        with pytest.raises(TaskError, match="goal"):
            task.describe(bad)


@pytest.mark.parametrize("name", TASKS)
def test_declared_interface(name: str) -> None:
    task = icpi.tasks.make(name)
    assert task.cost_unit == "m" and task.deterministic is True
    assert np.isfinite(task.error_bound) and task.error_bound > 0


def test_a_task_without_a_description_refuses_by_name() -> None:
    class Mute(slide.SlideTask):
        name = "mute"
        describe = icpi.tasks.Task.describe

    with pytest.raises(TaskError, match="'mute'.*In-Weights"):
        Mute().describe(np.zeros(2))


@pytest.mark.parametrize("name", ["slide", "slide-gc"])
def test_slide_errors_stay_inside_the_error_bound(name: str) -> None:
    """The most energetic push on the slipperiest instance ends inside the declared box."""
    task = icpi.tasks.make(name)
    if name == "slide":
        instance = task.instance(slide.SLIDE_RADIUS[1], slide.SLIDE_FRICTION[0])
    else:
        instance = task.instance(slide.GC_GOAL_LOW)
    fastest = [0.0, task.theta_max[1], task.theta_min[2]]
    assert np.max(np.abs(instance.rollout(fastest).error)) < task.error_bound


def test_the_error_bound_a_task_docstring_states_is_the_one_it_declares() -> None:
    stated = {}
    for name in icpi.tasks.names():
        task = icpi.tasks.make(name)
        for cls in type(task).__mro__:
            found = re.search(r"`error_bound` = ([0-9.]+)", cls.__doc__ or "")
            if found:
                stated[name] = float(found.group(1))
                assert stated[name] == task.error_bound, (name, stated[name], task.error_bound)
                break
    assert {"slide", "rope-swing", "roll-gc"} <= set(stated)
