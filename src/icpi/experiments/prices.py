"""Token prices given by the user, and what a run's tokens cost at them.

icpi knows no price: list prices change, differ between accounts and discounts (batch, cached
input), so every cost it prints comes from prices the user gave, in US dollars per million
tokens, for input (prompt) and output (completion) tokens:

* on the command line, ``--price MODEL=IN,OUT`` (repeatable), e.g. ``--price gpt-4o=2.50,10.00``;
* in a file, ``--prices FILE`` (``.toml`` or ``.json``), one table per model::

      # prices.toml: US dollars per million tokens
      [gpt-4o]
      input = 2.50
      output = 10.00

  or the same as JSON: ``{"gpt-4o": {"input": 2.50, "output": 10.00}}``.

MODEL is the model's own name as in its spec (``gpt-4o`` for ``openai:gpt-4o@URL``), or a whole
spec to tell two endpoints of one model apart; a price on the command line overrides the file's.
A model without a price has no cost (the report and the dry run say so), never a guessed one.
"""

from __future__ import annotations

import json
import math
import tomllib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

from icpi.errors import InputError

#: tokens a price is given per
PER_TOKENS = 1_000_000


class PriceError(InputError):
    """A price that cannot be read (names the value and the accepted form)."""


@dataclass(frozen=True)
class Price:
    """US dollars per million input and output tokens."""

    input: float
    output: float

    def cost(self, input_tokens: float, output_tokens: float) -> float:
        """Dollars for that many tokens."""
        return (input_tokens * self.input + output_tokens * self.output) / PER_TOKENS


def _dollars(value: object, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise PriceError(f"{where} must be a number of dollars per million tokens, got {value!r}")
    if not (math.isfinite(value) and value >= 0):
        raise PriceError(f"{where} must be a finite number >= 0, got {value!r}")
    return float(value)


def parse_price(text: str) -> tuple[str, Price]:
    """``"gpt-4o=2.50,10.00"`` -> ("gpt-4o", Price(2.5, 10.0))."""
    form = "MODEL=IN,OUT in dollars per million input and output tokens, e.g. gpt-4o=2.50,10.00"
    model, eq, values = str(text).partition("=")
    parts = values.split(",")
    if not eq or not model.strip() or len(parts) != 2:
        raise PriceError(f"--price {text!r} is not {form}")
    try:
        numbers = [float(p) for p in parts]
    except ValueError:
        raise PriceError(f"--price {text!r} is not {form}") from None
    where = f"--price {text!r}"
    return model.strip(), Price(_dollars(numbers[0], where), _dollars(numbers[1], where))


def load_prices(path: str | Path) -> dict[str, Price]:
    """The prices of a ``.toml`` or ``.json`` file (module docstring)."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise PriceError(f"cannot read the prices file {path}: {exc}") from None
    try:
        if path.suffix.lower() == ".toml":
            data = tomllib.loads(raw.decode("utf-8"))
        elif path.suffix.lower() == ".json":
            data = json.loads(raw)
        else:
            raise PriceError(f"prices file {path} must be .toml or .json")
    except (tomllib.TOMLDecodeError, ValueError) as exc:
        raise PriceError(f"prices file {path} is not valid {path.suffix[1:]}: {exc}") from None
    if not isinstance(data, dict):
        raise PriceError(f"prices file {path} must hold one table per model")
    prices = {}
    for model, entry in data.items():
        if not isinstance(entry, dict) or set(entry) != {"input", "output"}:
            raise PriceError(
                f"prices file {path}: model {model!r} must have exactly 'input' and 'output' "
                f"(dollars per million tokens), got {entry!r}"
            )
        where = f"prices file {path}: {model!r}"
        prices[str(model)] = Price(
            _dollars(entry["input"], f"{where} input"), _dollars(entry["output"], f"{where} output")
        )
    return prices


def gather_prices(given: Iterable[str] = (), file: str | Path | None = None) -> dict[str, Price]:
    """The prices of a ``--prices FILE`` and ``--price`` options (the options win)."""
    prices = load_prices(file) if file is not None else {}
    for text in given:
        model, price = parse_price(text)
        prices[model] = price
    return prices


def price_for(prices: Mapping[str, Price], spec: str | None) -> Price | None:
    """The price of the model of `spec`: by its whole spec, else by its model name."""
    if spec is None:
        return None
    if spec in prices:
        return prices[spec]
    from icpi.llm import LLMError, spec_model_name

    try:
        return prices.get(spec_model_name(spec))
    except LLMError:
        return None
