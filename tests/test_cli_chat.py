"""The paper's models through the command line: `--model openai:gpt-4o` reaches the chat route
of (a fake of) OpenAI's API; the raw API names the chat spec; tokens and cost are accounted."""

from __future__ import annotations

import json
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
