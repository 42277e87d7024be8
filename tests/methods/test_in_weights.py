"""In-Weights: the appendix prompt byte for byte (read as the ICPI and ICSI boxes are: a blank
LaTeX line is one line break, ``\\\\`` a blank line; tests/methods/test_appendix_reading.py),
the task's description filled from the instance, interactions in execution order, and the reply
as the next policy."""

from __future__ import annotations

import numpy as np
import pytest
from method_fakes import LinearTask, ScriptedModel

import icpi.tasks
from icpi.methods.in_weights import (
    InWeights,
    build_in_weights_prompt,
    has_description,
    interaction_line,
)
from icpi.tasks.base import Rollout

HEADER = (
    "You are a planner responsible for providing an action for a robot to execute. You should "
    "reason carefully about the physics of the scenario when planning. You may receive a "
    "description of previous interactions with the target system and should consider these "
    "previous interactions when deciding how to act. Each task is solved via a single action "
    "execution - it does not take multiple actions to complete the task.\n"
    "Only reply with the action the robot should execute, as a space-separated list of numbers."
    "\n"
)
# the slide task's paragraphs as the appendix prints them
SLIDE_TEXT = (
    "A robot is positioned in front of a table. The robot has an arm which is extended over the "
    "table. The tool connected to the robot is a cylinder, starting perpendicular to the "
    "tabletop. In front of the robot arm on the table is a puck, which is also a cylinder, and "
    "it can move freely on the tabletop. The task is to use the robot arm to slide the puck on "
    "the table to a goal position. The robot tool and the puck start so that planar motions "
    "over the tabletop will cause the two to collide (i.e., no vertical motion of the robot "
    "tool is required). The robot has a single action to complete the task - it cannot take "
    "multiple actions.\n"
    "The robot tool starts at location (0.000, 0.000) on the tabletop. The puck starts at "
    "location (0.100, 0.000) on the tabletop. The goal is to move the puck to (0.800, 0.000).\n"
    "The action space of the robot is the polar coordinates for a planar motion of the robot "
    "tool relative to its starting position and the time it takes to complete the motion. The "
    "first term is the angle of motion, where 0 degrees moves straight forward along the x "
    "dimension. The second term is the distance in that direction the robot will move. The "
    "third term is the time it will take to complete the motion.\n"
    "The actions are bounded. The angle of motion must lie between -0.464 and 0.464 radians. "
    "The distance must be between 0.112 and 0.350 meters. The motion can take between 0.500 and "
    "5.000 seconds to complete. The provided actions will be clipped into this range. The "
    "action is mapped to a dense set of tool locations via linear interpolation and executed on "
    "the system.\n"
    "The robot has already interacted with the system several times. You will receive a set of "
    "descriptions of these interactions. You should consider the previous interactions and how "
    "to improve upon them when selecting the next action to attempt.\n"
    "The previous interactions will be provided with one interaction per line. Each line will "
    "describe the interaction as the action taken and the final position of the puck relative "
    "to the goal location, separated by a semi-colon. Each item is provided as a "
    "space-separated list of values."
)
# the appendix's interactions, the elided middle lines left out; then the line break after
# which the model writes its reply
INTERACTIONS = (
    "\n\n"
    "0.000 0.350 0.780;-0.654 -0.000\n"
    "0.000 0.350 0.780;-0.654 -0.000\n"
    "0.000 0.269 0.780;-0.162 -0.000\n"
    "-0.016 0.269 0.780;-0.155 -0.004\n"
)
SLIDE_GOAL = np.array([0.8, 0.0])


def rollout(theta, error, goal=SLIDE_GOAL, cost=None):
    theta, error = np.asarray(theta, dtype=float), np.asarray(error, dtype=float)
    return Rollout(
        theta=theta,
        requested_theta=theta,
        clipped=False,
        states=np.zeros((1, 2)),
        times=np.zeros(1),
        goal=np.asarray(goal, dtype=float),
        error=error,
        cost=float(np.linalg.norm(error)) if cost is None else cost,
    )


