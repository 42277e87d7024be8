"""The ICPI prompt against the paper's appendix, and reply parsing against hostile text."""

from __future__ import annotations

import numpy as np
import pytest

from icpi.methods.prompt import ReplyError, build_prompt, format_values, parse_reply

# The appendix example (paper, "In-Context Policy Improvement (Ours)"), with the elided
# middle examples left out: the header, then examples farthest first, then the query.
PAPER_PROMPT = (
    "You are a pattern generator machine. I will give you a series of patterns with INPUTS and "
    "OUTPUTS as examples. Then you will receive a new INPUTS, and you have to generate OUTPUTS "
    "following the pattern that appears in the data.\n"
    "\n"
    "Patterns are provided per-line as: INPUTS;OUTPUTS\n"
    "\n"
    "Only reply with an estimate for the OUTPUTS. OUTPUTS should be 3 values separated by "
    "spaces.\n"
    "\n"
    "-0.061 0.242 0.771 -0.001 -0.017;-0.022 0.002 -0.065\n"
    "0.050 0.284 0.830 0.027 0.001;0.024 -0.007 -0.059\n"
    "0.065 0.276 0.723 -0.086 0.002;0.009 0.001 0.049\n"
    "-0.031 0.252 0.672 -0.076 -0.011;0.039 -0.036 -0.137\n"
    "\n"
    "-0.016 0.269 0.780 -0.155 -0.004;"
)


def test_prompt_matches_the_paper_byte_for_byte():
    inputs = np.array(
        [
            [-0.061, 0.242, 0.771, -0.001, -0.017],
            [0.050, 0.284, 0.830, 0.027, 0.001],
            [0.065, 0.276, 0.723, -0.086, 0.002],
            [-0.031, 0.252, 0.672, -0.076, -0.011],
        ]
    )
    labels = np.array(
        [
            [-0.022, 0.002, -0.065],
            [0.024, -0.007, -0.059],
            [0.009, 0.001, 0.049],
            [0.039, -0.036, -0.137],
        ]
    )
    query = np.array([-0.016, 0.269, 0.780, -0.155, -0.004])
    assert build_prompt(inputs, labels, query) == PAPER_PROMPT


def test_values_are_rounded_to_three_decimals_and_negative_zero_is_zero():
    assert (
        format_values([0.0004, -0.0004, 1.23456, -2.5, 10.0]) == "0.000 0.000 1.235 -2.500 10.000"
    )


def test_instruction_names_the_policy_dimension():
    prompt = build_prompt(np.zeros((2, 4)), np.zeros((2, 2)), np.zeros(4))
    assert "OUTPUTS should be 2 values separated by spaces." in prompt


# reply -> expected values (accepted) or None (refused)
ACCEPTED = {
    "0.004 -0.011 -0.060": [0.004, -0.011, -0.060],
    "  -0.004 0.011 0.060": [-0.004, 0.011, 0.060],
    "0.004 -0.011 -0.060   ": [0.004, -0.011, -0.060],
    "\u22120.004 0.011 \u22120.060": [-0.004, 0.011, -0.060],  # Unicode minus
    "+1 .5 2.": [1.0, 0.5, 2.0],
    "1e-3 -2E+1 0": [0.001, -20.0, 0.0],
    "0.1\t0.2  0.3": [0.1, 0.2, 0.3],
    "1e300 0 0": [1e300, 0.0, 0.0],  # finite: accepted here, clipped by the method
    "0.1 0.2 0.3\n0.4 0.5 0.6": [0.1, 0.2, 0.3],  # only the first line counts
}
REFUSED = {
    "": "empty",
    "   ": "empty",
    "\n0.1 0.2 0.3": "empty",
    "abc": "expected 3",
    "0.1 0.2": "expected 3",
    "0.004 -0.011 -0.060 extra": "expected 3 numbers, got 4",
    "0.1 0.2 0.3 0.4": "expected 3 numbers, got 4",
    "0.000 0.000 0.000 -0.300 -0.200": "got 5",  # the embedded model echoing the INPUTS
    "nan 0 0": "not a decimal number",
    "inf 1 2": "not a decimal number",
    "-inf 1 2": "not a decimal number",
    "1e999 0 0": "not finite",
    "0.004,-0.011,-0.060": "expected 3",
    "0.004, -0.011, -0.060": "not a decimal number",
    "0.1, 0.2 0.3": "not a decimal number",
    "--1 2 3": "not a decimal number",
    "0.1.2 3 4": "not a decimal number",
    "0x1f 0 0": "not a decimal number",
    "1_000 0 0": "not a decimal number",
    "0.1 0.2 0.3;": "not a decimal number",
    "0.1 abc 0.3": "field 2",
    "OUTPUTS: 0.1 0.2 0.3": "expected 3",
    "OUTPUTS 0.1 0.2": "field 1",
    "\u0661 2 3": "not a decimal number",  # Arabic-Indic digit one: float() would accept it
    "x" * 100_000: "expected 3",
    "abc " * 10_000: "expected 3",
    "0.000 0.000 -1.149;-0.000": "not a decimal number",
}


@pytest.mark.parametrize("reply", list(ACCEPTED))
def test_accepted_replies(reply):
    np.testing.assert_allclose(parse_reply(reply, 3), ACCEPTED[reply])


@pytest.mark.parametrize("reply", list(REFUSED), ids=lambda r: repr(r[:20]))
def test_refused_replies(reply):
    with pytest.raises(ReplyError, match=REFUSED[reply]) as info:
        parse_reply(reply, 3)
    assert len(str(info.value)) < 300  # the message quotes a bounded excerpt


def test_refuses_what_is_not_text():
    with pytest.raises(ReplyError):
        parse_reply(None, 3)  # type: ignore[arg-type]
