"""The ICPI prompt (paper appendix, "In-Context Policy Improvement"), its number formats and
reply parsing; ICSI reuses the same layout with cost;theta lines.

How the appendix boxes are read (the same for the ICPI, ICSI and In-Weights boxes): a line
of the box is a line of the prompt; a blank line of the LaTeX source (a paragraph break
inside the ``\\parbox``) is one line break; ``\\\\\\\\`` (two forced line breaks: the first
ends the line, the second leaves an empty one) is a blank line; the ``\\\\\\\\`` before
"Response:" separates the prompt from the reply and is not part of the prompt.

Read so, the ICPI and ICSI boxes are: the header, the format line and the instruction
separated by blank lines, one example per line (the box's blank LaTeX lines between them),
a blank line, the query.

Layout, with ``\\n`` line breaks and no trailing newline (the model continues after the ``;``)::

    <header sentence 1>
    (blank)
    Patterns are provided per-line as: INPUTS;OUTPUTS
    (blank)
    Only reply with an estimate for the OUTPUTS. OUTPUTS should be <d> values separated by spaces.
    (blank)
    <example farthest from the query>        theta e;delta_theta
    ...
    <example nearest to the query>
    (blank)
    <query theta e>;

Number formats (`NumberFormat`): ``decimal`` is the paper's, each value with 3 decimals
(``f"{x:.3f}"``), negative zero as ``0.000``; ``scaled-int`` (an option for small models,
after the scaled integers of General Pattern Machines, Mirchandani et al. 2023) writes
round(1000 x) as an integer (``-0.016`` -> ``-16``): the same 0.001 resolution without the
decimal point and leading zeros, so fewer prompt tokens; a reply is divided by 1000.

Reply rules (`parse_reply`), for a reply of dimension d. Only the first line counts: the
reply ends at its first line break of any kind (``str.splitlines``: ``\\n``, ``\\r``,
``\\x0b``, ``\\x0c``, ``\\x1c``-``\\x1e``, ``\\x85``, U+2028, U+2029). The line is stripped and the
Unicode minus U+2212 is read as ``-``. Split on whitespace, it must hold exactly d fields, each
a plain decimal number in ASCII digits (optional sign, digits, optional fraction, optional
exponent: ``-0.004``, ``+1``, ``.5``, ``2.``, ``1e-3``) with a finite value. Refused, with the
reason: a reply that is not text (None, a number); an empty line; fewer or more than d fields
(``0.1 0.2``; ``0.004 -0.011 -0.060 extra``; ``0.1 0.2 0.3 0.4`` -- the embedded model was seen
echoing the d + 2 INPUTS values, whose first d are theta, not delta_theta, so extra fields make
the reply ambiguous); a field that is not such a number (``abc``, ``--1``, ``0.1.2``, ``nan``,
``inf``, ``0x1f``, ``0.1;``, ``0.004,-0.011,-0.060`` -- commas are not the prompt's separator
and would be ambiguous with decimal commas); a number that overflows (``1e999``). A finite
value beyond the bounds is accepted here and clipped by the method.

`reply_grammar` is the GBNF grammar (llama.cpp's grammar sampler) of replies in a format:
every string it generates passes `parse_reply`, so a constrained reply always parses (and is
still parsed as strictly as any other).
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from icpi.errors import InputError

HEADER = (
    "You are a pattern generator machine. I will give you a series of patterns with INPUTS "
    "and OUTPUTS as examples. Then you will receive a new INPUTS, and you have to generate "
    "OUTPUTS following the pattern that appears in the data."
)
FORMAT_LINE = "Patterns are provided per-line as: INPUTS;OUTPUTS"
INSTRUCTION = (
    "Only reply with an estimate for the OUTPUTS. OUTPUTS should be {dim} values separated "
    "by spaces."
)

_NUMBER = re.compile(r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
_MINUS_SIGNS = {"\u2212": "-"}


class ReplyError(InputError):
    """A model reply that is not d finite numbers separated by spaces."""


def format_values(values: Sequence[float] | np.ndarray) -> str:
    """Numbers as the paper's prompt shows them: 3 decimals, separated by single spaces."""
    return " ".join(f"{float(x):z.3f}" for x in np.asarray(values, dtype=float).ravel())


#: a value of the grammar: optional minus, 1-4 integer digits, exactly 3 decimals (the prompt's)
_DECIMAL_RULE = 'num ::= "-"? [0-9] [0-9]? [0-9]? [0-9]? "." [0-9] [0-9] [0-9]'
#: a scaled integer: optional minus, 1-7 digits
_INTEGER_RULE = 'num ::= "-"? [0-9] [0-9]? [0-9]? [0-9]? [0-9]? [0-9]? [0-9]?'