# -0.0002 and the like print as -0.000, as in the appendix
HISTORY = [
    rollout([0.0, 0.35, 0.78], [-0.6541, -0.0002]),
    rollout([0.0, 0.35, 0.78], [-0.6541, -0.0002]),
    rollout([0.0, 0.269, 0.78], [-0.1622, -0.0003]),
    rollout([-0.016, 0.269, 0.78], [-0.155, -0.004]),
]


class AppendixSlide(LinearTask):
    """A task whose description is the appendix's slide text (stands in for the real one)."""

    name = "appendix-slide"

    def describe(self, goal):
        assert np.array_equal(goal, SLIDE_GOAL)
        return SLIDE_TEXT


def test_prompt_matches_the_paper_byte_for_byte():
    assert build_in_weights_prompt(AppendixSlide(), HISTORY) == HEADER + SLIDE_TEXT + INTERACTIONS


def test_interaction_lines_keep_negative_zero_as_the_appendix_prints_it():
    assert interaction_line(HISTORY[0]) == "0.000 0.350 0.780;-0.654 -0.000"
    assert interaction_line(rollout([-0.0001, 1, 2], [0.0, 0.00049])) == (
        "-0.000 1.000 2.000;0.000 0.000"
    )


slide = icpi.tasks.make("slide")


def test_the_slide_tasks_prompt_matches_the_paper_byte_for_byte():
    assert build_in_weights_prompt(slide, HISTORY) == HEADER + SLIDE_TEXT + INTERACTIONS


@pytest.mark.parametrize(
    "name", [n for n in icpi.tasks.names() if icpi.tasks.spec(n).source.kind == "builtin"]
)
def test_every_described_task_gets_its_description_for_the_instances_goal(name):
    task = icpi.tasks.make(name)
    assert has_description(task), f"every task describes itself for In-Weights; {name} does not"
    for seed in (0, 1):
        goal = task.sample(seed).goal if task.goal_conditioned else None
        goal = np.asarray(goal if goal is not None else task.sample(0).goal, dtype=float)
        theta = np.asarray(task.theta_0, dtype=float)
        history = [rollout(theta, [0.01, -0.02], goal=goal)]
        prompt = build_in_weights_prompt(task, history)
        assert task.describe(goal) in prompt
        assert prompt.startswith(HEADER) and prompt.endswith(
            "\n" + interaction_line(history[0]) + "\n"
        )
        if task.goal_conditioned:
            assert all(f"{g:.3f}" in prompt for g in goal), (name, goal)


def test_a_goal_conditioned_instance_fills_in_its_own_goal():
    task = LinearTask()
    a = build_in_weights_prompt(task, [rollout([0, 0, 0], [0.1, 0.2], goal=[0.512, -0.1])])
    b = build_in_weights_prompt(task, [rollout([0, 0, 0], [0.1, 0.2], goal=[0.3, 0.2])])
    assert "The goal is (0.512, -0.100)." in a and "The goal is (0.300, 0.200)." in b


def test_interactions_are_listed_in_execution_order():
    history = [rollout([0.1 * i, 0, 0], [0.5 - 0.1 * i, 0]) for i in (3, 1, 2)]
    lines = build_in_weights_prompt(LinearTask(), history).rstrip("\n").split("\n")[-3:]
    assert [line.split()[0] for line in lines] == ["0.300", "0.100", "0.200"]


def test_the_reply_is_the_next_policy_clipped_and_a_reply_ends_at_a_semicolon():
    task = LinearTask()
    history = [task.sample(0).rollout(task.theta_0)]
    model = ScriptedModel(["0.1 -0.2 3.5"])
    proposal = InWeights(model).propose(task, history, seed=0)
    np.testing.assert_array_equal(proposal.theta, [0.1, -0.2, 2.0])
    assert proposal.info["clipped"] is True and proposal.info["requested_theta"][2] == 3.5
    assert model.calls[0]["stop"] == ("\n", ";")
    assert proposal.info["prompt"] == build_in_weights_prompt(task, history)
