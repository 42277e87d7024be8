"""The runner against interruption, truncation, mismatched folders and leaked seeds."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest
from experiment_fakes import (
    CountingMethod,
    CrashAtMethod,
    FakeInstance,
    FakeLLMMethod,
    FakeTask,
    HalfwayMethod,
    InterruptAfter,
    NoisyMethod,
    fake_dataset,
)

from icpi.experiments import (
    NumericsWarning,
    ResumeError,
    RunnerError,
    TaskPlan,
    run_benchmark,
)
from icpi.experiments.store import (
    FORMAT,
    RECORD_FIELDS,
    StoreError,
    TruncatedLineWarning,
    read_results,
)
from icpi.tasks.numerics import EXACT

INSTANCES = [0, 1, 2]
K = 6
#: fields that legitimately differ between two runs of the same benchmark
TIMING = ("propose_s", "rollout_s", "time")


def plans(methods=None, dataset=None, models=("fake",)):
    task = FakeTask()
    methods = methods or {
        "halfway": HalfwayMethod(),
        "noisy": NoisyMethod(),
        "fake-llm": FakeLLMMethod(),
    }
    return [TaskPlan(task=task, methods=methods, dataset=dataset, models=models)]


def strip(records):
    return [{k: v for k, v in r.items() if k not in TIMING} for r in records]


def lines(path):
    return path.read_text().splitlines()


@pytest.fixture
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("reference")
    path = run_benchmark(plans(), instances=INSTANCES, iterations=K, out=out)
    return read_results(path)


def test_records_hold_every_field_and_the_same_start(reference):
    assert len(reference) == 3 * len(INSTANCES) * (K + 1)
    for record in reference:
        assert tuple(record) == RECORD_FIELDS
    starts = [r for r in reference if r["iteration"] == 0]
    assert {tuple(r["theta"]) for r in starts} == {tuple(FakeTask.theta_0)}
    assert all(r["proposal"] is None for r in starts)
    llm = [r for r in reference if r["method"] == "fake-llm" and r["iteration"] > 0]
    assert all(r["model"] == "fake" and "prompt" in r["proposal"] for r in llm)
    assert all(r["model"] is None for r in reference if r["method"] != "fake-llm")


def test_best_cost_is_the_running_minimum(reference):
    for method in ("halfway", "noisy", "fake-llm"):
        for seed in INSTANCES:
            recs = [r for r in reference if r["method"] == method and r["instance"] == seed]
            costs = [r["cost"] for r in recs]
            assert [r["best_cost"] for r in recs] == list(np.minimum.accumulate(costs))
            best = recs[-1]["best_iteration"]
            assert costs[best] == recs[-1]["best_cost"]


def test_clipped_proposals_are_recorded(reference):
    # FakeLLMMethod overshoots at its second proposal; theta must be inside the bounds
    clipped = [r for r in reference if r["clipped"]]
    assert clipped
    for r in clipped:
        assert r["theta"] != r["requested_theta"]
        assert np.all(np.array(r["theta"]) <= FakeTask.space.high)


@pytest.mark.numerics
@pytest.mark.parametrize("budget", [0, 1, 4, 7, 13])
def test_interrupted_run_resumes_to_identical_records(tmp_path, reference, budget):
    counter: dict = {}
    left = {"left": budget}
    methods = {
        "halfway": HalfwayMethod(),
        "noisy": InterruptAfter(NoisyMethod(), left),
        "fake-llm": CountingMethod(FakeLLMMethod(), counter),
    }
    with pytest.raises(KeyboardInterrupt):
        run_benchmark(plans(methods), instances=INSTANCES, iterations=K, out=tmp_path)  # fmt: skip
    before = read_results(tmp_path)
    assert 0 < len(before) < len(reference)
    asked_before = counter.get("n", 0)

    counter_after: dict = {}
    methods = {
        "halfway": HalfwayMethod(),
        "noisy": NoisyMethod(),
        "fake-llm": CountingMethod(FakeLLMMethod(), counter_after),
    }
    run_benchmark(plans(methods), instances=INSTANCES, iterations=K, out=tmp_path)
    after = read_results(tmp_path)
    # nothing lost, nothing duplicated, and the records are those of an uninterrupted run
    assert after[: len(before)] == before
    key = lambda r: (r["task"], r["method"], r["instance"], r["iteration"])  # noqa: E731
    assert len({key(r) for r in after}) == len(after)
    assert sorted(strip(after), key=key) == sorted(strip(reference), key=key)
    # no proposal of the LLM method is asked for twice
    assert asked_before + counter_after.get("n", 0) == len(INSTANCES) * K


def test_running_a_finished_folder_again_changes_nothing(tmp_path):
    run_benchmark(plans(), instances=INSTANCES, iterations=K, out=tmp_path)
    before = (tmp_path / "results.jsonl").read_bytes()
    counter: dict = {}
    methods = {"halfway": HalfwayMethod(), "noisy": NoisyMethod(),
               "fake-llm": CountingMethod(FakeLLMMethod(), counter)}  # fmt: skip
    run_benchmark(plans(methods), instances=INSTANCES, iterations=K, out=tmp_path)
    assert (tmp_path / "results.jsonl").read_bytes() == before
    assert counter == {}


def test_truncated_last_line_is_dropped_with_a_warning_and_redone(tmp_path, reference):
    left = {"left": 5}
    methods = {"halfway": HalfwayMethod(), "noisy": InterruptAfter(NoisyMethod(), left),
               "fake-llm": FakeLLMMethod()}  # fmt: skip
    with pytest.raises(KeyboardInterrupt):
        run_benchmark(plans(methods), instances=INSTANCES, iterations=K, out=tmp_path)  # fmt: skip
    path = tmp_path / "results.jsonl"
    complete = lines(path)
    # simulate a kill in the middle of writing the next record
    path.write_text("\n".join(complete) + "\n" + complete[-1][: len(complete[-1]) // 2])
    with pytest.warns(TruncatedLineWarning, match="cut off"):
        assert len(read_results(path)) == len(complete)
    with pytest.warns(TruncatedLineWarning):
        run_benchmark(plans(), instances=INSTANCES, iterations=K, out=tmp_path)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        after = read_results(path)
    assert all(json.loads(line) for line in lines(path))
    assert sorted(map(json.dumps, strip(after))) == sorted(map(json.dumps, strip(reference)))


def test_a_corrupted_line_in_the_middle_is_refused(tmp_path):
    run_benchmark(plans(), instances=[0], iterations=2, out=tmp_path)
    path = tmp_path / "results.jsonl"
    content = lines(path)
    content[1] = content[1][:10]
    path.write_text("\n".join(content) + "\n")
    with pytest.raises(StoreError, match="line 2"):
        read_results(path)


def test_duplicated_records_are_refused(tmp_path):
    path = run_benchmark(plans(), instances=[0], iterations=2, out=tmp_path)
    content = lines(path)
    path.write_text("\n".join(content + content[-1:]) + "\n")
    with pytest.raises(StoreError, match="duplicated"):
        run_benchmark(plans(), instances=[0], iterations=2, out=tmp_path)


def test_resume_refuses_a_different_config_and_names_the_keys(tmp_path):
    run_benchmark(plans(), instances=[0, 1], iterations=2, out=tmp_path)
    with pytest.raises(RunnerError) as err:
        run_benchmark(plans(), instances=[0, 1, 2], iterations=3, out=tmp_path)
    message = str(err.value)
    assert "instances" in message and "iterations" in message
    assert "model" not in message.split("(")[0]
    with pytest.raises(RunnerError, match="model"):
        run_benchmark(plans(models=("other",)), instances=[0, 1], iterations=2, out=tmp_path)


def interrupted(tmp_path, change=None, task=None):
    """A noisy-method run stopped after iteration 2, its records passed through `change`."""
    methods = {"noisy": InterruptAfter(NoisyMethod(), {"left": 2})}
    with pytest.raises(KeyboardInterrupt):
        run_benchmark([TaskPlan(task=task or FakeTask(), methods=methods)], instances=[0],
                      iterations=K, out=tmp_path)  # fmt: skip
    path = tmp_path / "results.jsonl"
    records = [json.loads(line) for line in lines(path)]
    for record in records:
        if change is not None:
            change(record)
    path.write_text("".join(json.dumps(r) + "\n" for r in records))
    return records


def resume(tmp_path, task=None):
    return run_benchmark([TaskPlan(task=task or FakeTask(), methods={"noisy": NoisyMethod()})],
                         instances=[0], iterations=K, out=tmp_path)  # fmt: skip


@pytest.mark.numerics
def test_resume_on_the_same_numerics_must_reproduce_bit_for_bit(tmp_path):
    """A difference far inside the tolerance is refused on the numerics that recorded it:
    there only a change of code or physics can make one."""

    def nudge(record):
        if record["iteration"] == 2:
            record["cost"] += 1e-15

    interrupted(tmp_path, nudge)
    with pytest.raises(ResumeError) as err:
        resume(tmp_path)
    message = str(err.value)
    assert "iteration 2" in message and "on the numerics that recorded it" in message
    assert "identical bits" in message and "code or physics" in message and "new --out" in message


def elsewhere(record):
    record["numerics"] = {"id": "0123456789ab", "cpu": "elsewhere", "numpy": "0.0"}


@pytest.mark.numerics
@pytest.mark.parametrize("records", ["elsewhere", "unknown"])
def test_resume_on_other_numerics_accepts_the_tolerance_and_records_it(tmp_path, records):
    """Records of another machine (or of an older format, which does not say) resume when
    re-executed outcomes are within the task's tolerance; the next record notes the replay."""
    shift = 0.5 * FakeTask.outcome_tolerance.atol

    def moved(record):
        if records == "elsewhere":
            elsewhere(record)
        else:
            for key in ("numerics", "replay", "api", "format"):  # a format-2 record
                del record[key]
        record["cost"] += shift
        record["best_cost"] += shift

    before = interrupted(tmp_path, moved)
    with pytest.warns(NumericsWarning, match="2 sets of numerics"):
        resume(tmp_path)
    after = read_results(tmp_path)
    assert len(after) == K + 1 and [r["cost"] for r in after[:3]] == [r["cost"] for r in before]
    note = after[3]["replay"]
    assert note["iterations"] == 3 and note["identical"] == 0
    assert note["recorded_numerics"] == (["0123456789ab"] if records == "elsewhere" else [None])
    assert note["max_difference"]["cost"] == pytest.approx(shift, rel=1e-3)
    assert note["tolerance"] == FakeTask.outcome_tolerance.atol and note["unit"] == "m"
    assert all(r["replay"] is None for r in after[4:])
    # the episode went on from the recorded history: its best cost is the running minimum of
    # the costs in the file
    costs = [r["cost"] for r in after]
    assert [r["best_cost"] for r in after] == list(np.minimum.accumulate(costs))


