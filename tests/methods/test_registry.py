"""The method registry: names, options, construction, refusals, and one registration seen by
the CLI, the runner and the report."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest
from method_fakes import (
    LinearTask,
    ScriptedModel,
    UndescribedTask,
    linear_task_dataset,
    make_dataset,
)

import icpi.methods as methods
from icpi.methods.base import Method, MethodError, Proposal, best_so_far

ALL_NAMES = [
    "random-shooting",
    "bayes-opt",
    "knn-5",
    "lin-knn-20",
    "icsi",
    "in-weights",
    "icpi",
    "icpi-state-goal",
]
LLM_METHODS = ["icsi", "in-weights", "icpi", "icpi-state-goal"]


def test_names_in_table_order_and_by_tag():
    assert methods.names() == ALL_NAMES
    # Table 1's seven, grouped baselines | LLM baselines | ICPI
    assert methods.names("paper") == ALL_NAMES[:7]
    assert [s.group for s in methods.specs("paper")] == ["baseline"] * 4 + ["llm-baseline"] * 2 + [
        "icpi"
    ]
    assert methods.names("ablation") == ["icpi", "icpi-state-goal"]
    assert [s.inputs for s in methods.specs("ablation")] == ["theta, e", "theta, s_t, tau_g"]
    assert methods.names("quickstart") == ["random-shooting", "bayes-opt", "knn-5", "lin-knn-20",
                                           "icpi"]  # fmt: skip
    assert [methods.spec(n).label for n in LLM_METHODS] == ["ICSI", "In-Weights", "ICPI", "ICPI"]
    assert [n for n in ALL_NAMES if methods.uses_llm(n)] == LLM_METHODS
    assert [n for n in ALL_NAMES if methods.needs_dataset(n)] == [
        "knn-5",
        "lin-knn-20",
        "icpi",
        "icpi-state-goal",
    ]


@pytest.mark.parametrize("name", ALL_NAMES)
def test_every_method_builds_and_proposes_inside_the_bounds(name):
    task = LinearTask()
    inst = task.sample(2)
    history = [inst.rollout(task.theta_0)]
    method = methods.make(name, task, linear_task_dataset(), ScriptedModel(["0.1 0.1 0.1"]))
    assert isinstance(method, Method) and method.name == name
    assert method.uses_llm == methods.uses_llm(name)
    proposal = method.propose(task, history, seed=0)
    assert proposal.theta.shape == (3,)
    assert np.all(proposal.theta >= task.theta_min) and np.all(proposal.theta <= task.theta_max)
    json.dumps(proposal.info)


def test_an_unknown_name_lists_the_known_ones():
    with pytest.raises(MethodError, match="unknown method 'bogus'.*random-shooting, bayes-opt"):
        methods.make("bogus", LinearTask())


@pytest.mark.parametrize("name", ["icpi", "icpi-state-goal", "knn-5", "lin-knn-20"])
def test_dataset_methods_refuse_another_tasks_dataset(name):
    d = linear_task_dataset()
    with pytest.raises(MethodError, match="dataset is for task 'slide'"):
        methods.make(
            name,
            LinearTask(),
            make_dataset(d.theta, d.error, d.delta, task="slide"),
            ScriptedModel(["0 0 0"]),
        )


@pytest.mark.parametrize("name", ["icpi", "icpi-state-goal", "knn-5", "lin-knn-20"])
def test_without_a_dataset_and_none_shipped_a_dataset_method_refuses_by_name(name):
    with pytest.raises(MethodError, match=f"{name!r} needs .* dataset .*'linear-fake'"):
        methods.make(name, LinearTask(), model=ScriptedModel(["0 0 0"]))


def test_methods_without_a_dataset_need_none():
    for name in ("random-shooting", "bayes-opt", "icsi", "in-weights"):
        assert not methods.needs_dataset(name)
    methods.make("bayes-opt", LinearTask())
    assert methods.make("icsi", LinearTask(), model=ScriptedModel(["0 0 0"])).name == "icsi"


def test_in_weights_refuses_a_task_without_a_description():
    with pytest.raises(MethodError, match="'in-weights' needs .*'linear-undescribed'"):
        methods.make("in-weights", UndescribedTask(), model=ScriptedModel(["0 0 0"]))


def test_without_a_dataset_the_shipped_one_is_used(tmp_path, monkeypatch):
    import icpi.data.dataset as data

    path = linear_task_dataset().save(tmp_path / "linear-fake.npz")
    monkeypatch.setattr(data, "shipped_path", lambda task: path)
    method = methods.make("lin-knn-20", LinearTask())
    assert len(method.dataset) == len(linear_task_dataset())


# ------------------------------------------------------------------------------ options


@pytest.mark.parametrize("name", ALL_NAMES)
def test_every_option_is_declared_with_type_default_and_help(name):
    entry = methods.spec(name)
    for option in entry.options:
        assert option.type in (int, float, bool, str) and option.help
        assert option.check(option.default, name) == option.default
    assert entry.resolve_options() == {o.name: o.default for o in entry.options}


def test_every_llm_method_has_the_same_attempt_options():
    from icpi.methods.llm_attempts import ATTEMPT_OPTIONS

    for name in LLM_METHODS:
        declared = {o.name for o in methods.spec(name).options}
        assert {o.name for o in ATTEMPT_OPTIONS} <= declared, name
    assert {"samples", "numbers", "k"} <= {o.name for o in methods.spec("icpi").options}
    assert methods.spec("icpi").options == methods.spec("icpi-state-goal").options


def test_options_reach_the_method():
    task = LinearTask()
    history = [task.sample(0).rollout(task.theta_0)]
    model = ScriptedModel(["bad"])
    method = methods.make("icpi", task, linear_task_dataset(), model, k=3, retries=1)
    proposal = method.propose(task, history, seed=0)
    assert len(proposal.info["neighbours"]) == 3 and proposal.info["n_attempts"] == 2
    shooting = methods.make("random-shooting", task, scale=0.0)
    np.testing.assert_array_equal(shooting.propose(task, history, 0).theta, task.theta_0)


def test_an_unknown_option_is_refused_listing_the_accepted_ones():
    with pytest.raises(MethodError) as info:
        methods.make("icpi", LinearTask(), linear_task_dataset(), ScriptedModel(["0"]), kk=3)
    text = str(info.value)
    assert "method 'icpi' has no option 'kk'" in text
    assert "k: int = 20" in text and "samples: int = 1" in text and "retries: int = 3" in text
    with pytest.raises(MethodError, match="'bayes-opt' has no option 'k'; it accepts no options"):
        methods.make("bayes-opt", LinearTask(), k=3)


@pytest.mark.parametrize(
    "option, match",
    [
        ({"k": "3"}, "option 'k' of method 'icpi' must be an int, got '3' \\(str\\)"),
        ({"k": 2.5}, "'k' .* must be an int, got 2.5"),
        ({"k": True}, "'k' .* must be an int, got True \\(bool\\)"),
        ({"temperature": "hot"}, "'temperature' .* must be a finite float, got 'hot'"),
        ({"temperature": float("nan")}, "must be a finite float, got nan"),
        ({"resample_repeats": 1}, "'resample_repeats' .* must be a bool, got 1 \\(int\\)"),
        ({"numbers": "roman"}, "'numbers' .* must be one of 'decimal', 'scaled-int', got 'roman'"),
        ({"numbers": 3}, "'numbers' .* must be a str"),
    ],
)
def test_an_ill_typed_option_is_refused_by_name(option, match):
    with pytest.raises(MethodError, match=match):
        methods.make("icpi", LinearTask(), linear_task_dataset(), ScriptedModel(["0"]), **option)


def test_out_of_range_options_are_refused_by_the_method():
    for bad in ({"k": 0}, {"retries": -1}, {"samples": 0}, {"retry_temperature": 0.0},
                {"max_tokens": 0}):  # fmt: skip
        name = next(iter(bad))
        with pytest.raises(MethodError, match=name):
            methods.make("icpi", LinearTask(), linear_task_dataset(), ScriptedModel(["0"]), **bad)


def test_an_int_is_accepted_for_a_float_option():
    method = methods.make("icsi", LinearTask(), model=ScriptedModel(["0"]), temperature=1)
    assert method.settings.temperature == 1.0 and isinstance(method.settings.temperature, float)


def test_parse_options_types_and_routes_command_line_texts():
    run = ["random-shooting", "icpi", "icpi-state-goal", "icsi"]
    parsed = methods.parse_options(
        ["samples=5", "icpi:numbers=scaled-int", "retries=0", "resample_repeats=off",
         "random-shooting:scale=0.25"],
        run,
    )  # fmt: skip
    assert parsed == {
        "random-shooting": {"scale": 0.25},
        "icpi": {"samples": 5, "numbers": "scaled-int", "retries": 0, "resample_repeats": False},
        "icpi-state-goal": {"samples": 5, "retries": 0, "resample_repeats": False},
        "icsi": {"retries": 0, "resample_repeats": False},
    }
    assert methods.parse_options([], ["bayes-opt"]) == {"bayes-opt": {}}
    for text in ("true", "1", "yes", "ON"):
        assert methods.parse_options([f"resample_repeats={text}"], ["icsi"])["icsi"] == {
            "resample_repeats": True
        }


@pytest.mark.parametrize(
    "texts, run, match",
    [
        (["samples"], ["icpi"], "'samples' is not NAME=VALUE or METHOD:NAME=VALUE"),
        (["=3"], ["icpi"], "is not NAME=VALUE"),
        (
            ["samples=many"],
            ["icpi"],
            "option 'samples' of method 'icpi' takes an int \\(e.g. 5\\), got 'many'",
        ),
        (["samples=5"], ["knn-5", "bayes-opt"], "no method of this run accepts option 'samples'"),
        (["samples=5"], ["knn-5"], "options by method: knn-5: none"),
        (["icpi:samples=5"], ["knn-5"], "names method 'icpi', which is not among the methods run"),
        (["icpi:sample=5"], ["icpi"], "method 'icpi' has no option 'sample'; accepted options"),
        (["retries=1", "icpi:retries=2"], ["icpi"], "'retries' is given twice for method 'icpi'"),
        (["resample_repeats=maybe"], ["icpi"], "true/false, 1/0, yes/no, on/off"),
        (["temperature=inf"], ["icpi"], "must be a finite float, got inf"),
        (["samples=1"], ["bogus"], "unknown method 'bogus'"),
    ],
)
def test_parse_options_refuses_by_name(texts, run, match):
    with pytest.raises(MethodError, match=match):
        methods.parse_options(texts, run)


def test_registration_refuses_duplicates_and_bad_declarations(monkeypatch):
    import icpi.methods.registry as registry

    monkeypatch.setattr(registry, "_REGISTRY", dict(registry._REGISTRY))
    with pytest.raises(ValueError, match="already registered"):
        methods.register("icpi", label="x", group="icpi", factory="x:y")
    with pytest.raises(ValueError, match="group 'other'"):
        methods.register("new", label="x", group="other", factory="x:y")
    with pytest.raises(ValueError, match="may not hold"):
        methods.register("a:b", label="x", group="icpi", factory="x:y")
    option = methods.MethodOption("n", int, 1, "a count")
    with pytest.raises(ValueError, match="declares an option twice"):
        methods.register("new", label="x", group="icpi", factory="x:y", options=(option, option))
    with pytest.raises(MethodError, match="must be an int"):
        methods.MethodOption("n", int, "1", "a count")
    with pytest.raises(ValueError, match="type"):
        methods.MethodOption("n", list, [], "a list")


# ----------------------------------------------- one registration: CLI, runner and report


class TowardsGoal(Method):
    """Steps `fraction` of the way back along the best rollout's error (a fake method)."""

    def __init__(self, fraction: float) -> None:
        self.fraction = fraction

    def propose(self, task, history, seed):
        best = best_so_far(history)
        return Proposal(theta=best.theta - self.fraction * best.error)


