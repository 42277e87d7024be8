"""The command line of looking at a run: `icpi show`, `icpi report --html/--format/--mlflow`,
and what a benchmark says about the response cache."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

sys.path.insert(0, str(Path(__file__).resolve().parent / "experiments"))
from experiment_fakes import install_fake_registries  # noqa: E402

from icpi.cli import app  # noqa: E402

runner = CliRunner()


@pytest.fixture(autouse=True)
def fakes(monkeypatch, tmp_path):
    install_fake_registries(monkeypatch)
    monkeypatch.chdir(tmp_path)


def invoke(*args: str):
    return runner.invoke(app, list(args))


from icpi.llm.base import LanguageModel  # noqa: E402


class ScriptedLLM(LanguageModel):
    """Answers every request with a small step; counts the requests that reach it."""

    name = "scripted"
    accepts_grammar = False
    calls = 0

    def generate(self, request):
        from icpi.llm.base import Completion

        ScriptedLLM.calls += 1
        return Completion("0.010 -0.010")

    def cache_identity(self) -> dict:
        return {"backend": "scripted"}


def register_asker(monkeypatch, cache_dir: Path) -> None:
    """An LLM method "asker" that asks through the real attempt loop, and `--model fake` as
    ScriptedLLM behind the real response cache in `cache_dir`."""
    import icpi.llm
    import icpi.methods
    from icpi.llm.cache import CachedModel, ResponseCache
    from icpi.methods.base import Method, best_so_far, step_from
    from icpi.methods.llm_attempts import AttemptSettings, ask
    from icpi.methods.prompt import DECIMAL

    class Asker(Method):
        uses_llm = True

        def __init__(self, model):
            self.model = model

        def propose(self, task, history, seed):
            best = best_so_far(history)
            prompt = f"best {best.theta.round(3).tolist()} error {best.error.round(3).tolist()};"
            answer = ask(self.model, prompt, parse=lambda r: DECIMAL.parse(r, 2), seed=seed,
                         settings=AttemptSettings(retries=0), n_history=len(history))  # fmt: skip
            delta = answer.value if answer.value is not None else np.zeros(2)
            return step_from(task, best.theta, delta - 0.5 * best.error, prompt=prompt,
                             **answer.record())  # fmt: skip

    icpi.methods.register("asker", label="Asker", group="icpi", uses_llm=True,
                          factory=lambda task, dataset, model: Asker(model))  # fmt: skip
    monkeypatch.setattr(icpi.llm, "make_model",
                        lambda spec, **kw: CachedModel(ScriptedLLM(), ResponseCache(cache_dir)),
                        raising=False)  # fmt: skip


def test_a_benchmark_says_how_many_replies_came_from_the_cache(tmp_path, monkeypatch):
    register_asker(monkeypatch, tmp_path / "cache")
    args = ["benchmark", "-t", "fake", "-m", "asker", "--instances", "2", "--iterations", "3"]
    first = invoke(*args, "--out", str(tmp_path / "first"))
    assert first.exit_code == 0, first.output
    text = " ".join(first.output.split())
    assert "LLM: 6 proposals, 6 replies: 0 from the response cache, 6 model calls" in text
    calls = ScriptedLLM.calls
    again = invoke(*args, "--out", str(tmp_path / "again"))  # an identical rerun
    assert again.exit_code == 0, again.output
    assert ScriptedLLM.calls == calls
    text = " ".join(again.output.split())
    assert ("done in" in text and "LLM: 6 proposals, 6 replies: 6 from the response cache, 0 "
            "model calls (this session)") in text  # fmt: skip
    # resuming a finished run asks nothing this session; the report counts the whole run
    resumed = " ".join(invoke("benchmark", "--out", str(tmp_path / "again")).output.split())
    assert "(this session)" not in resumed
    assert "LLM: 6 proposals, 6 replies: 6 from the response cache" in resumed


def test_show_prints_a_proposal_as_plain_text(tmp_path, monkeypatch):
    register_asker(monkeypatch, tmp_path / "cache")
    out = tmp_path / "run"
    assert invoke("benchmark", "-t", "fake", "-m", "asker,halfway", "--instances", "1",
                  "--iterations", "2", "--out", str(out)).exit_code == 0  # fmt: skip
    result = invoke("show", str(out), "--method", "asker", "--iteration", "2")
    assert result.exit_code == 0, result.output
    assert "\x1b[" not in result.output  # not a terminal: no colour
    assert "| best [" in result.output and 'reply:  "0.010 -0.010"' in result.output
    assert "from the response cache" in result.output and "executed:  x " in result.output
    table = invoke("show", str(out), "-t", "fake", "-m", "asker", "--instance", "0")
    assert table.exit_code == 0 and "x [m]" in table.output
    bad = invoke("show", str(out), "--instance", "0")
    assert bad.exit_code == 1 and "choose one with --method" in " ".join(bad.output.split())
    assert invoke("show", str(out), "-m", "asker", "--iteration", "-1").exit_code != 0


def test_report_writes_html_and_plots_in_the_format_asked(tmp_path):
    out = tmp_path / "run"
    assert invoke("benchmark", "-t", "fake", "-m", "halfway", "--instances", "1",
                  "--iterations", "2", "--out", str(out)).exit_code == 0  # fmt: skip
    result = invoke("report", str(out), "--html", "--format", "svg")
    assert result.exit_code == 0, result.output
    assert (out / "report.html").is_file() and (out / "convergence.svg").is_file()
    assert (out / "convergence_log.svg").read_bytes().startswith(b"<?xml")
    assert "report: " in result.output
    refused = invoke("report", str(out), "--format", "jpg")
    assert refused.exit_code == 1 and "'jpg' is not one of png, pdf, svg" in refused.output
    lone = invoke("report", str(out), "--videos")
    assert lone.exit_code == 1 and "give --html too" in lone.output


def test_report_logs_to_mlflow_offline(tmp_path):
    pytest.importorskip("mlflow", reason="MLflow is the optional extra icpi[mlflow]")
    out = tmp_path / "run"
    assert invoke("benchmark", "-t", "fake", "-m", "halfway", "--instances", "1",
                  "--iterations", "1", "--out", str(out)).exit_code == 0  # fmt: skip
    result = invoke("report", str(out), "--mlflow", str(tmp_path / "store"))
    assert result.exit_code == 0, result.output
    text = " ".join(result.output.split())
    assert "MLflow: run " in text and "1 episodes as nested runs" in text
    assert (tmp_path / "store" / "mlflow.db").is_file()
    # `--mlflow` alone is the local default store, ./mlruns
    from icpi.cli import with_optional_values

    assert with_optional_values(["report", "r", "--mlflow"]) == ["report", "r", "--mlflow",
                                                                  "mlruns"]  # fmt: skip
    again = invoke("benchmark", "--out", str(out), "--html", "--mlflow", "mlruns")
    assert again.exit_code == 0, again.output
    assert (tmp_path / "mlruns" / "mlflow.db").is_file() and (out / "report.html").is_file()
