"""One reading of the paper's three appendix prompt boxes (ICPI, ICSI, In-Weights) for all
three prompts: the boxes' LaTeX source, read by one rule, is what the prompt builders write.

The rule (stated in `icpi.methods.prompt`): source lines of one paragraph join with a space,
as LaTeX joins them; a blank source line (a paragraph break in the ``\\parbox``) is one line
break; ``\\\\\\\\`` on its own line (two forced breaks) is a blank line; the last ``\\\\\\\\``
separates the prompt from the reply. An ``\\ldots`` paragraph marks lines the paper elided; the
histories below leave them out.
"""

from __future__ import annotations

import numpy as np
import pytest

import icpi.tasks
from icpi.methods.icsi import build_icsi_prompt
from icpi.methods.in_weights import build_in_weights_prompt
from icpi.methods.prompt import DECIMAL, build_prompt
from icpi.tasks.base import Rollout

# The boxes between "Prompt:" and "Response:", as the paper's LaTeX source holds them (long
# lines wrapped, which LaTeX reads as the same paragraph).
ICPI_BOX = r"""
You are a pattern generator machine. I will give you a series of patterns with INPUTS and
OUTPUTS as examples. Then you will receive a new INPUTS, and you have to generate OUTPUTS
following the pattern that appears in the data.
\\\\
Patterns are provided per-line as: INPUTS;OUTPUTS
\\\\
Only reply with an estimate for the OUTPUTS. OUTPUTS should be 3 values separated by spaces.
\\\\
-0.061 0.242 0.771 -0.001 -0.017;-0.022 0.002 -0.065

0.050 0.284 0.830 0.027 0.001;0.024 -0.007 -0.059

\ldots

0.065 0.276 0.723 -0.086 0.002;0.009 0.001 0.049

-0.031 0.252 0.672 -0.076 -0.011;0.039 -0.036 -0.137
\\\\
-0.016 0.269 0.780 -0.155 -0.004;
\\\\
"""
ICPI_REPLY = "0.004 -0.011 -0.060"

ICSI_BOX = r"""
You are a pattern generator machine. I will give you a series of patterns with INPUTS and
OUTPUTS as examples. Then you will receive a new INPUTS, and you have to generate OUTPUTS
following the pattern that appears in the data.
\\\\
Patterns are provided per-line as: INPUTS;OUTPUTS
\\\\
Only reply with an estimate for the OUTPUTS. OUTPUTS should be 3 values separated by spaces.
\\\\
0.550;0.153 0.112 0.812

0.528;0.464 0.112 0.500

\ldots

0.094;0.298 0.350 0.825

0.044;0.153 0.269 0.825
\\\\
0.000;
\\\\
"""
ICSI_REPLY = "0.153 0.112 0.825"

IN_WEIGHTS_BOX = r"""
You are a planner responsible for providing an action for a robot to execute. You should
reason carefully about the physics of the scenario when planning. You may receive a
description of previous interactions with the target system and should consider these
previous interactions when deciding how to act. Each task is solved via a single action
execution - it does not take multiple actions to complete the task.

Only reply with the action the robot should execute, as a space-separated list of numbers.

A robot is positioned in front of a table. The robot has an arm which is extended over the
table. The tool connected to the robot is a cylinder, starting perpendicular to the
tabletop. In front of the robot arm on the table is a puck, which is also a cylinder, and it
can move freely on the tabletop. The task is to use the robot arm to slide the puck on the
table to a goal position. The robot tool and the puck start so that planar motions over the
tabletop will cause the two to collide (i.e., no vertical motion of the robot tool is
required). The robot has a single action to complete the task - it cannot take multiple
actions.

The robot tool starts at location (0.000, 0.000) on the tabletop. The puck starts at
location (0.100, 0.000) on the tabletop. The goal is to move the puck to (0.800, 0.000).

The action space of the robot is the polar coordinates for a planar motion of the robot tool
relative to its starting position and the time it takes to complete the motion. The first
term is the angle of motion, where 0 degrees moves straight forward along the x dimension.
The second term is the distance in that direction the robot will move. The third term is the
time it will take to complete the motion.

The actions are bounded. The angle of motion must lie between -0.464 and 0.464 radians. The
distance must be between 0.112 and 0.350 meters. The motion can take between 0.500 and 5.000
seconds to complete. The provided actions will be clipped into this range. The action is
mapped to a dense set of tool locations via linear interpolation and executed on the system.

The robot has already interacted with the system several times. You will receive a set of
descriptions of these interactions. You should consider the previous interactions and how to
improve upon them when selecting the next action to attempt.

The previous interactions will be provided with one interaction per line. Each line will
describe the interaction as the action taken and the final position of the puck relative to
the goal location, separated by a semi-colon. Each item is provided as a space-separated
list of values.
\\\\
0.000 0.350 0.780;-0.654 -0.000

0.000 0.350 0.780;-0.654 -0.000

\ldots

0.000 0.269 0.780;-0.162 -0.000

-0.016 0.269 0.780;-0.155 -0.004
\\\\
"""
IN_WEIGHTS_REPLY = "0.000 0.350 0.780"