@pytest.mark.numerics
def test_resume_on_other_numerics_refuses_beyond_the_tolerance(tmp_path):
    def moved(record):
        elsewhere(record)
        if record["iteration"] == 1:
            record["error"][0] += 5 * FakeTask.outcome_tolerance.atol

    interrupted(tmp_path, moved)
    with pytest.raises(ResumeError) as err:
        resume(tmp_path)
    message = str(err.value)
    assert "\n" not in message
    for needle in ("iteration 1", "5e-12 m apart", "beyond the task's tolerance of 1e-12 m",
                   "Likely cause: the numerics changed (cpu: elsewhere ->", "numpy: 0.0 ->",
                   "Recorded on numerics 0123456789ab (elsewhere", "; now ",
                   "Way forward: resume where the numerics match", "new --out"):  # fmt: skip
        assert needle in message, (needle, message)


def test_a_change_far_beyond_the_tolerance_is_named_a_change_of_physics(tmp_path):
    def moved(record):
        elsewhere(record)
        if record["iteration"] == 2:
            record["cost"] += 1e-3

    interrupted(tmp_path, moved)
    with pytest.raises(ResumeError, match=r"1e\+09 times the tolerance.*most likely changed"):
        resume(tmp_path)


def test_a_task_without_a_measured_tolerance_resumes_elsewhere_only_bit_for_bit(tmp_path):
    class Unmeasured(FakeTask):
        outcome_tolerance = EXACT

    def moved(record):
        elsewhere(record)
        record["cost"] += 1e-16 * record["cost"] * 4

    interrupted(tmp_path, lambda r: elsewhere(r), Unmeasured())
    with pytest.warns(NumericsWarning):
        resume(tmp_path, Unmeasured())  # identical bits on other numerics: accepted
    assert read_results(tmp_path)[3]["replay"]["identical"] == 3
    interrupted(tmp_path / "b", moved, Unmeasured())
    with pytest.raises(ResumeError, match="declares no outcome_tolerance.*numerics_spread"):
        resume(tmp_path / "b", Unmeasured())