def build_towards_goal(task, dataset, model, fraction: float = 0.5) -> TowardsGoal:
    return TowardsGoal(fraction)


def test_one_registration_is_seen_by_the_cli_the_runner_and_the_report(tmp_path, monkeypatch):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "experiments"))
    from experiment_fakes import install_fake_registries
    from typer.testing import CliRunner

    from icpi.cli import app
    from icpi.experiments.store import read_results
    from icpi.report import summarise

    install_fake_registries(monkeypatch)  # fake tasks; a method registry of fakes only
    methods.register(
        "towards-goal",
        label="Towards Goal",
        group="llm-baseline",
        factory=build_towards_goal,
        tags=("paper",),
        options=(methods.MethodOption("fraction", float, 0.5, "share of the error undone"),),
    )
    assert "towards-goal" in methods.names("paper")
    monkeypatch.chdir(tmp_path)
    cli = CliRunner()
    result = cli.invoke(app, ["benchmark", "--task", "fake", "--method", "towards-goal,halfway",
                              "--instances", "2", "--iterations", "2", "--out", "run"])  # fmt: skip
    assert result.exit_code == 0, result.output
    lines = (tmp_path / "run" / "results.jsonl").read_text().splitlines()
    records = [json.loads(line) for line in lines]
    ours = [r for r in records if r["method"] == "towards-goal"]
    assert len(ours) == 2 * 3 and all(r["cost"] is not None for r in ours)
    assert ours[1]["cost"] < ours[0]["cost"]
    # the report orders by the registry's group (baseline 'halfway' first) and uses its label
    summary = summarise(read_results(tmp_path / "run"), iterations=2)
    assert [row[0] for row in summary.rows] == ["halfway", "towards-goal"]
    report = cli.invoke(app, ["report", "run"])
    assert report.exit_code == 0 and "Towards Goal" in report.output
    # `icpi methods` lists it, and its options
    listing = cli.invoke(app, ["methods"])
    assert listing.exit_code == 0 and "towards-goal" in listing.output
    assert "halfway" in listing.output
    options = cli.invoke(app, ["methods", "towards-goal"])
    assert "options of towards-goal (Towards Goal)" in options.output
    assert "fraction" in options.output and "share of the error undone" in options.output
    # an unknown name is refused listing the registered one
    refused = cli.invoke(app, ["benchmark", "--task", "fake", "--method", "nope"])
    assert refused.exit_code != 0 and "towards-goal" in refused.output