def read_box(source: str) -> str:
    """The prompt a box's LaTeX source shows, by the module docstring's rule."""
    paragraphs: list[str] = []  # text of each paragraph
    breaks: list[str] = []  # what ends each paragraph: "\n" or "\n\n"
    current: list[str] = []
    lines = source.strip("\n").split("\n")
    assert lines[-1] == r"\\\\", "a box ends with the break before its response"
    for line in lines[:-1]:
        if line in ("", r"\\\\"):
            if current:
                paragraphs.append(" ".join(current))
                breaks.append("\n" if line == "" else "\n\n")
                current = []
            elif line == r"\\\\" and breaks:
                breaks[-1] = "\n\n"
            continue
        current.append(line)
    paragraphs.append(" ".join(current))
    breaks.append("")
    kept = [(p, b) for p, b in zip(paragraphs, breaks, strict=True) if p != r"\ldots"]
    # an elided paragraph's break goes with it; the break before it stays
    return "".join(p + b for p, b in kept)


def rollout(theta, error, cost=None, goal=(0.8, 0.0)):
    theta, error = np.asarray(theta, dtype=float), np.asarray(error, dtype=float)
    return Rollout(
        theta=theta,
        requested_theta=theta,
        clipped=False,
        states=np.zeros((1, 2)),
        times=np.zeros(1),
        goal=np.asarray(goal, dtype=float),
        error=error,
        cost=float(np.linalg.norm(error)) if cost is None else float(cost),
    )


def test_the_reading_rule():
    assert read_box("a\nb\n\nc\n\\\\\\\\\nd\n\\\\\\\\\n") == "a b\nc\n\nd"
    assert read_box("x\n\n\\ldots\n\ny\n\\\\\\\\\n") == "x\ny"


def test_the_icpi_prompt_is_its_box_read_by_the_rule():
    inputs = [
        [-0.061, 0.242, 0.771, -0.001, -0.017],
        [0.050, 0.284, 0.830, 0.027, 0.001],
        [0.065, 0.276, 0.723, -0.086, 0.002],
        [-0.031, 0.252, 0.672, -0.076, -0.011],
    ]
    labels = [[-0.022, 0.002, -0.065], [0.024, -0.007, -0.059], [0.009, 0.001, 0.049],
              [0.039, -0.036, -0.137]]  # fmt: skip
    query = [-0.016, 0.269, 0.780, -0.155, -0.004]
    assert build_prompt(np.array(inputs), np.array(labels), np.array(query)) == read_box(ICPI_BOX)
    assert DECIMAL.parse(ICPI_REPLY, 3).tolist() == [0.004, -0.011, -0.06]


def test_the_icsi_prompt_is_its_box_read_by_the_rule():
    history = [rollout([0.298, 0.350, 0.825], (0, 0), 0.0941),
               rollout([0.153, 0.112, 0.812], (0, 0), 0.5504),
               rollout([0.153, 0.269, 0.825], (0, 0), 0.0438),
               rollout([0.464, 0.112, 0.500], (0, 0), 0.528)]  # fmt: skip
    assert build_icsi_prompt(history, 0.0) == read_box(ICSI_BOX)


def test_the_in_weights_prompt_is_its_box_read_by_the_rule():
    # the slide task's own text; the prompt ends with the line break after which the model
    # writes its reply (the next interaction line's action)
    history = [rollout([0.0, 0.35, 0.78], [-0.6541, -0.0002]),
               rollout([0.0, 0.35, 0.78], [-0.6541, -0.0002]),
               rollout([0.0, 0.269, 0.78], [-0.1622, -0.0003]),
               rollout([-0.016, 0.269, 0.78], [-0.155, -0.004])]  # fmt: skip
    prompt = build_in_weights_prompt(icpi.tasks.make("slide"), history)
    assert prompt == read_box(IN_WEIGHTS_BOX) + "\n"
    # one blank line, before the interactions; every other paragraph on its own line
    assert prompt.count("\n\n") == 1 and prompt.split("\n\n")[0].count("\n") == 7


@pytest.mark.parametrize("name", icpi.tasks.names())
def test_every_tasks_in_weights_prompt_has_one_blank_line_before_the_interactions(name):
    task = icpi.tasks.make(name)
    goal = np.asarray(task.sample(0).goal, dtype=float)
    history = [rollout(task.theta_0, [0.01, -0.02], goal=goal)]
    prompt = build_in_weights_prompt(task, history)
    text, lines = prompt.split("\n\n")
    assert text.count("\n") == 7 and lines.endswith("\n") and lines.count("\n") == 1
