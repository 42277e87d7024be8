"""The documentation command checker (scripts/check_doc_commands.py, run by .ci/run): how it
reads commands out of Markdown, which rule runs each documented command, and what a failure
says. The commands themselves run in CI, not here."""

from __future__ import annotations

import importlib.util
import re
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
_spec = importlib.util.spec_from_file_location(
    "check_doc_commands", REPO / "scripts" / "check_doc_commands.py"
)
checker = importlib.util.module_from_spec(_spec)
sys.modules["check_doc_commands"] = checker
_spec.loader.exec_module(checker)

PAGE = """# A page

```bash
icpi tasks                      # a comment
# a line that is only a comment

icpi benchmark --task slide \\
    --instances 100 --out "runs/a #1"
for t in a b; do
  echo $t \\
     done-ish
done
```

```python
print("one program")
print("of two lines")
```

```json
{"not": "run"}
```
"""


def test_commands_are_read_with_their_lines_continuations_and_compounds(tmp_path):
    page = tmp_path / "page.md"
    page.write_text(PAGE)
    found = checker.extract(page, "page.md")
    assert [(c.line, c.language) for c in found] == [
        (4, "bash"), (7, "bash"), (9, "bash"), (16, "python")
    ]  # fmt: skip
    assert found[0].text == "icpi tasks"
    assert found[1].text == 'icpi benchmark --task slide --instances 100 --out "runs/a #1"'
    assert found[2].text == "for t in a b; do echo $t done-ish; done"
    assert found[3].text == 'print("one program")\nprint("of two lines")'


def test_every_documented_command_has_a_plan_and_every_rule_is_used():
    commands = checker.commands_of()
    assert len(commands) > 30
    plans = checker.plans(commands)
    for p in plans:
        assert p.run is not None or p.rule is not None, p.command.where
        if p.run is not None:
            assert "{repo}" not in p.run
            # the long protocols always shrink: no benchmark runs 100 instances or 20 iterations
            assert not re.search(r"--instances (100|[1-9]\d)\b", p.run), p.command.where
            assert "my_robot.py" not in p.run, p.command.where
            # nothing writes into the shipped datasets, nor outside the page's folder
            if p.run.startswith("icpi dataset build"):
                assert p.run.count("--out ") == 1, p.command.where
            # (the checkout itself may live under /tmp, as a CI clone does)
            outside = p.run.replace(str(checker.REPO), "{checkout}")
            assert not re.search(r"(^|[\s=])/tmp/", outside), p.command.where
            assert not re.search(r"(^|\s)pip install -e", p.run), p.command.where
            # a script that runs in the checkout writes its run under the page's folder
            if "scripts/quickstart.sh" in p.run:
                assert "--out {here}/" in p.run, p.command.where
    used = {p.rule.match for p in plans if p.rule is not None}
    stale = [r.match for r in checker.RULES if r.match not in used]
    assert not stale, f"rules that match no documented command (remove them): {stale}"


def test_a_data_block_that_names_its_file_is_written_where_the_pages_commands_run(tmp_path):
    page = tmp_path / "page.md"
    page.write_text(
        "```toml\n# prices.toml: per million tokens\n[m]\ninput = 1.0\n```\n\n"
        "```toml\n[no] # a block that names no file is not a file\n```\n\n"
        "```bash\ncat prices.toml\n```\n"
    )
    found = checker.extract(page, "page.md")
    assert [c.language for c in found] == ["file", "bash"]
    env = checker.environment(tmp_path, "x")
    for command in found:
        assert checker.run(checker.plan(command), tmp_path, env).ok
    written = (tmp_path / "prices.toml").read_text()
    assert written == "# prices.toml: per million tokens\n[m]\ninput = 1.0\n"


def test_the_first_matching_rule_wins_and_a_skip_says_why():
    text = "icpi benchmark --preset paper --ray auto"
    rule = checker.rule_for(text)
    assert rule.skip and "Ray cluster" in rule.why
    plan = checker.plan(checker.Command("x.md", 3, "bash", "icpi benchmark --task slide"))
    assert plan.run == "icpi benchmark --task slide " + checker.TINY_RUN
    assert "one instance" in plan.why


@pytest.mark.parametrize("language", ["bash", "python"])
def test_a_failure_names_the_file_the_line_and_the_command(tmp_path, language):
    text = "exit 3" if language == "bash" else "raise SystemExit(3)"
    command = checker.Command("docs/page.md", 12, language, text)
    outcome = checker.run(checker.plan(command), tmp_path, checker.environment(tmp_path, "x"))
    assert not outcome.ok
    report = outcome.report()
    assert report.startswith(f"FAIL docs/page.md:12: {text}") and "exit status 3" in report