def test_resume_refuses_a_record_whose_policy_no_longer_executes_as_recorded(tmp_path):
    def moved(record):
        if record["iteration"] == 1:
            record["theta"] = [0.123, 0.456]

    interrupted(tmp_path, moved)
    with pytest.raises(ResumeError, match="policy bounds changed"):
        resume(tmp_path)


def test_training_seeds_are_refused_as_evaluation_instances(tmp_path):
    dataset = fake_dataset(FakeTask(), seeds=(1, 7))
    with pytest.raises(RunnerError, match=r"evaluation seeds 1 of task 'fake'.*starting at 8"):
        run_benchmark(plans(dataset=dataset), instances=[0, 1, 2], iterations=2, out=tmp_path)
    assert not (tmp_path / "results.jsonl").exists()
    run_benchmark(plans(dataset=dataset), instances=[8, 9], iterations=2, out=tmp_path)


@pytest.mark.parametrize(
    ("instances", "iterations", "match"),
    [([], 3, "at least one"), ([0, 0], 3, "distinct"), ([-1], 3, "non-negative"),
     ([0], 0, ">= 1"), ([0], 2.5, "integer")],
)  # fmt: skip
def test_bad_requests_are_refused(tmp_path, instances, iterations, match):
    with pytest.raises(RunnerError, match=match):
        run_benchmark(plans(), instances=instances, iterations=iterations, out=tmp_path)


