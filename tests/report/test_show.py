"""`icpi show`: an episode's iterations, and one proposal in full (the exact prompt with its
examples' distances, every reply, parse result, temperature, cache; the outcome)."""

from __future__ import annotations

import json

import pytest
from report_fakes import icpi_run, run_records

from icpi.report import ShowError
from icpi.report import show_text as show
from icpi.report.summary import load_run


@pytest.fixture(autouse=True)
def fake_task(monkeypatch):
    """The fake task registered, so that its parameters are named (x [m], y [m])."""
    from experiment_fakes import FakeTask, register_task

    register_task(monkeypatch, "fake", FakeTask)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    return icpi_run(tmp_path_factory.mktemp("show") / "run")


def records(folder):
    return [json.loads(line) for line in (folder / "results.jsonl").read_text().splitlines()]


def test_a_proposal_shows_the_exact_prompt_with_each_example_and_its_distance(run):
    text = show(run, task="fake", method="icpi", instance=0, iteration=1)
    record = next(r for r in records(run) if r["method"] == "icpi" and r["iteration"] == 1)
    proposal = record["proposal"]
    # every prompt line stands after the gutter as it was sent, in order
    lines = [line for line in text.splitlines() if " | " in line or line.endswith(" |")]
    sent = [line.split(" | ", 1)[1] if " | " in line else "" for line in lines]
    assert sent == proposal["prompt"].split("\n")
    # the examples are marked with their dataset index and distance, in the prompt's order
    marked = [line.split(" | ")[0].strip() for line in lines if "d=" in line]
    expected = [f"#{i} d={d:.3f}" for i, d in zip(proposal["neighbours"],
                                                  proposal["distances"], strict=True)]  # fmt: skip
    assert marked == expected and len(marked) == 3
    # the marks sit on the example lines themselves
    example_lines = proposal["prompt"].split("\n\n")[3].split("\n")
    assert [s for line, s in zip(lines, sent, strict=True) if "d=" in line] == example_lines


def test_a_proposal_shows_every_attempt_with_its_parse_result_temperature_and_source(run):
    text = show(run, task="fake", method="icpi", instance=0, iteration=1)
    assert "attempts (2: 0 from the response cache, 2 model calls)" in text
    assert "1. round 0, temperature 0.0, seed " in text and "model call" in text
    assert 'reply:  "nonsense"' in text
    assert "refused: expected 2 numbers, got 1 field(s)" in text
    assert "2. round 1, temperature 0.7" in text
    assert 'reply:  "0.05 -0.05"' in text and "parsed: 0.050 -0.050" in text
    assert "requested: x " in text and " m, y " in text  # named parameters with units
    assert "cost " in text and "best so far" in text


def test_a_reply_served_again_is_shown_as_coming_from_the_cache(tmp_path):
    from report_fakes import ScriptedModel

    model = ScriptedModel(["nonsense", "0.05 -0.05"])
    icpi_run(tmp_path / "first", model=model, iterations=2)
    asked = model.calls
    again = icpi_run(tmp_path / "again", model=model, iterations=2)  # an identical rerun
    assert model.calls == asked
    text = show(again, method="icpi", iteration=1)
    assert "attempts (2: 2 from the response cache, 0 model calls)" in text
    assert text.count("from the response cache") == 3  # the heading and both attempts


def test_the_episode_view_is_a_table_of_every_iteration_under_named_parameters(run):
    text = show(run, task="fake", method="icpi", instance=0)
    header = next(line for line in text.splitlines() if line.startswith("it "))
    assert "x [m]" in header and "y [m]" in header and "cost [m]" in header
    assert "LLM" in header
    rows = [line for line in text.splitlines() if line[:3].strip().isdigit()]
    assert [int(r.split()[0]) for r in rows] == [0, 1, 2, 3]
    assert "2 requests" in rows[1]
    assert "status complete" in text and "--iteration K (1..3)" in text
    assert "\x1b[" not in text  # plain text: no terminal codes


def test_values_are_taken_when_the_run_holds_one_and_refused_by_name_otherwise(run):
    with pytest.raises(ShowError, match="several methods.*halfway, icpi.*--method"):
        show(run, instance=0)
    with pytest.raises(ShowError, match="no method 'knn-5'.*halfway, icpi"):
        show(run, method="knn-5")
    with pytest.raises(ShowError, match="no instance 7.*its instances: 0"):
        show(run, method="icpi", instance=7)
    with pytest.raises(ShowError, match="no iteration 9"):
        show(run, method="icpi", iteration=9)
    assert "task fake, method halfway" in show(run, method="halfway")


def test_iteration_zero_and_methods_without_llm_are_shown_too(run):
    assert "executes theta_0" in show(run, method="icpi", iteration=0)
    text = show(run, method="halfway", iteration=2)
    assert "prompt" not in text and "executed:  x " in text


def test_records_without_prompts_or_units_still_show(tmp_path):
    folder = tmp_path / "old"
    folder.mkdir()
    lines = run_records({("mystery", "gpt", "unknown-task"): [0.2]}, iterations=2)
    (folder / "results.jsonl").write_text("".join(json.dumps(r) + "\n" for r in lines))
    text = show(folder, iteration=1)
    assert "theta1" not in text  # the proposal view names what it knows
    assert "executed:  (0.100, 0.200)" in text
    assert "task unknown-task, method mystery" in show(load_run(folder).folder)
