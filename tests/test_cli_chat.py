"""The paper's models through the command line: `--model openai:gpt-4o` reaches the chat route
of (a fake of) OpenAI's API; the raw API names the chat spec; tokens and cost are accounted."""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

sys.path.insert(0, str(Path(__file__).parent / "llm"))
from fake_openai import FakeOpenAI  # noqa: E402

from icpi.cli import app  # noqa: E402

runner = CliRunner()


def invoke(*args):
    return runner.invoke(app, [str(a) for a in args], catch_exceptions=False)


def one_line(output: str) -> str:
    return " ".join(output.split())


@pytest.fixture
def openai_api(monkeypatch, tmp_path):
    fake = FakeOpenAI()
    monkeypatch.setenv("OPENAI_BASE_URL", fake.url)
    monkeypatch.setenv("OPENAI_API_KEY", "sk-test")
    monkeypatch.setenv("ICPI_CACHE_DIR", str(tmp_path / "cache"))
    yield fake
    fake.close()


def records(folder: Path) -> list[dict]:
    return [json.loads(line) for line in (folder / "results.jsonl").read_text().splitlines()]


def test_the_paper_s_model_by_its_name_reaches_the_chat_route(openai_api, tmp_path):
    out = tmp_path / "run"
    result = invoke(
        "benchmark", "-t", "slide", "-m", "icpi,icsi,in-weights", "--model", "openai:gpt-4o",
        "--instances", "1", "--iterations", "2", "--out", out,
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    posts = [r for r in openai_api.requests if r["method"] == "POST"]
    assert posts and {r["path"] for r in posts} == {"/v1/chat/completions"}
    assert {r["body"]["model"] for r in posts} == {"gpt-4o"}
    rows = records(out)
    assert {r["api"] for r in rows} == {"chat"} and {r["model"] for r in rows} == {"openai:gpt-4o"}
    asked = sum(r["proposal"]["usage"]["queries"] for r in rows if r["proposal"])
    assert asked == len(posts)
    fingerprints = {a["system_fingerprint"] for r in rows if r["proposal"]
                    for a in r["proposal"]["attempts"]}  # fmt: skip
    assert len(fingerprints) == 1 and fingerprints.pop().startswith("fp_")


def test_a_chat_model_through_the_raw_api_is_one_line_naming_the_chat_spec(openai_api, tmp_path):
    out = tmp_path / "run"
    result = invoke(
        "benchmark", "-t", "slide", "-m", "icpi", "--model", "openai-text:gpt-4o",
        "--instances", "1", "--iterations", "1", "--out", out,
    )  # fmt: skip
    assert result.exit_code == 1
    text = one_line(result.output)
    assert "This is a chat model and not supported in the v1/completions endpoint" in text
    assert f"--model openai:gpt-4o@{openai_api.url}" in text
    assert f"resume with: icpi benchmark --out {out}" in text and "Traceback" not in text


def run_chat(out, *extra, model="openai:gpt-4o"):
    return invoke(
        "benchmark", "-t", "slide", "-m", "icpi", "--model", model, "--instances", "1",
        "--iterations", "1", "--out", out, *extra,
    )  # fmt: skip


def test_a_system_message_and_omitted_parameters_are_sent_recorded_and_resumed(
    openai_api, tmp_path
):
    out = tmp_path / "run"
    result = run_chat(out, "--system", "Be exact.", "--omit-param", "top_p", "--no-cache")
    assert result.exit_code == 0, result.output
    config = json.loads((out / "config.json").read_text())
    assert config["system"] == "Be exact." and config["omit_params"] == ["top_p"]
    body = openai_api.posts("/v1/chat/completions")[0]
    assert body["messages"][0] == {"role": "system", "content": "Be exact."}
    assert "top_p" not in body and body["temperature"] == 0.0
    (proposal,) = [r["proposal"] for r in records(out) if r["proposal"]]
    assert proposal["messages"] == body["messages"]
    # resuming takes them from the folder; another system message is refused
    assert invoke("benchmark", "--out", out, "--no-cache").exit_code == 0
    changed = invoke("benchmark", "--out", out, "--system", "Be brief.", "--no-cache")
    assert changed.exit_code == 1 and "config differs in system" in one_line(changed.output)


@pytest.mark.parametrize(
    "extra, model, needle",
    [
        (("--omit-param", "grammar"), "openai:gpt-4o", "--omit-param 'grammar' is not a parameter"),
        (("--system", "x"), "embedded", "--system is the system message of chat models"),
        (("--price", "gpt-4o=2.5"), "openai:gpt-4o", "is not MODEL=IN,OUT"),
        (("--query-latency", "0", "--dry-run"), "openai:gpt-4o", "--query-latency must be"),
    ],
)
def test_bad_chat_options_are_one_error_line(openai_api, tmp_path, extra, model, needle):
    result = run_chat(tmp_path / "run", *extra, model=model)
    assert result.exit_code == 1 and needle in one_line(result.output)
    assert openai_api.posts() == []


def test_a_model_that_refuses_stop_names_the_option_and_runs_with_it(openai_api, tmp_path):
    refused = run_chat(tmp_path / "a", model="openai:o3-mini")
    assert refused.exit_code == 1
    assert "--omit-param stop" in one_line(refused.output)
    again = run_chat(tmp_path / "b", "--omit-param", "stop", "--omit-param", "temperature",
                     model="openai:o3-mini")  # fmt: skip
    assert again.exit_code == 0, again.output
    sent = openai_api.posts()[-1]
    assert "stop" not in sent and "temperature" not in sent


def test_the_report_prints_tokens_and_cost_and_the_dry_run_predicts_them(openai_api, tmp_path):
    out = tmp_path / "run"
    args = ("benchmark", "-t", "slide", "-m", "icpi,icsi,in-weights,knn-5", "--model",
            "openai:gpt-4o", "--instances", "2", "--iterations", "3", "--out", out)  # fmt: skip
    dry = invoke(*args, "--dry-run", "--price", "gpt-4o=2.50,10.00", "--concurrency", "8",
                 "--query-latency", "2")  # fmt: skip
    assert dry.exit_code == 0, dry.output
    text = one_line(dry.output)
    summary = re.search(r"dry run: .*? (\d[\d,]*) input and ([\d,]+) output tokens, \$([\d.]+) at "
                        r"the given prices", text)  # fmt: skip
    assert summary, text
    assert "at --concurrency 8 (2 s per endpoint query)" in text
    assert openai_api.posts() == [] and not out.exists()  # nothing was run
    assert invoke(*args).exit_code == 0
    report = invoke("report", out, "--price", "gpt-4o=2.50,10.00")
    assert report.exit_code == 0, report.output
    usage = (out / "usage.csv").read_text().splitlines()
    assert usage[0].startswith("method,model,api,proposals,queries,cached,input_tokens")
    rows = {line.split(",")[0]: line.split(",") for line in usage[1:]}
    assert set(rows) == {"icpi", "icsi", "in-weights"}
    posts = openai_api.posts("/v1/chat/completions")
    assert sum(int(r[4]) for r in rows.values()) == len(posts)
    # the dry run's expected tokens are the run's within the queries' spread: the prompt
    # tokens of one query per proposal match closely; retries add the rest
    predicted = int(summary.group(1).replace(",", ""))
    actual = sum(int(r[6]) for r in rows.values())
    assert 0.4 * predicted <= actual <= 2.0 * predicted
    assert "LLM queries, tokens and cost per method and model" in report.output


def test_a_used_up_quota_stops_the_run_at_once_and_it_resumes_later(openai_api, tmp_path):
    out = tmp_path / "run"
    args = ("benchmark", "-t", "slide", "-m", "icpi", "--model", "openai:gpt-4o",
            "--instances", "2", "--iterations", "2", "--out", out, "--no-cache")  # fmt: skip
    openai_api.quota_exhausted = True
    stopped = invoke(*args)
    text = one_line(stopped.output)
    assert stopped.exit_code == 1 and "You exceeded your current quota" in text
    assert "not retried" in text and f"resume with: icpi benchmark --out {out}" in text
    before = len(openai_api.posts())
    openai_api.quota_exhausted = False
    assert invoke("benchmark", "--out", out, "--no-cache").exit_code == 0
    assert before == 1  # the quota error was not retried
    assert len(openai_api.posts()) > before
    assert len(records(out)) == 2 * 3
