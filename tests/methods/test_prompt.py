"""The ICPI prompt against the paper's appendix, and reply parsing against hostile text."""

from __future__ import annotations

import re
from decimal import ROUND_HALF_EVEN, Decimal

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from icpi.methods.prompt import (
    DECIMAL,
    SCALED_INT,
    ReplyError,
    build_prompt,
    format_values,
    parse_reply,
    reply_grammar,
)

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
    # every Unicode line break ends the first line (str.splitlines)
    "0.1 0.2 0.3\r\n0.4": [0.1, 0.2, 0.3],
    "0.1 0.2 0.3\r0.4 0.5 0.6": [0.1, 0.2, 0.3],
    "0.1 0.2 0.3\u20290.4 0.5 0.6": [0.1, 0.2, 0.3],
    "0.1 0.2 0.3\x85junk": [0.1, 0.2, 0.3],
    "0.1 0.2 0.3\x0b0.4": [0.1, 0.2, 0.3],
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
    "0.01\u20280.02\u20280.03": "expected 3 numbers, got 1",
    "0.01\r0.02\r0.03": "expected 3 numbers, got 1",
    "0.01\x850.02\x850.03": "expected 3 numbers, got 1",
    "0.01\x1c0.02\x1d0.03": "expected 3 numbers, got 1",
    "\u20280.1 0.2 0.3": "empty",
    "\r\n0.1 0.2 0.3": "empty",
}


@pytest.mark.parametrize("reply", list(ACCEPTED))
def test_accepted_replies(reply):
    np.testing.assert_allclose(parse_reply(reply, 3), ACCEPTED[reply])


@pytest.mark.parametrize("reply", list(REFUSED), ids=lambda r: repr(r[:20]))
def test_refused_replies(reply):
    with pytest.raises(ReplyError, match=REFUSED[reply]) as info:
        parse_reply(reply, 3)
    assert len(str(info.value)) < 300  # the message quotes a bounded excerpt


@pytest.mark.parametrize("reply", [None, 42, 0.5, b"0.1 0.2 0.3", ["0.1", "0.2", "0.3"]])
def test_refuses_what_is_not_text(reply):
    with pytest.raises(ReplyError, match="reply is not text"):
        parse_reply(reply, 3)


# ------------------------------------------------------------------- property-based tests

LINE_BREAKS = ["\n", "\r", "\r\n", "\x0b", "\x0c", "\x1c", "\x1d", "\x1e", "\x85", "\u2028",
               "\u2029"]  # fmt: skip
values = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False, allow_infinity=False)


def test_the_line_breaks_listed_are_those_of_str_splitlines():
    assert all(len(("a" + b + "b").splitlines()) == 2 for b in LINE_BREAKS)
    others = [chr(c) for c in range(0x110000) if len(("a" + chr(c) + "b").splitlines()) == 2]
    assert sorted(set(others)) == sorted({b for b in LINE_BREAKS if len(b) == 1})


def _rounded(x: float) -> float:
    """x rounded to 3 decimals from its exact binary value (np.round(x, 3) scales x by 1000
    first, which can turn 0.16250000000000000555 into the tie 162.5 and round it down)."""
    return float(Decimal(x).quantize(Decimal("0.001"), rounding=ROUND_HALF_EVEN))


@given(st.lists(values, min_size=1, max_size=6))
@example(xs=[0.1625])  # found by hypothesis: the float 0.1625 is a little above the tie
def test_formatted_values_parse_back_to_their_rounding(xs):
    parsed = parse_reply(format_values(xs), len(xs))
    np.testing.assert_allclose(parsed, [_rounded(x) for x in xs], atol=1e-9)


@given(st.lists(values, min_size=1, max_size=6))
def test_scaled_integers_parse_back_to_their_rounding(xs):
    parsed = SCALED_INT.parse(SCALED_INT.format(xs), len(xs))
    np.testing.assert_allclose(parsed, np.round(np.array(xs) * 1000) / 1000, atol=1e-9)


@given(st.lists(st.floats(allow_nan=False, allow_infinity=False), min_size=1, max_size=6))
def test_python_reprs_of_finite_floats_parse_exactly(xs):
    np.testing.assert_array_equal(parse_reply(" ".join(repr(x) for x in xs), len(xs)), xs)


@given(st.one_of(st.text(), st.binary(), st.none(), st.integers(), st.floats()),
       st.integers(min_value=1, max_value=5))  # fmt: skip
def test_any_input_parses_to_d_finite_numbers_or_is_refused_with_reply_error(reply, dim):
    try:
        parsed = parse_reply(reply, dim)
    except ReplyError as exc:
        assert len(str(exc)) < 300
    else:
        assert parsed.shape == (dim,) and np.all(np.isfinite(parsed))


@given(st.text(), st.sampled_from(LINE_BREAKS), st.text())
def test_nothing_after_the_first_line_break_matters(head, brk, tail):
    first = head.splitlines()[0] if head.splitlines() else ""
    reply = first + brk + tail
    try:
        expected = parse_reply(first, 3)
    except ReplyError as exc:
        with pytest.raises(ReplyError) as info:
            parse_reply(reply, 3)
        assert str(info.value) == str(exc)
    else:
        np.testing.assert_array_equal(parse_reply(reply, 3), expected)


@given(st.lists(values, min_size=1, max_size=4), st.integers(min_value=1, max_value=3))
def test_a_wrong_number_of_fields_is_refused(xs, extra):
    with pytest.raises(ReplyError, match=f"expected {len(xs) + extra} numbers, got {len(xs)}"):
        parse_reply(format_values(xs), len(xs) + extra)


def grammar_regex(grammar: str) -> str:
    """A regular expression for our replies' GBNF (literals, [classes], ?, rule names)."""
    rules = {}
    for line in grammar.strip().splitlines():
        name, _, body = line.partition(" ::= ")
        rules[name] = body

    def convert(body: str) -> str:
        out = []
        for token in re.findall(r'"[^"]*"\??|\[[^\]]*\]\??|[a-z]+\??', body):
            optional = token.endswith("?")
            core = token[:-1] if optional else token
            if core.startswith('"'):
                piece = re.escape(core[1:-1])
            elif core.startswith("["):
                piece = core
            else:
                piece = "(?:" + convert(rules[core]) + ")"
            out.append(f"(?:{piece})?" if optional else piece)
        return "".join(out)

    return convert(rules["root"])


@pytest.mark.parametrize("numbers", [DECIMAL, SCALED_INT], ids=lambda n: n.name)
@pytest.mark.parametrize("dim", [1, 3])
@settings(max_examples=40)
@given(data=st.data())
def test_every_reply_the_grammar_allows_parses(numbers, dim, data):
    pattern = grammar_regex(numbers.grammar(dim))
    reply = data.draw(st.from_regex(pattern, fullmatch=True).filter(lambda r: "\n" not in r))
    assert re.fullmatch(pattern, reply)
    parsed = numbers.parse(reply, dim)
    assert parsed.shape == (dim,)
    assert reply.count(" ") == dim - 1


def test_the_decimal_grammar_is_three_decimals_and_a_sign():
    pattern = grammar_regex(reply_grammar(3))
    assert re.fullmatch(pattern, "0.004 -0.011 -0.060")
    assert re.fullmatch(pattern, "1234.500 0.000 -9.999")
    for bad in ("0.004 -0.011", "0.004  -0.011 -0.060", "0.01 0.02 0.03", "+0.004 0.011 0.060",
                "0.004 -0.011 -0.060 ", "12345.000 0.000 0.000"):  # fmt: skip
        assert not re.fullmatch(pattern, bad), bad
