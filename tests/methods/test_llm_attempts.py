"""The attempt loop every LLM method shares: the same guarantees for ICPI, ICSI, In-Weights
and the input ablation, against scripted and hostile models."""

from __future__ import annotations

import json

import numpy as np
import pytest
from method_fakes import DownModel, LinearTask, ScriptedModel, linear_task_dataset

import icpi.methods as methods
from icpi.llm.base import Completion, LanguageModel, LLMError
from icpi.methods.base import episode_rng
from icpi.methods.llm_attempts import AttemptSettings, ask, attempt_seed
from icpi.methods.prompt import parse_reply, reply_grammar

LLM_METHODS = ["icsi", "in-weights", "icpi", "icpi-state-goal"]


def start(seed=5):
    task = LinearTask()
    inst = task.sample(seed)
    return task, inst, [inst.rollout(task.theta_0)]


def method(name, model, **options):
    return methods.make(name, LinearTask(), linear_task_dataset(), model, **options)


@pytest.mark.parametrize("name", LLM_METHODS)
def test_a_malformed_reply_is_retried_at_a_seeded_temperature(name):
    task, _, history = start()
    model = ScriptedModel(["abc", "0.1 0.2 0.3"])
    proposal = method(name, model).propose(task, history, seed=3)
    info = proposal.info
    assert info["n_attempts"] == 2 and info["fallback"] is False
    first, second = info["attempts"]
    assert first["reply"] == "abc" and "expected 3" in first["parse_error"]
    assert second["parse_error"] is None and second["value"] == [0.1, 0.2, 0.3]
    assert [c["temperature"] for c in model.calls] == [0.0, 0.7]
    assert [first["seed"], second["seed"]] == [attempt_seed(3, 1, 0), attempt_seed(3, 1, 1)]
    assert [c["seed"] for c in model.calls] == [first["seed"], second["seed"]]
    assert model.calls[0]["prompt"] == info["prompt"] == model.calls[1]["prompt"]
    json.dumps(info)


@pytest.mark.parametrize("name", LLM_METHODS)
@pytest.mark.parametrize("bad", [None, 42, 1.5, b"0.1 0.2 0.3", ["0.1", "0.2", "0.3"]])
def test_a_reply_that_is_not_text_is_malformed_then_falls_back(name, bad):
    task, _, history = start()
    proposal = method(name, ScriptedModel([bad]), retries=2).propose(task, history, seed=1)
    info = proposal.info
    assert info["fallback"] is True and info["n_attempts"] == 3
    for attempt in info["attempts"]:
        assert attempt["reply"] is None and "reply is not text" in attempt["parse_error"]
    expected = episode_rng(1, history).normal(size=3) * 0.01 * task.space.width
    np.testing.assert_allclose(proposal.theta, history[0].theta + expected)
    json.dumps(info)


class NotACompletion(LanguageModel):
    """A backend whose generate returns a bare value instead of a Completion."""

    name = "bare"

    def __init__(self, value):
        self.value = value

    def generate(self, request):
        return self.value


@pytest.mark.parametrize("bare", [None, 7, "0.1 0.2 0.3"])
def test_a_backend_returning_a_bare_value_is_handled(bare):
    task, _, history = start()
    proposal = method("icsi", NotACompletion(bare)).propose(task, history, seed=0)
    if isinstance(bare, str):
        assert proposal.info["fallback"] is False
        np.testing.assert_allclose(proposal.theta, [0.1, 0.2, 0.3])
    else:
        assert proposal.info["fallback"] is True
        assert "not text" in proposal.info["attempts"][0]["parse_error"]


@pytest.mark.parametrize("name", LLM_METHODS)
def test_hostile_replies_never_leave_the_bounds(name):
    task, inst, history = start()
    hostile = ["", "nan 0 0", "0.004,-0.011,-0.060", "x" * 5000, "1e308 -1e308 1e308"]
    for seed in range(3):
        proposal = method(name, ScriptedModel(hostile), retries=4).propose(task, history, seed)
        assert np.all(proposal.theta >= task.theta_min) and np.all(proposal.theta <= task.theta_max)
        attempts = proposal.info["attempts"]
        assert len(attempts) == 5 and len(attempts[3]["reply"]) < 1100
        # the last reply parsed: far outside the bounds, clipped and said so
        assert proposal.info["fallback"] is False and proposal.info["clipped"] is True
        assert abs(proposal.info["requested_theta"][0]) > 1e300


