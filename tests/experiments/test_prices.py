"""Prices the user gives: read strictly, looked up by model name, never guessed."""

from __future__ import annotations

import json

import pytest

from icpi.experiments.prices import Price, PriceError, gather_prices, parse_price, price_for


def test_a_price_on_the_command_line_is_dollars_per_million_tokens():
    model, price = parse_price("gpt-4o=2.50,10")
    assert (model, price) == ("gpt-4o", Price(2.5, 10.0))
    assert price.cost(1_000_000, 500_000) == pytest.approx(7.5)


@pytest.mark.parametrize("text", ["gpt-4o", "gpt-4o=2.5", "=1,2", "m=a,b", "m=1,2,3", "m=-1,2",
                                  "m=1,inf"])  # fmt: skip
def test_a_bad_price_names_the_value_and_the_form(text):
    with pytest.raises(PriceError) as caught:
        parse_price(text)
    assert repr(text) in str(caught.value) or "finite" in str(caught.value)
    assert "\n" not in str(caught.value)


def test_prices_come_from_toml_or_json_and_the_command_line_wins(tmp_path):
    toml = tmp_path / "prices.toml"
    toml.write_text('[gpt-4o]\ninput = 2.5\noutput = 10.0\n["gpt-4o-mini"]\ninput = 0.15\n'
                    'output = 0.6\n')  # fmt: skip
    prices = gather_prices(["gpt-4o=5,15"], toml)
    assert prices == {"gpt-4o": Price(5.0, 15.0), "gpt-4o-mini": Price(0.15, 0.6)}
    js = tmp_path / "prices.json"
    js.write_text(json.dumps({"gpt-3.5-turbo": {"input": 0.5, "output": 1.5}}))
    assert gather_prices([], js) == {"gpt-3.5-turbo": Price(0.5, 1.5)}


@pytest.mark.parametrize(
    "name, text, needle",
    [
        ("p.toml", "[gpt-4o]\ninput = 2.5\n", "exactly 'input' and 'output'"),
        ("p.json", '{"gpt-4o": {"input": "2.5", "output": 1}}', "must be a number"),
        ("p.json", "[1, 2]", "one table per model"),
        ("p.toml", "not toml [", "not valid toml"),
        ("p.yaml", "gpt-4o: 1", "must be .toml or .json"),
    ],
)
def test_a_bad_prices_file_is_one_clear_error(tmp_path, name, text, needle):
    path = tmp_path / name
    path.write_text(text)
    with pytest.raises(PriceError, match=needle):
        gather_prices([], path)


def test_a_model_is_priced_by_its_spec_or_its_name():
    prices = {"gpt-4o": Price(2.5, 10.0), "openai:gpt-4o@http://h/v1": Price(0.0, 0.0)}
    assert price_for(prices, "openai:gpt-4o") == Price(2.5, 10.0)
    assert price_for(prices, "openai:gpt-4o@https://api.openai.com/v1") == Price(2.5, 10.0)
    assert price_for(prices, "openai:gpt-4o@http://h/v1") == Price(0.0, 0.0)
    assert price_for(prices, "openai:gpt-4o-mini") is None  # not a prefix match
    assert price_for(prices, "embedded") is None and price_for(prices, None) is None
