"""Episodes, cells and summaries of recorded runs, including unfinished ones."""

from __future__ import annotations

import json

import numpy as np
import pytest
from experiment_fakes import (
    CrashAtMethod,
    FakeLLMMethod,
    FakeTask,
    HalfwayMethod,
    InterruptAfter,
    NoisyMethod,
)
from report_fakes import PAPER_METHODS, episode, register_specs, run_records

from icpi.experiments import TaskPlan, run_benchmark
from icpi.experiments.store import StoreError, read_results
from icpi.report.summary import (
    UNKNOWN_UNIT,
    display_name,
    load_run,
    model_label,
    summarise,
    summarise_run,
)


class OtherTask(FakeTask):
    name = "slide"  # a paper task name, to check the column order


def run(tmp_path, methods, instances=(0, 1, 2), iterations=4, tasks=(FakeTask,)):
    plans = [TaskPlan(task=t(), methods=methods, models=("m",)) for t in tasks]
    run_benchmark(plans, instances=instances, iterations=iterations, out=tmp_path)
    return read_results(tmp_path)


def test_cells_are_mean_and_std_of_final_best_costs(tmp_path):
    methods = {"icpi": FakeLLMMethod(), "noisy": NoisyMethod(), "random-shooting": NoisyMethod()}
    records = run(tmp_path, methods, tasks=(FakeTask, OtherTask))
    summary = summarise(records, iterations=4)
    assert summary.tasks == ["slide", "fake"]
    # paper groups: baselines first, methods not registered here next, ICPI last
    assert summary.rows == [("random-shooting", None), ("noisy", None), ("icpi", "m")]
    finals = [
        r["best_cost"]
        for r in records
        if r["method"] == "noisy" and r["task"] == "fake" and r["iteration"] == 4
    ]
    cell = summary.cells[(("noisy", None), "fake")]
    assert cell.n == 3 and cell.failed == cell.incomplete == 0
    assert cell.mean == pytest.approx(np.mean(finals))
    assert cell.std == pytest.approx(np.std(finals))
    assert cell.text() == f"{np.mean(finals):.3f} ({np.std(finals):.3f})"
    best = min(summary.rows, key=lambda row: summary.cells[(row, "fake")].mean)
    assert best in summary.best_rows("fake")


def test_failures_and_incomplete_episodes_are_counted_not_hidden(tmp_path):
    left = {"left": 1}
    methods = {
        "crash": CrashAtMethod(at=2),
        "halfway": InterruptAfter(HalfwayMethod(), left),
    }
    with pytest.raises(KeyboardInterrupt):
        run(tmp_path, methods, instances=(0, 1), iterations=4)
    summary = summarise(read_results(tmp_path), iterations=4)
    crash = summary.cells[(("crash", None), "fake")]
    # instance 0 ran crash (failed at iteration 2; its best before is kept), then halfway
    # was interrupted at its second proposal; instance 1 never started
    assert crash.failed == 1 and crash.n == 1 and crash.incomplete == 0
    (failed,) = [e for e in summary.episodes if e.method == "crash"]
    assert failed.status == "failed" and crash.values == [failed.best[-1]] != [None]
    halfway = summary.cells[(("halfway", None), "fake")]
    assert halfway.incomplete == 1 and halfway.n == 0 and halfway.mean is None
    assert halfway.text() == "-" and "1 incomplete" in halfway.counts()


def test_an_episode_whose_start_fails_has_no_result_and_is_counted():
    records = episode("fake", "halfway", 0, [None]) + episode("fake", "halfway", 1, [None])
    cell = summarise(records, iterations=4).cells[(("halfway", None), "fake")]
    assert (cell.n, cell.failed, cell.no_result) == (0, 2, 2) and cell.text() == "-"
    assert "2 without result" in cell.counts()


def test_llm_fallbacks_are_counted_per_cell(tmp_path):
    records = run(tmp_path, {"icpi": FakeLLMMethod(), "noisy": NoisyMethod()}, iterations=6)
    summary = summarise(records, iterations=6)
    cell = summary.cells[(("icpi", "m"), "fake")]
    # 3 instances x 6 proposals; the fake falls back at histories of length 3 and 6
    assert cell.llm_proposals == 18 and cell.fallbacks == 6
    assert "6/18 LLM fallbacks" in cell.counts()
    assert "LLM" not in summary.cells[(("noisy", None), "fake")].counts()


def test_rows_follow_the_registry_groups(monkeypatch):
    register_specs(monkeypatch, *PAPER_METHODS)
    names = [m[0] for m in PAPER_METHODS]
    cells = {
        (m, None if g == "baseline" else "gpt", "slide"): [0.1] for m, _, g, _ in PAPER_METHODS
    }
    cells[("mine", None, "slide")] = [0.2]  # not registered here
    summary = summarise(run_records(dict(reversed(list(cells.items())))), iterations=2)
    assert [m for m, _ in summary.rows] == [*names[:4], "mine", *names[4:]]
    assert [(g, [m for m, _ in rows]) for g, rows in summary.groups()] == [
        ("baseline", names[:4]),
        ("other", ["mine"]),
        ("llm-baseline", ["icsi", "in-weights"]),
        ("icpi", ["icpi", "icpi-state-goal"]),
    ]