@pytest.mark.parametrize("name", LLM_METHODS)
def test_every_attempt_records_how_it_was_asked(name):
    task, _, history = start()
    model = ScriptedModel(["bad", "0.1 0.2 0.3"], cached=True)
    info = method(name, model).propose(task, history, seed=0).info
    for attempt in info["attempts"]:
        assert set(attempt) == {"reply", "parse_error", "temperature", "seed", "round",
                                "constrained", "cached", "value", "api", "request",
                                "finish_reason", "system_fingerprint", "usage"}  # fmt: skip
        assert attempt["cached"] is True and attempt["constrained"] is False
        # a backend that says nothing about the call: recorded as unknown, not invented
        assert attempt["request"] is None and attempt["usage"] is None
    assert [a["round"] for a in info["attempts"]] == [0, 1]
    assert info["usage"] == {
        "queries": 0, "cached": 2, "prompt_tokens": 0, "completion_tokens": 0
    }  # fmt: skip
    assert "messages" not in info  # not a chat model


@pytest.mark.parametrize("name", LLM_METHODS)
def test_the_reply_grammar_is_sent_only_to_a_model_that_accepts_one(name):
    task, _, history = start()
    plain = ScriptedModel(["0.1 0.2 0.3"])  # raises if it receives a grammar
    method(name, plain).propose(task, history, seed=0)
    assert plain.calls[0]["grammar"] is None
    constrained = ScriptedModel(["0.1 0.2 0.3"], accepts_grammar=True)
    info = method(name, constrained).propose(task, history, seed=0).info
    assert constrained.calls[0]["grammar"] == reply_grammar(3)
    assert info["attempts"][0]["constrained"] is True


def test_the_scaled_int_grammar_goes_with_the_scaled_int_format():
    from icpi.methods.prompt import SCALED_INT

    task, _, history = start()
    model = ScriptedModel(["100 -50 2000"], accepts_grammar=True)
    proposal = method("icpi", model, numbers="scaled-int").propose(task, history, seed=0)
    assert model.calls[0]["grammar"] == SCALED_INT.grammar(3) != reply_grammar(3)
    np.testing.assert_allclose(proposal.info["delta"], [0.1, -0.05, 2.0])


@pytest.mark.parametrize("name", LLM_METHODS)
def test_an_endpoint_that_is_down_is_not_a_fallback(name):
    task, _, history = start()
    with pytest.raises(LLMError, match="unreachable"):
        method(name, DownModel()).propose(task, history, seed=0)


@pytest.mark.parametrize("name", LLM_METHODS)
def test_a_reply_that_repeats_an_executed_policy_is_resampled(name):
    task, inst, history = start()
    history.append(inst.rollout([0.2, 0.1, 0.0]))
    best = min(history, key=lambda r: r.cost).theta
    # the first reply re-proposes the best policy (a delta of 0 for ICPI, theta for the others)
    repeat = "0.000 0.000 0.000" if name.startswith("icpi") else " ".join(f"{x:.3f}" for x in best)
    model = ScriptedModel([repeat, "0.050 0.000 0.000"])
    proposal = method(name, model).propose(task, history, seed=2)
    assert proposal.info["repeats"] == [0] and proposal.info["fallback"] is False
    assert not any(np.array_equal(proposal.theta, r.theta) for r in history)
    stuck = method(name, ScriptedModel([repeat]), retries=2).propose(task, history, seed=2)
    assert stuck.info["repeats"] == [0, 1, 2] and stuck.info["fallback"] is True
    assert not any(np.array_equal(stuck.theta, r.theta) for r in history)
    greedy = method(name, ScriptedModel([repeat]), resample_repeats=False)
    np.testing.assert_allclose(greedy.propose(task, history, seed=2).theta, best, atol=5e-4)