@dataclass(frozen=True)
class NumberFormat:
    """How numbers are written into a prompt and read back from a reply."""

    #: "decimal" (the paper's) or "scaled-int"
    name: str
    #: a prompt value is written as value * scale, a reply value is divided by it
    scale: float
    #: digits after the decimal point (0: written as an integer)
    decimals: int
    #: the GBNF rule of one value (``num ::= ...``)
    rule: str

    def format(self, values: Sequence[float] | np.ndarray) -> str:
        """Values as the prompt shows them, separated by single spaces."""
        flat = np.asarray(values, dtype=float).ravel()
        if self.decimals:
            return " ".join(f"{float(x) * self.scale:z.{self.decimals}f}" for x in flat)
        return " ".join(str(int(round(float(x) * self.scale))) for x in flat)

    def parse(self, reply: object, dim: int) -> np.ndarray:
        """d values from a reply in this format (`parse_reply`'s rules), in task units."""
        return parse_reply(reply, dim) / self.scale

    def grammar(self, dim: int) -> str:
        """GBNF of d values in this format separated by single spaces."""
        return reply_grammar(dim, self.rule)


DECIMAL = NumberFormat("decimal", scale=1.0, decimals=3, rule=_DECIMAL_RULE)
SCALED_INT = NumberFormat("scaled-int", scale=1000.0, decimals=0, rule=_INTEGER_RULE)
#: the number formats by option value
NUMBER_FORMATS = {f.name: f for f in (DECIMAL, SCALED_INT)}


def reply_grammar(dim: int, rule: str = _DECIMAL_RULE) -> str:
    """GBNF of exactly `dim` numbers (`rule` defines ``num``) separated by single spaces."""
    if dim < 1:
        raise ValueError(f"a reply holds at least one number, got dim={dim}")
    return "root ::= num" + ' " " num' * (dim - 1) + "\n" + rule + "\n"


def build_prompt(
    example_inputs: np.ndarray,
    example_labels: np.ndarray,
    query_input: np.ndarray,
    numbers: NumberFormat = DECIMAL,
) -> str:
    """The ICPI prompt for examples given in the order they are to appear (nearest last).

    `example_inputs` is (k, m) of the INPUTS (ICPI: [theta, e], m = d + 2), `example_labels`
    (k, d) of the OUTPUTS (ICPI: delta_theta), `query_input` (m,) of the query's INPUTS.
    """
    example_inputs = np.atleast_2d(np.asarray(example_inputs, dtype=float))
    example_labels = np.atleast_2d(np.asarray(example_labels, dtype=float))
    if len(example_inputs) != len(example_labels):
        raise ValueError(
            f"{len(example_inputs)} example inputs but {len(example_labels)} example labels"
        )
    dim = example_labels.shape[1]
    lines = [
        f"{numbers.format(v)};{numbers.format(delta)}"
        for v, delta in zip(example_inputs, example_labels, strict=True)
    ]
    parts = [
        HEADER,
        FORMAT_LINE,
        INSTRUCTION.format(dim=dim),
        "\n".join(lines),
        f"{numbers.format(query_input)};",
    ]
    return "\n\n".join(parts)


def parse_reply(reply: object, dim: int) -> np.ndarray:
    """Read exactly d finite numbers from a reply (rules above) or raise ReplyError."""
    if not isinstance(reply, str):
        raise ReplyError(f"reply is not text: {_clip(repr(reply))} ({type(reply).__name__})")
    lines = reply.splitlines()
    line = lines[0] if lines else ""
    for sign, ascii_sign in _MINUS_SIGNS.items():
        line = line.replace(sign, ascii_sign)
    fields = line.split()
    if not fields:
        raise ReplyError("empty reply")
    if len(fields) != dim:
        raise ReplyError(f"expected {dim} numbers, got {len(fields)} field(s): {_clip(line)!r}")
    values = []
    for i, field in enumerate(fields):
        if not _NUMBER.fullmatch(field):
            raise ReplyError(f"field {i + 1} {_clip(field)!r} is not a decimal number")
        value = float(field)
        if not math.isfinite(value):
            raise ReplyError(f"field {i + 1} {_clip(field)!r} is not finite")
        values.append(value)
    return np.array(values)


def _clip(text: str, limit: int = 80) -> str:
    return text if len(text) <= limit else text[:limit] + "..."