def test_a_failed_rollout_is_recorded_and_ends_the_episode(tmp_path):
    methods = {"crash": CrashAtMethod(at=3), "halfway": HalfwayMethod()}
    path = run_benchmark(plans(methods), instances=[0, 1], iterations=K, out=tmp_path)
    records = read_results(path)
    crash = [r for r in records if r["method"] == "crash" and r["instance"] == 0]
    assert [r["iteration"] for r in crash] == [0, 1, 2, 3]
    last = crash[-1]
    assert last["failed"] and last["cost"] is None and last["error"] is None
    assert "SimulationError" in last["failure"]
    assert last["best_cost"] == crash[-2]["best_cost"]
    assert last["theta"] == [1.0, 1.0] and last["requested_theta"] == [5.0, 5.0]
    assert last["clipped"]
    halfway = [r for r in records if r["method"] == "halfway"]
    assert len(halfway) == 2 * (K + 1) and not any(r["failed"] for r in halfway)
    # a failed episode is finished: running again adds nothing
    before = path.read_bytes()
    run_benchmark(plans(methods), instances=[0, 1], iterations=K, out=tmp_path)
    assert path.read_bytes() == before


def test_config_records_what_was_run(tmp_path):
    dataset = fake_dataset(FakeTask())
    run_benchmark(plans(dataset=dataset), instances=[0, 1], iterations=2, out=tmp_path)  # fmt: skip
    config = json.loads((tmp_path / "config.json").read_text())
    assert config["tasks"] == ["fake"]
    assert config["task_versions"] == {"fake": "fake-1"}
    assert config["methods"] == ["halfway", "noisy", "fake-llm"]
    assert config["instances"] == [0, 1] and config["iterations"] == 2
    assert config["models"] == ["fake"] and config["icpi_version"]
    assert config["options"] == {} and config["format"] == FORMAT == 3
    assert config["system"] is None and config["omit_params"] == []
    assert config["cost_units"] == {"fake": "m"}
    assert config["datasets"]["fake"]["training_instances"] == 2


# ----------------------------------------------------------------------- several models


def two_model_plans(methods=None, models=("model-a", "model-b")):
    methods = methods or {
        "halfway": HalfwayMethod(),
        ("fake-llm", "model-a"): FakeLLMMethod(),
        ("fake-llm", "model-b"): FakeLLMMethod(),
    }
    return [TaskPlan(task=FakeTask(), methods=methods, models=models)]


def test_every_llm_method_runs_once_per_model_on_the_same_instances(tmp_path):
    path = run_benchmark(two_model_plans(), instances=INSTANCES, iterations=K, out=tmp_path)
    records = read_results(path)
    episodes = {(r["method"], r["model"], r["instance"]) for r in records}
    assert episodes == {
        (m, model, seed)
        for m, model in (("halfway", None), ("fake-llm", "model-a"), ("fake-llm", "model-b"))
        for seed in INSTANCES
    }
    assert len(records) == 3 * len(INSTANCES) * (K + 1)
    config = json.loads((tmp_path / "config.json").read_text())
    assert config["models"] == ["model-a", "model-b"]
    assert config["methods"] == ["halfway", "fake-llm"]