@pytest.mark.parametrize("name", LLM_METHODS)
def test_a_proposal_is_a_pure_function_of_its_inputs(name):
    task, _, history = start()
    replies = ["bad", "worse", "0.1 0.2 0.3"]
    a, b = ScriptedModel(replies), ScriptedModel(replies)
    pa = method(name, a).propose(task, history, seed=4)
    pb = method(name, b).propose(task, history, seed=4)
    assert a.calls == b.calls and pa.info == pb.info
    np.testing.assert_array_equal(pa.theta, pb.theta)


def test_self_consistency_takes_the_element_wise_median_of_the_parsed_samples():
    task, _, history = start()
    model = ScriptedModel(["0.1 0.0 0.3", "bad", "0.3 0.2 0.1", "0.2 0.9 0.2", "0.0 0.1 0.5"])
    proposal = method("icpi", model, samples=5, sample_temperature=0.9).propose(task, history, 0)
    info = proposal.info
    assert info["samples"] == 5 and info["n_attempts"] == 5 and info["fallback"] is False
    assert [c["temperature"] for c in model.calls] == [0.9] * 5
    assert len({c["seed"] for c in model.calls}) == 5
    # median over the 4 that parsed
    np.testing.assert_allclose(info["delta"], [0.15, 0.15, 0.25])


def test_self_consistency_retries_a_round_without_any_parsed_sample():
    task, _, history = start()
    model = ScriptedModel(["bad", "bad", "0.1 0.2 0.3"])
    info = method("icpi", model, samples=2, retries=1).propose(task, history, 0).info
    assert info["n_attempts"] == 4 and [a["round"] for a in info["attempts"]] == [0, 0, 1, 1]
    assert [c["temperature"] for c in model.calls] == [0.7, 0.7, 0.7, 0.7]
    np.testing.assert_allclose(info["delta"], [0.1, 0.2, 0.3])


def test_the_loop_itself_with_a_parse_and_a_repeat_rule():
    seen = []
    model = ScriptedModel(["1", "2", "3"])
    answer = ask(
        model,
        "p",
        parse=lambda reply: parse_reply(reply, 1),
        settings=AttemptSettings(retries=5),
        seed=0,
        n_history=1,
        repeats=lambda value: seen.append(float(value[0])) or value[0] < 3,
    )
    assert float(answer.value[0]) == 3.0 and answer.repeats == [0, 1] and seen == [1, 2, 3]
    assert answer.record()["n_attempts"] == 3 and answer.record()["fallback"] is False


@pytest.mark.parametrize(
    "settings",
    [{"retries": -1}, {"max_tokens": 0}, {"temperature": -0.1}, {"retry_temperature": 0.0},
     {"fallback_fraction": -1.0}, {"samples": 0}, {"samples": 3, "sample_temperature": 0.0}],
)  # fmt: skip
def test_bad_settings_are_refused_by_name(settings):
    from icpi.methods.base import MethodError

    with pytest.raises(MethodError, match=next(iter(settings))):
        AttemptSettings(**settings)


def test_completion_cached_flag_is_read_from_the_completion():
    class Half(LanguageModel):
        name = "half"

        def __init__(self):
            self.n = 0

        def generate(self, request):
            self.n += 1
            return Completion("bad" if self.n == 1 else "0 0 0.1", cached=self.n == 1)

    task, _, history = start()
    info = method("icpi", Half()).propose(task, history, 0).info
    assert [a["cached"] for a in info["attempts"]] == [True, False]


@pytest.mark.parametrize("name", LLM_METHODS)
def test_a_runaway_reply_is_cut_before_it_is_parsed_and_the_cut_is_recorded(name):
    from icpi.llm.base import MAX_REPLY_CHARS

    task, _, history = start()
    huge = "0.1 0.2 0.3" + " " * (5 * MAX_REPLY_CHARS)
    info = method(name, ScriptedModel([huge])).propose(task, history, seed=0).info
    (attempt,) = info["attempts"]
    assert attempt["reply_truncated_from"] == len(huge) and attempt["value"] == [0.1, 0.2, 0.3]
    assert len(json.dumps(info)) < 20_000
