"""The dry run's counts of rollouts and LLM queries, and where its times come from."""

from __future__ import annotations

import pytest
from experiment_fakes import FakeLLMMethod, FakeTask, HalfwayMethod, NoisyMethod
from report_fakes import episode

from icpi.experiments import TaskPlan, estimate
from icpi.experiments.estimate import format_seconds


def plans(models=("embedded",)):
    methods = {"halfway": HalfwayMethod(), "noisy": NoisyMethod()}
    methods |= {("fake-llm", model): FakeLLMMethod() for model in models}
    return [TaskPlan(task=FakeTask(), methods=methods, models=models)]


def by_key(result):
    return {(line.method, line.model): line for line in result.lines}


def test_counts_every_episode_and_each_llm_method_once_per_model():
    result = estimate.estimate(
        plans(("embedded", "openai:x@http://h/v1")),
        instances=range(4),
        iterations=5,
        models=["embedded", "openai:x@http://h/v1"],
    )
    lines = by_key(result)
    assert set(lines) == {
        ("halfway", None), ("noisy", None), ("fake-llm", "embedded"),
        ("fake-llm", "openai:x@http://h/v1"),
    }  # fmt: skip
    assert all(line.rollouts == 4 * 6 for line in result.lines)
    assert result.rollouts == 4 * 4 * 6
    assert result.llm_proposals == 2 * 4 * 5
    assert lines[("halfway", None)].proposals == 4 * 5 and lines[("halfway", None)].queries == 0
    assert lines[("fake-llm", "openai:x@http://h/v1")].propose_source == "guess"
    assert lines[("fake-llm", "embedded")].propose_source == "embedded model"
    assert any("guess" in note for note in result.notes)
    # the fake methods are measured nowhere: said, and counted as 0 s
    assert any("halfway" in note and "0 s" in note for note in result.notes)
    assert all(line.rollout_source == "measured now" for line in result.lines)