def test_a_run_with_several_models_resumes_without_asking_twice(tmp_path):
    reference = read_results(
        run_benchmark(two_model_plans(), instances=INSTANCES, iterations=K, out=tmp_path / "a")
    )
    asked: dict = {}
    left = {"left": 7}
    methods = {
        "halfway": HalfwayMethod(),
        ("fake-llm", "model-a"): CountingMethod(FakeLLMMethod(), asked),
        ("fake-llm", "model-b"): InterruptAfter(CountingMethod(FakeLLMMethod(), asked), left),
    }
    with pytest.raises(KeyboardInterrupt):
        run_benchmark(two_model_plans(methods), instances=INSTANCES, iterations=K,
                      out=tmp_path / "b")  # fmt: skip
    partial = read_results(tmp_path / "b")
    methods = {
        "halfway": HalfwayMethod(),
        ("fake-llm", "model-a"): CountingMethod(FakeLLMMethod(), asked),
        ("fake-llm", "model-b"): CountingMethod(FakeLLMMethod(), asked),
    }
    run_benchmark(two_model_plans(methods), instances=INSTANCES, iterations=K, out=tmp_path / "b")
    after = read_results(tmp_path / "b")
    assert after[: len(partial)] == partial
    key = lambda r: (r["method"], r["model"], r["instance"], r["iteration"])  # noqa: E731
    assert sorted(strip(after), key=key) == sorted(strip(reference), key=key)
    assert asked["n"] == 2 * len(INSTANCES) * K
    # another model list is another run
    one = two_model_plans({"halfway": HalfwayMethod(), "fake-llm": FakeLLMMethod()}, ("model-a",))
    with pytest.raises(RunnerError, match="models"):
        run_benchmark(one, instances=INSTANCES, iterations=K, out=tmp_path / "b")


def test_an_llm_method_needs_its_model_named(tmp_path):
    with pytest.raises(RunnerError, match=r"queries a language model.*\('fake-llm', MODEL\)"):
        TaskPlan(task=FakeTask(), methods={"fake-llm": FakeLLMMethod()}, models=("a", "b"))
    plan = TaskPlan(task=FakeTask(), methods={"fake-llm": FakeLLMMethod(), "noisy": NoisyMethod()},
                    models=("a",))  # fmt: skip
    assert list(plan.methods) == [("fake-llm", "a"), ("noisy", None)]


# --------------------------------------------------------------------------- real systems


class RealInstance(FakeInstance):
    """A 'real system': every execution lands somewhere else (noise), and is counted."""

    def rollout(self, theta):
        self.task.executions.append(np.asarray(theta, dtype=float).tolist())
        result = super().rollout(theta)
        noise = self.task.noise.normal(0.0, 0.01, size=2)
        result.states = result.states + noise
        result.error = result.error + noise
        result.cost = float(np.linalg.norm(result.error))
        return result


class RealTask(FakeTask):
    name = "fake-real"
    deterministic = False

    def __init__(self) -> None:
        self.executions: list = []
        self.noise = np.random.default_rng()

    def sample(self, seed):
        return RealInstance(self, seed)


def test_a_real_system_resumes_from_its_records_and_never_reexecutes(tmp_path):
    task = RealTask()
    left = {"left": 5}
    methods = {"noisy": InterruptAfter(NoisyMethod(), left), "halfway": HalfwayMethod()}
    with pytest.raises(KeyboardInterrupt):
        run_benchmark([TaskPlan(task=task, methods=methods)], instances=[0, 1], iterations=K,
                      out=tmp_path)  # fmt: skip
    partial = read_results(tmp_path)
    assert len(task.executions) == len(partial)
    assert all(r["states"] and r["times"] for r in partial)

    asked: list = []

    class Watching(NoisyMethod):
        def propose(self, task, history, seed):
            asked.append([(h.theta.tolist(), h.cost, h.states.tolist()) for h in history])
            return super().propose(task, history, seed)

    resumed = RealTask()
    methods = {"noisy": Watching(), "halfway": HalfwayMethod()}
    run_benchmark([TaskPlan(task=resumed, methods=methods)], instances=[0, 1], iterations=K,
                  out=tmp_path)  # fmt: skip
    records = read_results(tmp_path)
    assert records[: len(partial)] == partial
    # nothing recorded was executed again: one execution per new record
    assert len(resumed.executions) == len(records) - len(partial)
    # the first proposal after the resume saw the recorded outcomes exactly
    episode = [r for r in partial if r["method"] == "noisy" and r["instance"] == 0]
    assert asked[0] == [(r["theta"], r["cost"], r["states"]) for r in episode]
    best = np.minimum.accumulate([r["cost"] for r in records if r["method"] == "noisy"
                                  and r["instance"] == 0])  # fmt: skip
    assert [r["best_cost"] for r in records if r["method"] == "noisy"
            and r["instance"] == 0] == list(best)  # fmt: skip


