"""A run logged to MLflow, offline: a local SQLite store and artifacts folder, read back with
MLflow's own client."""

from __future__ import annotations

import csv
import json
import socket

import pytest
from report_fakes import icpi_run

from icpi.report import TrackingError, log_to_mlflow, write_html, write_report
from icpi.report.tracking import logged_metrics, metric_name, store_location

mlflow = pytest.importorskip("mlflow", reason="MLflow is the optional extra icpi[mlflow]")
pytestmark = pytest.mark.filterwarnings("ignore:The ``noload`` loader strategy:DeprecationWarning")


@pytest.fixture(scope="module")
def offline():
    """No connection may be opened while logging (the store is a local file)."""
    attempts = []

    def refuse(sock, address, *args):
        attempts.append(address)
        raise OSError(f"this test is offline: no connection to {address}")

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(socket.socket, "connect", refuse)
        mp.setenv("MLFLOW_TRACKING_URI", "http://127.0.0.1:9")  # must not be used
        yield attempts


@pytest.fixture(scope="module")
def logged(tmp_path_factory, offline):
    root = tmp_path_factory.mktemp("tracked")
    folder = icpi_run(root / "run", instances=(0, 1))
    write_report(folder)
    write_html(folder)
    result = log_to_mlflow(folder, root / "mlruns")
    assert offline == []  # nothing tried to leave the machine
    return folder, result, root


def test_the_run_is_logged_with_its_config_metrics_and_files(logged):
    folder, result, root = logged
    assert result.tracking_uri == f"sqlite:///{root / 'mlruns' / 'mlflow.db'}"
    client = mlflow.tracking.MlflowClient(tracking_uri=result.tracking_uri)
    run = client.get_run(result.run_id)
    config = json.loads((folder / "config.json").read_text())
    assert run.data.params["iterations"] == "3"
    assert json.loads(run.data.params["methods"]) == config["methods"]
    assert run.data.tags["icpi.run_folder"] == str(folder.resolve())
    assert run.info.run_name == "run" and run.info.status == "FINISHED"
    files = {f.path for f in client.list_artifacts(result.run_id)}
    assert {"config.json", "table.md", "table.csv", "table.tex", "usage.md", "usage.csv",
            "convergence.png", "convergence_log.png", "report.html"} <= files  # fmt: skip
    assert result.artifacts == len(files)
    local = root / "mlruns" / "artifacts"
    assert any(local.rglob("table.csv"))  # the artifacts are local files


def test_table_1_and_the_convergence_curves_are_metrics(logged):
    folder, result, _ = logged
    metrics = logged_metrics(result)
    rows = list(csv.DictReader((folder / "table.csv").open()))
    assert len(rows) == 2
    for row in rows:
        name = "fake/" + row["method"] + (f"/{row['model']}" if row["model"] else "")
        assert metrics[f"final_mean/{name}"] == [(0, pytest.approx(float(row["mean"]),
                                                                   rel=1e-5))]  # fmt: skip
        assert metrics[f"final_n/{name}"] == [(0, float(row["n"]))]
        curve = metrics[f"best_cost_mean/{name}"]
        assert [step for step, _ in curve] == [0, 1, 2, 3]
        assert curve[-1][1] == pytest.approx(float(row["mean"]), rel=1e-5)
    assert (
        metrics["llm_model_calls"][0][1] + metrics["llm_cached_replies"][0][1]
        == (metrics["llm_replies"][0][1])
    )


def test_every_episode_is_a_nested_run_with_its_best_cost_per_iteration(logged):
    folder, result, _ = logged
    client = mlflow.tracking.MlflowClient(tracking_uri=result.tracking_uri)
    children = client.search_runs(
        [result.experiment_id], filter_string=f"tags.mlflow.parentRunId = '{result.run_id}'"
    )
    assert len(children) == result.episodes == 4
    records = [json.loads(line) for line in (folder / "results.jsonl").read_text().splitlines()]
    for child in children:
        params = child.data.params
        mine = sorted((r for r in records if r["method"] == params["method"]
                       and r["instance"] == int(params["instance"])),
                      key=lambda r: r["iteration"])  # fmt: skip
        history = client.get_metric_history(child.info.run_id, "best_cost")
        assert [(m.step, m.value) for m in sorted(history, key=lambda m: m.step)] == [
            (r["iteration"], r["best_cost"]) for r in mine
        ]
        assert child.data.tags["icpi.status"] == "complete"


def test_store_locations_and_a_missing_mlflow(tmp_path, monkeypatch):
    import sys

    uri, artifacts = store_location(tmp_path / "store")
    assert uri == f"sqlite:///{tmp_path / 'store' / 'mlflow.db'}"
    assert artifacts == (tmp_path / "store" / "artifacts").as_uri()
    assert store_location("http://tracking.example:5000") == ("http://tracking.example:5000", None)
    assert metric_name("slide", "icpi", "openai:gpt-4o@http://x") == (
        "slide/icpi/openai_gpt-4o_http___x"
    )
    monkeypatch.setitem(sys.modules, "mlflow", None)
    with pytest.raises(TrackingError, match=r"pip install 'icpi\[mlflow\]'"):
        log_to_mlflow(tmp_path, tmp_path / "store")


def test_a_file_uri_is_a_local_folder_and_an_unusable_store_is_one_line(tmp_path, offline):
    # MLflow refuses its own file store (maintenance mode): file: is read as the folder form
    uri, artifacts = store_location((tmp_path / "store").as_uri())
    assert uri == f"sqlite:///{tmp_path / 'store' / 'mlflow.db'}"
    assert artifacts == (tmp_path / "store" / "artifacts").as_uri()
    folder = icpi_run(tmp_path / "run", instances=(0,))
    logged = log_to_mlflow(folder, (tmp_path / "store").as_uri())
    assert logged.tracking_uri == uri and logged.episodes > 0
    blocked = tmp_path / "a-file"
    blocked.write_text("not an SQLite database\n" * 20)
    for store in (f"sqlite:///{blocked / 'sub' / 'x.db'}", f"sqlite:///{blocked}"):
        with pytest.raises(TrackingError, match=r"^MLflow store sqlite:///.* cannot be used: \S"):
            log_to_mlflow(folder, store)