def test_resume_counts_what_is_left_and_uses_the_runs_own_times():
    existing = []
    for seed in (0, 1):  # finished episodes
        existing += episode("fake", "halfway", seed, [0.5, 0.4, 0.3, 0.2])
    existing += episode("fake", "halfway", 2, [0.5, 0.4])  # stopped after iteration 1
    existing += episode("fake", "noisy", 0, [0.5, None])  # failed: finished
    for i, r in enumerate(existing):
        r["rollout_s"], r["propose_s"] = 0.25, (0.0 if r["iteration"] == 0 else 2.0 + i % 2)
    result = estimate.estimate(
        plans(), instances=[0, 1, 2], iterations=3, models=["embedded"], existing=existing
    )
    lines = by_key(result)
    halfway = lines[("halfway", None)]
    # instance 2 replays its 2 rollouts and runs 2 more; its 2 proposals are left
    assert (halfway.rollouts, halfway.proposals) == (4, 2)
    assert halfway.rollout_source == "recorded" and halfway.propose_source == "recorded"
    median = sorted(r["propose_s"] for r in existing if r["method"] == "halfway" and r["iteration"])
    assert halfway.seconds == pytest.approx(4 * 0.25 + 2 * median[len(median) // 2])
    noisy = lines[("noisy", None)]
    assert (noisy.rollouts, noisy.proposals) == (2 * 4, 2 * 3)


def test_measured_times_are_used_for_known_methods(monkeypatch):
    monkeypatch.setitem(estimate.MEASURED_PROPOSE_S, "noisy", 0.5)
    monkeypatch.setitem(estimate.QUERIES_PER_PROPOSAL, "fake-llm", 1.5)
    monkeypatch.setattr(estimate, "EMBEDDED_QUERY_S", 4.0)
    monkeypatch.setattr(estimate, "measure_rollout", lambda task, seed: 0.1)
    result = estimate.estimate(plans(), instances=[0, 1], iterations=10, models=["embedded"])
    lines = by_key(result)
    assert lines[("noisy", None)].seconds == pytest.approx(2 * 11 * 0.1 + 2 * 10 * 0.5)
    assert lines[("noisy", None)].propose_source == "measured here"
    llm = lines[("fake-llm", "embedded")]
    assert llm.propose_source == "embedded model" and llm.queries == pytest.approx(30)
    assert llm.seconds == pytest.approx(2 * 11 * 0.1 + 2 * 10 * 1.5 * 4.0)
    assert result.seconds == pytest.approx(sum(line.seconds for line in result.lines))


def test_seconds_read_as_hours_minutes_seconds():
    assert format_seconds(40.4) == "40 s"
    assert format_seconds(750) == "12 min 30 s"
    assert format_seconds(3 * 3600 + 5 * 60 + 20) == "3 h 05 min"


def test_queries_per_proposal_count_the_recorded_attempts():
    records = [
        {"method": "icpi", "proposal": {"attempts": [{"reply": "x"}, {"reply": "1 2"}]}},
        {"method": "icpi", "proposal": {"attempts": [{"reply": "1 2"}]}},
        {"method": "icsi", "proposal": {"attempts": 3}},  # older records: a count
        {"method": "halfway", "proposal": None},
    ]
    assert estimate.queries_per_proposal(records) == {"icpi": 1.5, "icsi": 3.0}


def test_free_text_replies_cost_about_two_queries_per_proposal():
    constrained = estimate.estimate(plans(), instances=[0], iterations=4, models=["embedded"])
    free = [TaskPlan(task=p.task, methods=p.methods, model_options={"constrain": "off"})
            for p in plans()]  # fmt: skip
    unconstrained = estimate.estimate(free, instances=[0], iterations=4, models=["embedded"])
    assert by_key(constrained)[("fake-llm", "embedded")].queries == pytest.approx(4 * 1.7)
    assert by_key(unconstrained)[("fake-llm", "embedded")].queries == pytest.approx(4 * 2.0)


def test_a_method_that_does_not_resample_repeats_asks_once_per_proposal():
    # the paper's loop (resample_repeats=false): one query per proposal, whatever the replies
    options = {"fake-llm": {"resample_repeats": False}}
    for model_options in ({}, {"constrain": "off"}):
        paper_loop = [TaskPlan(task=p.task, methods=p.methods, options=options,
                               model_options=model_options) for p in plans()]  # fmt: skip
        lines = by_key(
            estimate.estimate(paper_loop, instances=[0], iterations=4, models=["embedded"])
        )
        assert lines[("fake-llm", "embedded")].queries == pytest.approx(4 * 1.0)
        # the bounds still cover every retry of an unusable reply
        assert lines[("fake-llm", "embedded")].queries_high == pytest.approx(4 * 4)


@pytest.mark.parametrize("preset", ["paper", "ablations"])
def test_the_paper_presets_dry_run_counts_one_query_per_proposal(preset):
    from icpi.experiments.settings import resolve_benchmark

    for given, rate in (((), 1.0), (("resample_repeats=true",), 1.7)):
        settings = resolve_benchmark(preset=preset, tasks=["slide"], instances=2, options=given)
        result = estimate.estimate(
            settings.plan_request()(), instances=settings.seeds, iterations=settings.iterations,
            models=list(settings.models), measure=False, tokens=False,
        )  # fmt: skip
        llm = [line for line in result.lines if line.model is not None]
        assert llm and all(line.proposals == 2 * 20 for line in llm)
        assert all(line.queries == pytest.approx(rate * line.proposals) for line in llm), given


# --------------------------------------------------- tokens and cost, against a real run


def test_the_dry_run_s_counts_match_a_run_on_a_fake_openai(tmp_path, monkeypatch):
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "llm"))
    from fake_openai import FakeOpenAI

    from icpi.experiments import build_plans, read_results, run_benchmark
    from icpi.experiments.prices import Price

    fake = FakeOpenAI()
    monkeypatch.setenv("OPENAI_API_KEY", "sk-test")
    spec = f"openai:gpt-4o@{fake.url}"
    methods = ["icpi", "icsi", "in-weights", "knn-5"]
    seeds, k = [0, 1], 4
    try:
        plans = build_plans(["slide"], methods, models=[spec], model_options={"cache": False})
        predicted = estimate.estimate(
            plans, instances=seeds, iterations=k, models=[spec], measure=False,
            prices={"gpt-4o": Price(2.5, 10.0)},
        )  # fmt: skip
        run_benchmark(plans, instances=seeds, iterations=k, out=tmp_path)
    finally:
        fake.close()
    records = read_results(tmp_path)
    lines = {line.method: line for line in predicted.lines}
    for method in ("icpi", "icsi", "in-weights"):
        mine = [r["proposal"] for r in records if r["method"] == method and r["proposal"]]
        line = lines[method]
        queries = sum(p["usage"]["queries"] for p in mine)
        # proposals exactly; queries within the dry run's bounds
        assert line.proposals == len(mine) == len(seeds) * k
        assert line.queries_low <= queries <= line.queries_high
        # the prompts the dry run built cost what the real prompts cost (the fake counts
        # what it was sent with gpt-4o's own encoding): per first query of each proposal
        sent = sum(p["attempts"][0]["usage"]["prompt_tokens"] for p in mine)
        assert line.prompt_tokens == pytest.approx(sent, rel=0.03), method
        assert line.token_source == "exact (o200k_base)"
        reply = line.output_tokens / line.queries
        real = [a["usage"]["completion_tokens"] for p in mine for a in p["attempts"]]
        assert reply == pytest.approx(sum(real) / len(real), rel=0.25), method
        assert line.cost() == pytest.approx(
            (line.input_tokens * 2.5 + line.output_tokens * 10.0) / 1e6
        )
    assert lines["knn-5"].input_tokens is None and lines["knn-5"].queries == 0
    # resuming: what is left of a stopped run is counted from its records
    stopped = [r for r in records if not (r["instance"] == 1 and r["iteration"] > 1)]
    left = estimate.estimate(
        plans, instances=seeds, iterations=k, models=[spec], existing=stopped, measure=False
    )
    icsi = {line.method: line for line in left.lines}["icsi"]
    assert icsi.proposals == k - 1  # instance 1 stopped after its first proposal
    recorded = [len(p["attempts"]) for r in stopped if r["method"] == "icsi"
                for p in [r["proposal"]] if p]  # fmt: skip
    assert icsi.queries == pytest.approx((k - 1) * sum(recorded) / len(recorded))