def test_here_is_the_pages_temporary_folder(tmp_path):
    plan = checker.Plan(checker.Command("x.md", 1, "bash", "x"), "touch {here}/made", None, 30.0)
    assert checker.run(plan, tmp_path, checker.environment(tmp_path, "x")).ok
    assert (tmp_path / "made").is_file()


def test_commands_run_headless_with_the_checkouts_tools(tmp_path, monkeypatch):
    monkeypatch.setenv("MUJOCO_GL", "glfw")
    monkeypatch.setenv("DISPLAY", ":0")
    env = checker.environment(tmp_path, "http://127.0.0.1:1/v1")
    assert "MUJOCO_GL" not in env and "DISPLAY" not in env
    assert env["PATH"].split(":")[0] == str(REPO / ".venv" / "bin")
    assert env["ICPI_CACHE_DIR"].startswith(str(tmp_path))
    command = checker.Command("x.md", 1, "bash", "icpi --help > /dev/null")
    assert checker.run(checker.plan(command), tmp_path, env).ok


def test_the_stub_endpoint_answers_three_numbers(tmp_path):
    import icpi.llm
    from icpi.llm.base import CompletionRequest

    endpoint = checker.StubEndpoint()
    try:
        model = icpi.llm.make_model(f"openai:stub@{endpoint.url}", cache=None)
        reply = model.generate(CompletionRequest(prompt="p", max_tokens=8))
        assert len(reply.text.split()) == 3
    finally:
        endpoint.close()


def test_a_command_past_its_timeout_is_killed_with_what_it_started(tmp_path):
    import time

    command = checker.Command("docs/page.md", 7, "bash", "a long command")
    plan = checker.Plan(command, "(echo $BASHPID > child; sleep 60) & sleep 60", None, 1.0)
    outcome = checker.run(plan, tmp_path, checker.environment(tmp_path, "x"))
    assert not outcome.ok and "killed after 1 s" in outcome.report()
    assert outcome.seconds < 20
    child = int((tmp_path / "child").read_text())
    time.sleep(0.5)
    status = Path(f"/proc/{child}/status")
    # gone, or a zombie that its new parent has not reaped yet: not running either way
    assert not status.exists() or "\tZ" in status.read_text().split("State:")[1].split("\n")[0]


def test_a_variable_a_command_sets_and_a_rules_carry_reach_the_pages_later_commands(tmp_path):
    rules = (
        checker.Rule(r"^install$", "a test", replace=(("install", "true"),), carry="export B=2"),
    )
    commands = [
        checker.Command("a.md", 1, "bash", 'A="one two"'),
        checker.Command("a.md", 2, "bash", "install"),
        checker.Command("a.md", 3, "bash", 'test "$A" = "one two" && test "$B" = 2'),
        checker.Command("a.md", 4, "python", "import os; assert os.environ['B'] == '2'"),
        checker.Command("b.md", 1, "bash", 'test -z "${A:-}${B:-}"'),
    ]
    planned = checker.plans(commands, rules=rules)
    assert planned[2].carried == ('A="one two"', "export B=2")
    env = checker.environment(tmp_path, "x")
    assert all(checker.run(p, tmp_path, env).ok for p in planned)
    alone = checker.plan(commands[2], rules=rules)
    assert not checker.run(alone, tmp_path, env).ok


def test_a_command_run_as_before_is_skipped_unless_it_writes_the_pages_folder():
    def planned(file, text, carried=()):
        return checker.Plan(checker.Command(file, 1, "bash", text), text, None, 1.0, carried)

    once = checker.deduplicated([
        planned("a.md", "icpi tasks"), planned("b.md", "icpi tasks"),
        planned("c.md", "icpi tasks", ("export X=1",)),
        planned("a.md", "make {here}/x"), planned("b.md", "make {here}/x"),
    ])  # fmt: skip
    assert [p.run is not None for p in once] == [True, False, True, True, True]
    assert "a.md:1" in once[1].why


def test_an_example_plugin_installs_into_the_pages_folder_and_its_tasks_load(tmp_path):
    import subprocess

    def examples_status():
        status = ["git", "status", "--short", "--ignored", "examples"]
        return subprocess.run(status, cwd=REPO, capture_output=True, check=True).stdout

    before = examples_status()
    page = [
        checker.Command("x.md", 1, "bash", "pip install -e examples/throw"),
        checker.Command("x.md", 2, "bash", "icpi tasks --check throw-gc"),
    ]
    install, check = checker.plans(page)
    assert "pip" not in install.run and install.run.endswith(" {here}/site")
    env = checker.environment(tmp_path, "x")
    assert not checker.run(checker.plan(page[1]), tmp_path, env).ok  # not installed yet
    assert checker.run(install, tmp_path, env).ok
    outcome = checker.run(check, tmp_path, env)
    assert outcome.ok, outcome.output
    assert (tmp_path / "site" / "icpi_throw" / "throw.py").is_file()
    assert examples_status() == before
