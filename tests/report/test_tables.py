"""Table 1 and Table 2 as the paper lays them out: markdown, CSV, LaTeX, terminal, files."""

from __future__ import annotations

import csv
import io
import json
import re
import shutil
import subprocess

import pytest
from experiment_fakes import FakeLLMMethod, FakeTask, HalfwayMethod, register_task
from report_fakes import PAPER_METHODS, register_specs, run_records

from icpi.experiments import TaskPlan, run_benchmark
from icpi.report.summary import summarise
from icpi.report.tables import (
    csv_table,
    latex_escape,
    latex_inputs,
    latex_table,
    latex_table2,
    markdown_table,
    markdown_table2,
    rich_tables,
    table2,
    write_report,
)

TASKS = ("slide", "slide-gc", "rope-swing", "rope-swing-gc")


@pytest.fixture
def paper(monkeypatch):
    register_specs(monkeypatch, *PAPER_METHODS)


def table1_records(model="gpt", tasks=TASKS, ablation=False):
    """All seven paper methods on `tasks`; ICPI best on every task but slide-gc, where
    Lin. KNN-20 is best."""
    cells = {}
    for i, (method, _, group, _) in enumerate(PAPER_METHODS):
        if method == "icpi-state-goal" and not ablation:
            continue
        for task in tasks:
            final = 0.01 if method == "icpi" else 0.05 + 0.01 * i
            if task == "slide-gc" and method == "lin-knn-20":
                final = 0.001
            cells[(method, None if group == "baseline" else model, task)] = [final, final + 0.002]
    return run_records(cells)


def data_lines(text):
    """The markdown table rows of the first table of `text` (header and rule left out)."""
    block = text.split("\n\n")[0].splitlines()
    return [[c.strip() for c in line.strip("|").split("|")] for line in block[2:]]


def test_table1_groups_rows_marks_the_best_and_gives_units(paper):
    summary = summarise(table1_records(), iterations=2, config={"cost_units": {"slide": "m"}})
    md = markdown_table(summary)
    header = md.splitlines()[0]
    assert (
        header
        == "| Group | Method | slide [m] | slide-gc [m] | rope-swing [m] | rope-swing-gc [m] |"
    )
    rows = data_lines(md)
    assert [r[1] for r in rows] == [
        "Rand. Shooting", "Bayes Opt", "KNN-5", "Lin. KNN-20", "ICSI (gpt)", "In-Weights (gpt)",
        "ICPI (gpt)",
    ]  # fmt: skip
    assert [r[0] for r in rows] == ["Baselines", "", "", "", "LLM baselines", "", "ICPI"]
    bold = {(r[1], TASKS[j]) for r in rows for j, c in enumerate(r[2:]) if c.startswith("**")}
    assert bold == {("ICPI (gpt)", t) for t in TASKS if t != "slide-gc"} | {
        ("Lin. KNN-20", "slide-gc")
    }
    assert "n=2" in md and "n=2, 0/4 LLM fallbacks" in md


def test_table2_is_left_out_without_ablation_variants(paper, tmp_path):
    summary = summarise(table1_records(), iterations=2)
    assert table2(summary) is None and len(rich_tables(summary)) == 1
    (tmp_path / "table2.md").write_text("stale")
    (tmp_path / "results.jsonl").write_text("".join(json.dumps(r) + "\n" for r in table1_records()))
    _, files, _ = write_report(tmp_path)
    assert files.markdown2 is None and not (tmp_path / "table2.md").exists()


def test_table2_follows_the_papers_layout(paper):
    records = table1_records(model="gpt-4o", ablation=True)
    for model in ("gpt-3.5-turbo", "gpt-4o-mini"):
        records += run_records({("icpi", model, t): [0.02] for t in TASKS})
    config = {"models": ["gpt-4o", "gpt-3.5-turbo", "gpt-4o-mini"]}
    summary = summarise(records, iterations=2, config=config)
    table = table2(summary)
    # icpi on the other models, the input ablation, and last Table 1's setting
    assert table.blocks == [
        [("icpi", "gpt-3.5-turbo"), ("icpi", "gpt-4o-mini")],
        [("icpi-state-goal", "gpt-4o")],
        [("icpi", "gpt-4o")],
    ]
    md = markdown_table2(table)
    assert md.splitlines()[0].startswith("| Inputs | LLM Model | slide [m] |")
    assert [r[:2] for r in data_lines(md)] == [
        ["theta, e", "gpt-3.5-turbo"],
        ["theta, e", "gpt-4o-mini"],
        ["theta, s_t, tau_g", "gpt-4o"],
        ["theta, e", "gpt-4o"],
    ]
    assert len(rich_tables(summary)) == 2


def test_table2_appears_for_several_models_alone(paper):
    records = run_records({("icpi", m, "slide"): [0.1] for m in ("embedded", "openai:x@h")})
    table = table2(summarise(records, iterations=2))
    assert table is not None and len(table.rows) == 2


def test_table2_says_when_the_run_has_no_table1_setting(paper):
    # the input ablation alone: its last row is not Table 1's setting, and the captions say so
    records = run_records({("icpi-state-goal", "embedded", "slide"): [0.1]})
    table = table2(summarise(records, iterations=2))
    assert table.rows == [("icpi-state-goal", "embedded")]
    for text in (markdown_table2(table), latex_table2(table)):
        assert "setting of Table 1" not in text and "Table 1's setting is not shown" in text
    assert "over 1 instance (" in latex_table2(table)
    with_setting = table2(summarise(table1_records(ablation=True), iterations=2))
    assert "Last row: the setting of Table 1." in markdown_table2(with_setting)
    assert "Last row: the setting of Table 1." in latex_table2(with_setting)