def test_models_keep_the_runs_order_and_episodes_are_kept_apart():
    records = []
    for model, final in (("openai:gpt-4o-mini@http://h/v1", 0.3), ("embedded", 0.1)):
        records += run_records({("icpi", model, "slide"): [final, final]})
    config = {"iterations": 2, "models": ["embedded", "openai:gpt-4o-mini@http://h/v1"]}
    summary = summarise(records, 2, config)
    assert summary.rows == [("icpi", "embedded"), ("icpi", "openai:gpt-4o-mini@http://h/v1")]
    assert summary.primary_model == "embedded"
    assert summary.cells[(summary.rows[1], "slide")].mean == pytest.approx(0.3)
    assert summary.cells[(summary.rows[1], "slide")].n == 2
    # an older config with a single "model" still names the first model
    assert summarise(records, 2, {"model": "embedded"}).primary_model == "embedded"


def test_best_rows_include_ties_as_printed():
    records = run_records(
        {
            ("a", None, "slide"): [0.0071, 0.0069],  # mean 0.0070 -> "0.007"
            ("b", None, "slide"): [0.0072],  # "0.007" as well
            ("c", None, "slide"): [0.0080],
        }
    )
    summary = summarise(records, iterations=2)
    assert summary.best_rows("slide") == {("a", None), ("b", None)}
    assert summary.best_rows("slide", [("c", None)]) == {("c", None)}
    assert summary.best_rows("nothing") == set()


def test_units_come_from_the_config_then_the_registry_else_unknown(tmp_path):
    records = run_records({("a", None, t): [0.1] for t in ("slide", "roll-gc-real", "mystery")})
    config = {"iterations": 2, "cost_units": {"roll-gc-real": "px"}}
    units = summarise(records, 2, config).units
    assert units == {"roll-gc-real": "px", "slide": "m", "mystery": UNKNOWN_UNIT}
    (tmp_path / "results.jsonl").write_text("".join(json.dumps(r) + "\n" for r in records))
    loaded = load_run(tmp_path)
    summarise_run(loaded)
    assert any("mystery" in n and "unknown" in n for n in loaded.notes)


def test_model_labels_are_short_unless_they_would_clash():
    assert model_label("openai:gpt-4o@https://api.openai.com/v1") == "gpt-4o"
    assert model_label("embedded") == "embedded"
    two = ["openai:m@http://a/v1", "openai:m@http://b/v1"]
    assert model_label(two[0], two) == two[0]
    assert display_name("icpi", two[1], two) == f"ICPI ({two[1]})"


def test_display_names_follow_the_paper():
    assert display_name("lin-knn-20") == "Lin. KNN-20"
    assert display_name("random-shooting") == "Rand. Shooting"
    assert display_name("icpi", "embedded") == "ICPI (embedded)"


def test_report_without_config_infers_k_and_says_so(tmp_path):
    run(tmp_path, {"halfway": HalfwayMethod()}, iterations=3)
    (tmp_path / "config.json").unlink()
    loaded = load_run(tmp_path)
    assert loaded.iterations == 3 and any("K = 3" in note for note in loaded.notes)


def test_unreadable_results_are_refused(tmp_path):
    with pytest.raises(StoreError, match="no results"):
        load_run(tmp_path / "missing")
    (tmp_path / "results.jsonl").write_text("")
    with pytest.raises(StoreError, match="no records"):
        load_run(tmp_path)


def test_rows_whose_labels_clash_are_told_apart_by_their_inputs(monkeypatch):
    register_specs(monkeypatch, *PAPER_METHODS)  # icpi and icpi-state-goal are both "ICPI"
    records = run_records({(m, "gpt-4o", "slide"): [0.1] for m in ("icpi", "icpi-state-goal")})
    summary = summarise(records, iterations=2)
    assert [summary.name(r) for r in summary.rows] == [
        "ICPI [theta, e] (gpt-4o)",
        "ICPI [theta, s_t, tau_g] (gpt-4o)",
    ]
    alone = summarise(run_records({("icpi", "gpt-4o", "slide"): [0.1]}), iterations=2)
    assert alone.name(alone.rows[0]) == "ICPI (gpt-4o)"


def test_a_run_of_mixed_numerics_says_so_and_one_of_one_numerics_does_not(tmp_path):
    run(tmp_path, {"halfway": HalfwayMethod()}, instances=(0, 1), iterations=2)
    assert not [n for n in load_run(tmp_path).notes if "numerics" in n]
    lines = (tmp_path / "results.jsonl").read_text().splitlines()
    records = [json.loads(line) for line in lines]
    assert records[0]["numerics"]["id"]  # the runner names the numerics of every record
    for record in records[3:]:  # as if resumed on another CPU after the third record
        record["numerics"] = dict(record["numerics"], id="0123456789ab", simd="X86_V2")
    records[-1]["numerics"] = None  # and one upgraded from an older icpi
    (tmp_path / "results.jsonl").write_text("".join(json.dumps(r) + "\n" for r in records))
    (note,) = [n for n in load_run(tmp_path).notes if "numerics" in n]
    assert "3 sets of numerics" in note and "0123456789ab: 2 records" in note
    assert f"{records[0]['numerics']['id']}: 3 records" in note and "not bit for bit" in note