@pytest.mark.numerics
@pytest.mark.parametrize("name", ["slide", "slide-gc"])
def test_real_task_resume_reproduces_an_uninterrupted_run(tmp_path, name):
    import icpi.methods
    import icpi.tasks

    task = icpi.tasks.make(name)
    method = icpi.methods.make("random-shooting", task)

    def plan(m):
        return [TaskPlan(task=task, methods={"random-shooting": m})]

    whole = run_benchmark(plan(method), instances=[0], iterations=3, out=tmp_path / "a")
    with pytest.raises(KeyboardInterrupt):
        run_benchmark(plan(InterruptAfter(method, {"left": 2})), instances=[0], iterations=3,
                      out=tmp_path / "b")  # fmt: skip
    resumed = run_benchmark(plan(method), instances=[0], iterations=3, out=tmp_path / "b")
    ignore = (*TIMING, "rollout_info")
    same = [{k: v for k, v in r.items() if k not in ignore} for r in read_results(whole)]
    assert [{k: v for k, v in r.items() if k not in ignore} for r in read_results(resumed)] == same


def test_a_real_system_runs_one_episode_at_a_time(tmp_path):
    from icpi.experiments import ThreadPool

    with pytest.raises(RunnerError, match="'fake-real' runs on a real system.*2 threads"):
        run_benchmark([TaskPlan(task=RealTask(), methods={"halfway": HalfwayMethod()})],
                      instances=[0], iterations=2, out=tmp_path / "run",
                      pool=ThreadPool(2))  # fmt: skip
    assert not (tmp_path / "run").exists()


# ------------------------------------------------ the tolerance against a change of physics


def slide_gc_run(tmp_path, task):
    """A slide-gc run of random shooting stopped after its second proposal, its records marked
    as made on other numerics (so that resume compares within the tolerance)."""
    import icpi.methods

    method = icpi.methods.make("random-shooting", task)
    with pytest.raises(KeyboardInterrupt):
        run_benchmark([TaskPlan(task=task, methods={"random-shooting": InterruptAfter(
            method, {"left": 2})})], instances=[0], iterations=3, out=tmp_path)  # fmt: skip
    path = tmp_path / "results.jsonl"
    records = [json.loads(line) for line in lines(path)]
    for record in records:
        elsewhere(record)
    path.write_text("".join(json.dumps(r) + "\n" for r in records))
    return lambda task: run_benchmark(
        [TaskPlan(task=task, methods={"random-shooting": icpi.methods.make("random-shooting",
         task)})], instances=[0], iterations=3, out=tmp_path)  # fmt: skip


@pytest.mark.numerics
def test_the_tolerance_refuses_a_one_percent_friction_change(tmp_path, monkeypatch):
    """slide-gc's table friction is a constant (no hidden parameter, so only the outcomes can
    tell): 1 % more friction moves the puck by millimetres, 10^6 times the tolerance."""
    import icpi.tasks
    from icpi.tasks import slide

    resume_with = slide_gc_run(tmp_path / "same", icpi.tasks.make("slide-gc"))
    with pytest.warns(NumericsWarning):
        resume_with(icpi.tasks.make("slide-gc"))  # the same physics resumes
    assert read_results(tmp_path / "same")[3]["replay"]["iterations"] == 3

    resume_with = slide_gc_run(tmp_path / "changed", icpi.tasks.make("slide-gc"))
    monkeypatch.setattr(slide, "GC_FRICTION", slide.GC_FRICTION * 1.01)
    with pytest.raises(ResumeError) as err:
        resume_with(icpi.tasks.make("slide-gc"))
    message = str(err.value)
    assert "iteration 0" in message and "beyond the task's tolerance" in message
    assert "the task's code or physics most likely changed" in message
