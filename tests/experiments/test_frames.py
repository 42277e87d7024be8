"""A run's records as pandas DataFrames: `icpi.experiments.load` and `load_attempts`."""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

import pytest

pd = pytest.importorskip("pandas", reason="pandas is the optional extra icpi[pandas]")

sys.path.insert(0, str(Path(__file__).resolve().parent))
from report_fakes import episode, icpi_run, run_records  # noqa: E402

import icpi.experiments  # noqa: E402
from icpi.experiments.frames import ATTEMPT_COLUMNS, ITERATION_COLUMNS  # noqa: E402
from icpi.report import write_report  # noqa: E402


def write_run(folder: Path, records: list[dict], iterations: int) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "results.jsonl").write_text("".join(json.dumps(r) + "\n" for r in records))
    config = {
        "tasks": sorted({r["task"] for r in records}), "task_versions": {},
        "methods": sorted({r["method"] for r in records}),
        "models": sorted({r["model"] for r in records if r["model"]}), "options": {},
        "instances": sorted({r["instance"] for r in records}), "iterations": iterations,
        "icpi_version": "test", "datasets": {}, "dataset_files": {},
        "cost_units": {"slide": "m", "roll-gc": "px"}, "created": "2025-01-01T00:00:00+00:00",
        "format": 2,
    }  # fmt: skip
    (folder / "config.json").write_text(json.dumps(config))
    return folder


README = Path(__file__).resolve().parents[2] / "README.md"


def readme_example(run: Path):
    """The README's three lines that recompute Table 1, run on `run`: the value they print."""
    blocks = README.read_text().split("```python\n")[1:]
    (block,) = [b.split("```")[0] for b in blocks if "icpi.experiments.load(" in b]
    lines = block.strip().splitlines()
    assert len(lines) == 3 and lines[-1].startswith("print(") and lines[-1].endswith(")")
    namespace: dict = {}
    exec("\n".join(lines[:-1]).replace('"runs/mine"', repr(str(run))), namespace)
    return eval(lines[-1][len("print(") : -1], namespace)


def test_the_readme_example_recomputes_table_1_from_the_records(tmp_path):
    records = run_records(
        {("knn-5", None, "slide"): [0.2, 0.4, 0.9], ("icpi", "gpt", "slide"): [0.1, 0.3],
         ("icpi", "gpt", "roll-gc"): [5.0, 7.5, 3.25]},
        iterations=3,
    )  # fmt: skip
    # a failed episode counts with its best before the failure; an incomplete one does not
    records += episode("slide", "knn-5", 7, [0.8, 0.6, None])
    records += episode("slide", "icpi", 8, [0.9, 0.05], model="gpt")  # stopped early
    run = write_run(tmp_path / "run", records, iterations=3)
    write_report(run)
    table = readme_example(run).reset_index()
    table["model"] = table["model"].fillna("")  # a baseline has no model (NaN): "" in the CSV
    found = {(t.task, t.method, t.model): t for t in table.itertuples()}
    rows = list(csv.DictReader((run / "table.csv").open()))
    assert len(rows) == len(found) == 3
    for row in rows:
        stats = found[(row["task"], row["method"], row["model"])]
        assert f"{stats.mean:.6g}" == row["mean"]
        assert f"{stats._5:.6g}" == row["std"]  # the ddof=0 lambda
        assert int(stats.count) == int(row["n"])
    assert int(found[("slide", "knn-5", "")].count) == 4  # 3 complete + the failed one


def test_one_row_per_iteration_with_the_documented_columns(tmp_path):
    folder = icpi_run(tmp_path / "run")
    df = icpi.experiments.load(folder)
    assert list(df.columns) == [name for name, _ in ITERATION_COLUMNS]
    lines = (folder / "results.jsonl").read_text().splitlines()
    assert len(df) == len(lines) == 2 * 4
    icpi_rows = df[df.method == "icpi"].sort_values("iteration")
    assert icpi_rows.iteration.tolist() == [0, 1, 2, 3]
    assert icpi_rows.label.iloc[0] == "ICPI" and icpi_rows.model.iloc[0] == "scripted"
    assert icpi_rows.final.tolist() == [False, False, False, True]
    assert (icpi_rows.status == "complete").all()
    assert icpi_rows.unit.iloc[0] == "m"  # config.json records each task's cost unit
    first = icpi_rows.iloc[1]
    assert first.n_attempts == 2 and first.model_calls == 2 and first.cached == 0
    assert first.reply == "0.05 -0.05" and first.fallback is False
    assert first.prompt.endswith(";") and len(first.attempts) == 2
    assert df.best_iteration.dtype == "Int64" and df.cost.dtype == float
    halfway = df[df.method == "halfway"]
    assert halfway.model.isna().all() and halfway.prompt.isna().all()
    assert (halfway.n_attempts == 0).all() and halfway.fallback.isna().all()


def test_the_attempts_frame_has_a_row_per_request(tmp_path):
    folder = icpi_run(tmp_path / "run")
    attempts = icpi.experiments.load_attempts(folder)
    assert list(attempts.columns)[: len(ATTEMPT_COLUMNS)] == [n for n, _ in ATTEMPT_COLUMNS]
    df = icpi.experiments.load(folder)
    assert len(attempts) == df.n_attempts.sum()
    one = attempts[attempts.iteration == 1]
    assert one.reply.tolist() == ["nonsense", "0.05 -0.05"]
    assert one.parse_error.iloc[0].startswith("expected 2 numbers")
    assert one.used.tolist() == [False, True]
    assert one.temperature.tolist() == [0.0, 0.7]


def test_without_pandas_the_error_says_how_to_install_it(tmp_path, monkeypatch):
    folder = icpi_run(tmp_path / "run", iterations=1)
    monkeypatch.setitem(sys.modules, "pandas", None)
    with pytest.raises(icpi.experiments.PandasMissing, match=r"pip install 'icpi\[pandas\]'"):
        icpi.experiments.load(folder)