def test_latex_tables_are_booktabs_with_one_rule_between_groups(paper):
    records = table1_records(model="openai:gpt_4o@https://h/v1", ablation=True)
    records += run_records({("icpi", "embedded", t): [0.5] for t in TASKS})
    summary = summarise(records, iterations=2, config={"cost_units": {"rope-swing": "%m"}})
    tex = latex_table(summary)
    body = [line.strip() for line in tex.splitlines()]
    assert body.count(r"\toprule") == body.count(r"\bottomrule") == 1
    assert body.count(r"\midrule") == len(summary.groups()) == 3
    (spec,) = re.findall(r"\\begin\{tabular\}\{(\w+)\}", tex)
    assert spec == "l" + "c" * len(TASKS)
    rows = [line for line in body if line.endswith(r"\\")]
    assert len(rows) == 1 + len(summary.rows)
    assert all(re.sub(r"\\&", "", line).count("&") == len(TASKS) for line in rows)
    assert r"\texttt{rope-swing} (\%m)" in tex and r"\texttt{slide-gc} (m)" in tex
    assert r"ICPI [$\theta, e$] (gpt\_4o)" in tex and r"\textbf{0.011 (0.001)}" in tex
    assert tex.index("Lin. KNN-20") < tex.index("ICSI") < tex.index("ICPI [")
    # counts of each row ride along as comments
    assert "% slide: n=2, 0/4 LLM fallbacks" in tex

    tex2 = latex_table2(table2(summary))
    (spec2,) = re.findall(r"\\begin\{tabular\}\{(\w+)\}", tex2)
    assert spec2 == "ll" + "c" * len(TASKS)
    rows2 = [line.strip() for line in tex2.splitlines() if line.strip().endswith(r"\\")]
    assert rows2[0].startswith(r"Inputs & LLM Model & \texttt{slide} (m)")
    assert rows2[1].startswith(r"$\theta, e$ & \texttt{embedded}")
    assert rows2[2].startswith(r"$\theta, s_t, \tau_g$ & \texttt{gpt\_4o}")
    assert rows2[3].startswith(r"$\theta, e$ & \texttt{gpt\_4o}")
    assert [line.strip() for line in tex2.splitlines()].count(r"\midrule") == 3


def test_latex_escapes_specials():
    assert latex_escape(r"a_b & 50% $x$ #1 {y} ~z^2 \q") == (
        r"a\_b \& 50\% \$x\$ \#1 \{y\} \textasciitilde{}z\textasciicircum{}2 \textbackslash{}q"
    )
    assert latex_inputs("theta, s_t, tau_g") == r"$\theta, s_t, \tau_g$"
    assert latex_inputs("x_goal") == r"$x_{goal}$"
    assert latex_inputs("image & text") == r"image \& text"


def test_csv_has_every_cell_with_group_unit_and_best(paper):
    summary = summarise(table1_records(ablation=True), iterations=2)
    rows = list(csv.DictReader(io.StringIO(csv_table(summary))))
    assert len(rows) == len(summary.rows) * len(TASKS)
    by = {(r["method"], r["task"]): r for r in rows}
    assert by[("icpi", "slide")]["group"] == "icpi" and by[("icpi", "slide")]["unit"] == "m"
    assert by[("icpi", "slide")]["best_in_task"] == "True"
    assert by[("icpi-state-goal", "slide")]["inputs"] == "theta, s_t, tau_g"
    assert by[("lin-knn-20", "slide-gc")]["best_in_task"] == "True"


def test_write_report_saves_tables_and_both_plots(tmp_path, monkeypatch):

    register_task(monkeypatch, "fake", FakeTask)  # for its unit
    methods = {"icpi": FakeLLMMethod(), "knn-5": HalfwayMethod()}
    plans = [TaskPlan(task=FakeTask(), methods=methods, models=("m",))]
    run_benchmark(plans, instances=[0, 1, 2], iterations=4, out=tmp_path)
    summary, files, notes = write_report(tmp_path)
    assert files.markdown.read_text().startswith("| Group | Method |")
    assert files.csv.read_text().startswith("method,")
    assert r"\toprule" in files.latex.read_text()
    for plot in (files.plot, files.plot_log):
        png = plot.read_bytes()
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 5000
    assert files.plot.read_bytes() != files.plot_log.read_bytes()
    # the fake LLM method records its attempts but no token usage: counted, and said so
    assert any("12 queries have no token counts" in n for n in notes), notes
    assert all("token counts" in n or "no cost without a price" in n for n in notes), notes
    assert files.usage_csv.read_text().splitlines()[1].startswith("icpi,m,,12,12,0,0,0,12,")
    # a bare results file works too, reports land beside it
    summary2, files2, _ = write_report(tmp_path / "results.jsonl")
    assert files2.plot == files.plot and summary2.rows == summary.rows


@pytest.mark.skipif(shutil.which("pdflatex") is None, reason="pdflatex is not installed")
def test_latex_tables_compile(paper, tmp_path):
    records = table1_records(model="openai:gpt_4o@https://h/v1", ablation=True)
    records += run_records({("icpi", "embedded&50%#", t): [0.5] for t in TASKS})
    summary = summarise(records, iterations=2)
    body = latex_table(summary) + latex_table2(table2(summary))
    (tmp_path / "t.tex").write_text(
        "\\documentclass{article}\n\\usepackage{booktabs}\n\\begin{document}\n"
        + body
        + "\\end{document}\n"
    )
    done = subprocess.run(
        ["pdflatex", "-interaction=nonstopmode", "-halt-on-error", "t.tex"],
        cwd=tmp_path, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert done.returncode == 0, done.stdout[-2000:]
