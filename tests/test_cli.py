"""The `icpi` command line: every command, and clear refusals of bad input."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

sys.path.insert(0, str(Path(__file__).resolve().parent / "experiments"))
from experiment_fakes import (  # noqa: E402
    FAKE_METHODS,
    HIDDEN_METHODS,
    FakeTask,
    NoisyMethod,
    fake_dataset,
    install_fake_registries,
    register_fake_methods,
)

from icpi.cli import app  # noqa: E402

runner = CliRunner()


@pytest.fixture(autouse=True)
def fakes(monkeypatch, tmp_path):
    install_fake_registries(monkeypatch)
    monkeypatch.chdir(tmp_path)


def invoke(*args: str):
    return runner.invoke(app, list(args))


def refused(result, *needles: str) -> None:
    """Exit code != 0, the message names what it should, and no traceback."""
    assert result.exit_code != 0, result.output
    assert isinstance(result.exception, SystemExit), result.exception
    assert "Traceback" not in result.output
    text = " ".join(result.output.split())
    for needle in needles:
        assert needle in text, (needle, text)


def records(folder: Path) -> list[dict]:
    return [json.loads(line) for line in (folder / "results.jsonl").read_text().splitlines()]


def test_tasks_lists_bounds_and_units():
    result = invoke("tasks")
    assert result.exit_code == 0, result.output
    assert "fake" in result.output and "x [0, 1] m" in result.output
    assert "icpi/Fake-v1" in result.output  # gym ids carry the task version (fake-1)


def test_benchmark_runs_all_methods_by_default_and_reports(tmp_path):
    result = invoke("benchmark", "--task", "fake", "--instances", "2", "--iterations", "3")
    assert result.exit_code == 0, result.output
    (folder,) = (tmp_path / "runs").iterdir()
    recs = records(folder)
    assert {r["method"] for r in recs} == set(FAKE_METHODS)
    assert {r["instance"] for r in recs} == {0, 1}
    assert len(recs) == len(FAKE_METHODS) * 2 * 4
    for name in ("table.md", "table.csv", "convergence.png", "config.json"):
        assert (folder / name).is_file()
    for name in ("table.md", "table.csv", "convergence.png", "results.jsonl"):
        assert str(folder.relative_to(tmp_path) / name) in result.output
    assert "Table 1: final best cost" in result.output


def test_tasks_and_methods_are_comma_separated_or_repeated(tmp_path):
    out = tmp_path / "run"
    result = invoke("benchmark", "-t", "fake,fake-gc", "--method", "halfway,noisy",
                    "-m", "fake-llm", "--instances", "1", "--iterations", "2", "--out", str(out),
                    "--model", "fake")  # fmt: skip
    assert result.exit_code == 0, result.output
    config = json.loads((out / "config.json").read_text())
    assert config["methods"] == ["halfway", "noisy", "fake-llm"]
    assert config["tasks"] == ["fake", "fake-gc"] and config["models"] == ["fake"]
    # repeated -t gives the same run (resumes into the folder: nothing to do)
    again = invoke("benchmark", "-t", "fake", "-t", "fake-gc", "--method", "halfway,noisy",
                   "-m", "fake-llm", "--instances", "1", "--iterations", "2", "--out", str(out),
                   "--model", "fake")  # fmt: skip
    assert again.exit_code == 0, again.output


def test_theta0_sets_the_start_of_every_episode_and_a_resume_keeps_it(tmp_path):
    out = str(tmp_path / "run")
    result = invoke("benchmark", "-t", "fake", "-m", "halfway", "--instances", "2",
                    "--iterations", "2", "--theta0", "0.2,0.4", "--out", out)  # fmt: skip
    assert result.exit_code == 0, result.output
    assert {tuple(r["theta"]) for r in records(Path(out)) if r["iteration"] == 0} == {(0.2, 0.4)}
    assert json.loads((Path(out) / "config.json").read_text())["theta_0"] == {"fake": [0.2, 0.4]}
    assert invoke("benchmark", "--out", out).exit_code == 0
    refused(invoke("benchmark", "--out", out, "--theta0", "fake=0.3,0.4"), "theta_0", "0.3")
    refused(invoke("benchmark", "-t", "fake", "-m", "halfway", "--theta0", "0.2,5", "--dry-run"),
            "outside its bounds", "[0.2, 5.0]")  # fmt: skip


def test_resume_with_only_the_folder_and_refuse_other_settings(tmp_path, monkeypatch):
    register_fake_methods(HIDDEN_METHODS)
    out = str(tmp_path / "run")
    result = invoke("benchmark", "-t", "fake", "-m", "halfway,ctrl-c", "--instances", "2",
                    "--iterations", "4", "--out", out)  # fmt: skip
    assert result.exit_code == 130
    assert f"resume with: icpi benchmark --out {out}" in " ".join(result.output.split())
    partial = records(Path(out))
    refused(invoke("benchmark", "-t", "fake", "-m", "halfway,ctrl-c", "--instances", "2",
                   "--iterations", "5", "--out", out), "iterations", "4", "5")  # fmt: skip
    # the interrupting method is swapped for a normal one under the same name
    monkeypatch.setitem(HIDDEN_METHODS, "ctrl-c", FAKE_METHODS["halfway"])
    result = invoke("benchmark", "--out", out)
    assert result.exit_code == 0, result.output
    assert "resuming" in result.output
    final = records(Path(out))
    assert final[: len(partial)] == partial and len(final) == 2 * 2 * 5


def test_preset_values_are_overridden_by_options(tmp_path):
    out = tmp_path / "run"
    result = invoke("benchmark", "--preset", "paper", "-t", "fake", "--instances", "2",
                    "--iterations", "1", "--out", str(out), "-m", "halfway")  # fmt: skip
    assert result.exit_code == 0, result.output
    config = json.loads((out / "config.json").read_text())
    assert config["instances"] == [0, 1] and config["iterations"] == 1
    assert config["models"] == ["embedded"]


@pytest.mark.parametrize(
    ("args", "needles"),
    [
        (("benchmark", "-t", "nope"), ["unknown task 'nope'", "fake"]),
        (("benchmark", "-t", "fake", "-m", "halfway,bogus"), ["unknown method 'bogus'", "noisy"]),
        (("benchmark", "--preset", "huge"), ["unknown preset 'huge'", "quickstart", "paper"]),
        (("benchmark", "-t", "fake", "--instances", "0"), ["--instances", ">= 1", "got 0"]),
        (("benchmark", "-t", "fake", "--iterations", "-2"), ["--iterations", "got -2"]),
        (("benchmark", "-t", "fake", "--instances", "many"), ["--instances", "integer"]),
        (("benchmark", "-t", "fake", "-m", "fake-llm", "--model", "gpt"),
         ["unknown model spec 'gpt'", "embedded"]),
        (("benchmark",), ["--task", "--preset", "--out"]),
        (("report", "missing-folder"), ["no results at missing-folder"]),
        (("dataset", "show"), ["PATH", "--task"]),
        (("dataset", "show", "none.npz"), ["none.npz", "does not exist"]),
        (("dataset", "show", "--task", "nope"), ["unknown task 'nope'"]),
        (("dataset", "build", "--task", "nope"), ["unknown task 'nope'"]),
        (("dataset", "build", "--task", "fake", "--instances", "0"), ["--instances", "got 0"]),
    ],
)  # fmt: skip
def test_bad_input_is_refused_by_name(args, needles):
    refused(invoke(*args), *needles)


def test_report_refuses_a_corrupted_results_file(tmp_path):
    invoke("benchmark", "-t", "fake", "-m", "halfway", "--instances", "1", "--iterations", "2",
           "--out", "run")  # fmt: skip
    path = tmp_path / "run" / "results.jsonl"
    lines = path.read_text().splitlines()
    path.write_text("\n".join([lines[0], "{oops", *lines[1:]]) + "\n")
    refused(invoke("report", "run"), "line 2", "corrupted")


def test_report_prints_the_table_and_paths(tmp_path):
    invoke("benchmark", "-t", "fake", "-m", "halfway,noisy", "--instances", "2", "--iterations",
           "2", "--out", "run")  # fmt: skip
    result = invoke("report", "run/results.jsonl")
    assert result.exit_code == 0, result.output
    assert "noisy" in result.output and "n=2" in result.output
    assert "fake [m]" in result.output and "Table 2" not in result.output
    for name in ("table.md", "table.csv", "table.tex", "convergence.png", "convergence_log.png"):
        assert name in result.output and (tmp_path / "run" / name).is_file()


def test_dataset_build_and_show(tmp_path, monkeypatch):
    import icpi.data.build

    calls = {}

    def build_dataset(task, *, n_instances=30, samples_per_instance=10, first_seed=1_000_000,
                      progress=None):  # fmt: skip
        calls.update(task=task.name, n=n_instances, s=samples_per_instance, first=first_seed)
        for i in range(n_instances):
            progress(i + 1, n_instances)
        return fake_dataset(FakeTask(), seeds=range(first_seed, first_seed + n_instances))

    monkeypatch.setattr(icpi.data.build, "build_dataset", build_dataset)
    out = tmp_path / "fake.npz"
    result = invoke("dataset", "build", "--task", "fake", "--out", str(out), "--instances", "3")
    assert result.exit_code == 0, result.output
    assert calls == {"task": "fake", "n": 3, "s": 10, "first": 1_000_000}
    assert out.is_file() and "6 examples from 3 instances" in result.output
    result = invoke("dataset", "show", str(out))
    assert result.exit_code == 0, result.output
    assert "fake" in result.output and "1000000..1000002" in result.output
    # the built dataset is used by a benchmark, whose seeds must stay clear of it
    result = invoke("benchmark", "-t", "fake", "-m", "halfway", "--instances", "1",
                    "--iterations", "1", "--dataset", str(out), "--first-instance", "1000001",
                    "--out", "run")  # fmt: skip
    refused(result, "1000001", "training instances")


def test_a_model_endpoint_going_down_mid_run_keeps_the_results(tmp_path, monkeypatch):
    register_fake_methods(HIDDEN_METHODS)
    result = invoke("benchmark", "-t", "fake", "-m", "endpoint-down", "--instances", "1",
                    "--iterations", "3", "--out", "run")  # fmt: skip
    refused(result, "unreachable", "resume with: icpi benchmark --out run")
    assert [r["iteration"] for r in records(tmp_path / "run")] == [0, 1]


def error_lines(result) -> list[str]:
    return [line for line in result.output.splitlines() if line.startswith("error:")]


def test_icpi_errors_are_one_line_and_bugs_keep_their_traceback(tmp_path, monkeypatch):
    register_fake_methods(HIDDEN_METHODS)
    # icpi's own error root: one line, exit 1, no traceback, the text shown as it is
    result = invoke("benchmark", "-t", "fake", "-m", "refusing", "--instances", "1",
                    "--iterations", "3", "--out", "a")  # fmt: skip
    refused(result, "the [fake] backend refused [/bold] this request second line: xxx")
    (line,) = error_lines(result)
    assert line.endswith("x" * 300) and len(result.output.strip().splitlines()) <= 3
    # a bug is not caught: the exception (and so its traceback) reaches the caller
    result = invoke("benchmark", "-t", "fake", "-m", "buggy", "--instances", "1",
                    "--iterations", "3", "--out", "b")  # fmt: skip
    assert result.exit_code == 1
    assert type(result.exception) is KeyError, result.output
    assert result.exc_info[2] is not None
    assert not error_lines(result)
    # what was done before the bug is kept
    assert [r["iteration"] for r in records(tmp_path / "b")] == [0, 1]


def test_every_message_is_one_line_whatever_the_width(tmp_path, monkeypatch):
    register_fake_methods(HIDDEN_METHODS)
    deep = tmp_path / ("a-very-long-folder-name-" * 6) / "[run]"
    result = invoke("benchmark", "-t", "fake", "-m", "ctrl-c", "--instances", "1",
                    "--iterations", "3", "--out", str(deep))  # fmt: skip
    assert result.exit_code == 130
    (line,) = [x for x in result.output.splitlines() if x.startswith("interrupted")]
    assert line.endswith(f"resume with: icpi benchmark --out {deep}")
    result = invoke("benchmark", "-t", "fake", "-m", "endpoint-down", "--instances", "1",
                    "--iterations", "3", "--out", str(deep.parent / "down"))  # fmt: skip
    (line,) = error_lines(result)
    assert "unreachable" in line and line.endswith(f"--out {deep.parent / 'down'}")
    # a warning (a results line cut off by a kill) is one line too
    path = deep.parent / "down" / "results.jsonl"
    path.write_text(path.read_text() + '{"task": "fake", "method": "endpoint-down", ' + "x" * 200)
    result = invoke("report", str(path))
    notes = [x for x in result.output.splitlines() if "cut off" in x]
    assert len(notes) == 1 and notes[0].startswith("note:")


def test_several_models_run_every_llm_method_once_each_and_resume(tmp_path, monkeypatch):

    out = tmp_path / "run"
    register_fake_methods(HIDDEN_METHODS)
    result = invoke("benchmark", "-t", "fake", "-m", "halfway,fake-llm,ctrl-c", "--model",
                    "fake", "--model", "embedded", "--instances", "2", "--iterations", "3",
                    "--out", str(out))  # fmt: skip
    assert result.exit_code == 130, result.output
    config = json.loads((out / "config.json").read_text())
    assert config["models"] == ["fake", "embedded"]
    monkeypatch.setitem(HIDDEN_METHODS, "ctrl-c", FAKE_METHODS["halfway"])
    result = invoke("benchmark", "--out", str(out))
    assert result.exit_code == 0, result.output
    assert "models fake, embedded" in result.output
    recs = records(out)
    assert {(r["method"], r["model"]) for r in recs} == {
        ("halfway", None),
        ("ctrl-c", None),
        ("fake-llm", "fake"),
        ("fake-llm", "embedded"),
    }
    assert len(recs) == 4 * 2 * 4
    # the report has one row per (method, model)
    assert "fake-llm (fake)" in result.output and "fake-llm (embedded)" in result.output
    refused(invoke("benchmark", "-t", "fake", "-m", "fake-llm", "--model", "fake", "--model",
                   "fake", "--out", str(tmp_path / "twice")), "model is given twice")  # fmt: skip


def test_method_options_reach_the_registry_and_the_config(tmp_path):
    import icpi.methods
    from icpi.methods import MethodOption

    seen = []

    def build(task, dataset, model, scale=1.0, label="a", loud=False):
        seen.append({"scale": scale, "label": label, "loud": loud})
        return NoisyMethod()

    icpi.methods.register(
        "tunable", label="Tunable", group="baseline", factory=build,
        options=[MethodOption("scale", float, 1.0, "step scale"),
                 MethodOption("label", str, "a", "a label"),
                 MethodOption("loud", bool, False, "say more")],
    )  # fmt: skip
    out = tmp_path / "run"
    result = invoke("benchmark", "-t", "fake", "-m", "halfway,tunable", "--option",
                    "tunable:scale=0.5", "--option", "label=x y", "--instances", "1",
                    "--iterations", "1", "--out", str(out))  # fmt: skip
    assert result.exit_code == 0, result.output
    given = {"scale": 0.5, "label": "x y", "loud": False}
    assert seen == [given]
    config = json.loads((out / "config.json").read_text())
    assert config["options"] == {"tunable": given}
    # a resume rebuilds the method with the recorded options
    seen.clear()
    assert invoke("benchmark", "--out", str(out)).exit_code == 0
    assert seen == [given]
    # other options are another run
    refused(invoke("benchmark", "-t", "fake", "-m", "halfway,tunable", "--option",
                   "tunable:loud=yes", "--instances", "1", "--iterations", "1", "--out",
                   str(out)), "differs in options")  # fmt: skip
    # options naming nothing the run has are refused by name
    refused(invoke("benchmark", "-t", "fake", "-m", "halfway", "--option", "bogus:x=1"),
            "names method 'bogus'", "halfway")  # fmt: skip
    refused(invoke("benchmark", "-t", "fake", "-m", "halfway", "--option", "x=1"),
            "no method of this run accepts option 'x'")  # fmt: skip
    refused(invoke("benchmark", "-t", "fake", "-m", "halfway", "--option", "noequals"),
            "NAME=VALUE")  # fmt: skip


@pytest.mark.parametrize(
    ("change", "needles"),
    [
        (lambda r: r.update(instance="abc"), ["line 2", "'instance'", "int >= 0", '"abc"']),
        (lambda r: r.update(iteration=None), ["line 2", "'iteration'", "null"]),
        (lambda r: r.pop("requested_theta"), ["line 2", "lacks key 'requested_theta'"]),
    ],
)  # fmt: skip
def test_report_and_resume_refuse_an_ill_typed_record_in_one_line(tmp_path, change, needles):
    invoke("benchmark", "-t", "fake", "-m", "halfway", "--instances", "1", "--iterations", "2",
           "--out", "run")  # fmt: skip
    path = tmp_path / "run" / "results.jsonl"
    lines = path.read_text().splitlines()
    record = json.loads(lines[1])
    change(record)
    lines[1] = json.dumps(record)
    path.write_text("\n".join(lines) + "\n")
    for args in (("report", "run"), ("benchmark", "--out", "run")):
        result = invoke(*args)
        refused(result, "run/results.jsonl", *needles)
        assert len(error_lines(result)) == 1


@pytest.mark.parametrize(
    ("config", "needles"),
    [("{}", ["config.json", "lacks key 'tasks'"]),
     ("drop-iterations", ["config.json", "lacks key 'iterations'"]),
     ("[1]", ["config.json", "not hold a JSON object"]),
     ("{", ["config.json", "not readable JSON"])],
)  # fmt: skip
def test_a_bad_config_is_one_line_for_resume_and_report(tmp_path, config, needles):
    invoke("benchmark", "-t", "fake", "-m", "halfway", "--instances", "1", "--iterations", "2",
           "--out", "run")  # fmt: skip
    path = tmp_path / "run" / "config.json"
    if config == "drop-iterations":
        good = json.loads(path.read_text())
        del good["iterations"]
        config = json.dumps(good)
    path.write_text(config)
    for args in (("benchmark", "--out", "run"), ("report", "run")):
        result = invoke(*args)
        refused(result, *needles)
        assert len(error_lines(result)) == 1


def test_dry_run_counts_the_work_and_runs_nothing(tmp_path):
    result = invoke("benchmark", "-t", "fake", "-t", "fake-gc", "--instances", "4",
                    "--iterations", "5", "--dry-run", "--out", "run")  # fmt: skip
    assert result.exit_code == 0, result.output
    text = " ".join(result.output.split())
    # 2 tasks x 3 methods x 4 instances x (1 + 5) rollouts; fake-llm: 2 x 4 x 5 proposals
    assert "dry run: 144 rollouts, 40 LLM proposals" in text and "nothing was run" in text
    assert "measured now" in text
    assert not (tmp_path / "run").exists() and not (tmp_path / "runs").exists()


def test_dry_run_of_a_partial_run_counts_what_is_left(tmp_path):
    register_fake_methods(HIDDEN_METHODS)
    invoke("benchmark", "-t", "fake", "-m", "halfway,ctrl-c", "--instances", "2",
           "--iterations", "4", "--out", "run")  # fmt: skip
    done = records(tmp_path / "run")
    result = invoke("benchmark", "--out", "run", "--dry-run")
    assert result.exit_code == 0, result.output
    # halfway finished instance 0, ctrl-c stopped at its second proposal (2 records); the
    # partial episode replays its rollouts, the untouched ones run in full
    assert len(done) == 5 + 2
    assert "dry run: 15 rollouts" in " ".join(result.output.split())
    assert records(tmp_path / "run") == done


def test_figure_qualitative_writes_the_png_and_refuses_missing_episodes(tmp_path):
    invoke("benchmark", "-t", "fake", "-m", "halfway,fake-llm", "--instances", "2",
           "--iterations", "3", "--out", "run")  # fmt: skip
    result = invoke("figure", "qualitative", "run", "--task", "fake", "--instance", "1",
                    "--method", "fake-llm", "--frames", "0")  # fmt: skip
    assert result.exit_code == 0, result.output
    png = tmp_path / "run" / "qualitative-fake-fake-llm-1.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "qualitative-fake-fake-llm-1.png" in result.output
    refused(invoke("figure", "qualitative", "run", "--task", "fake", "--instance", "5",
                   "--frames", "0", "--method", "halfway"), "instance 5", "0, 1")  # fmt: skip
    refused(invoke("figure", "qualitative", "run", "--task", "fake", "--instance", "0",
                   "--frames", "-1"), "--frames", ">= 0")  # fmt: skip
    # the fake task cannot record a rollout for rendering: drawn without frames, and said
    result = invoke("figure", "qualitative", "run", "--task", "fake", "--instance", "0",
                    "--method", "halfway")  # fmt: skip
    assert result.exit_code == 0, result.output
    assert "'fake' does not record its rollouts" in " ".join(result.output.split())


def test_concurrency_runs_episodes_in_threads_with_the_records_of_a_serial_run(tmp_path):
    args = ("benchmark", "-t", "fake", "-t", "fake-gc", "--instances", "3", "--iterations", "3")
    assert invoke(*args, "--out", "serial").exit_code == 0
    result = invoke(*args, "--out", "threads", "--concurrency", "3")
    assert result.exit_code == 0, result.output
    assert "3 threads" in result.output

    def same(folder):
        timing = ("propose_s", "rollout_s", "time")
        recs = [{k: v for k, v in r.items() if k not in timing} for r in records(tmp_path / folder)]
        return sorted(recs, key=lambda r: (r["task"], r["method"], r["instance"], r["iteration"]))

    assert same("threads") == same("serial")
    refused(invoke(*args, "--concurrency", "2", "--workers", "2"), "goes with neither")
    refused(invoke(*args, "--workers", "0"), "--workers must be an integer >= 1, got 0")


def test_a_bare_ray_option_means_a_local_instance():
    from icpi.cli import with_optional_values

    assert with_optional_values(["benchmark", "--ray"]) == ["benchmark", "--ray", "local"]
    assert with_optional_values(["benchmark", "--ray", "--workers", "2"]) == [
        "benchmark", "--ray", "local", "--workers", "2"
    ]  # fmt: skip
    assert with_optional_values(["benchmark", "--ray", "auto"]) == ["benchmark", "--ray", "auto"]
    assert with_optional_values(["report", "--", "--ray"]) == ["report", "--", "--ray"]


def test_a_preset_picks_its_methods_by_tag_and_resumes_from_its_folder(tmp_path, monkeypatch):
    from experiment_fakes import HalfwayMethod, InterruptingMethod

    import icpi.methods

    table = {"tagged": HalfwayMethod, "stopper": InterruptingMethod}
    for name in table:
        icpi.methods.register(name, label=name, group="baseline", tags=("paper",),
                              factory=lambda task, data, model, _n=name: table[_n]())  # fmt: skip
    out = str(tmp_path / "run")
    result = invoke("benchmark", "--preset", "paper", "-t", "fake", "--instances", "2",
                    "--iterations", "3", "--out", out)  # fmt: skip
    assert result.exit_code == 130
    config = json.loads((Path(out) / "config.json").read_text())
    assert config["methods"] == ["tagged", "stopper"]  # the "paper" tag, not every method
    partial = records(Path(out))
    monkeypatch.setitem(table, "stopper", HalfwayMethod)
    result = invoke("benchmark", "--out", out)
    assert result.exit_code == 0, result.output
    final = records(Path(out))
    assert final[: len(partial)] == partial and len(final) == 2 * 2 * 4


def test_version_prints_the_installed_version():
    from importlib.metadata import version

    result = invoke("--version")
    assert result.exit_code == 0 and result.output.strip() == f"icpi {version('icpi')}"


def test_flags_are_shown_without_a_value_and_options_with_their_type():
    result = runner.invoke(app, ["benchmark", "--help"], env={"COLUMNS": "200"})
    assert result.exit_code == 0
    lines = {line.split()[1]: line for line in result.output.splitlines() if "│ --" in line}
    for flag in ("--dry-run", "--no-cache", "--help", "--html"):
        assert "<bool>" not in lines[flag], lines[flag]
    assert "<int>" in lines["--workers"]


def options_of() -> dict[str, dict[str, object]]:
    """Every command's visible options: "group command" -> {option name: click parameter}."""
    import typer.main

    found: dict[str, dict[str, object]] = {}

    def walk(command, path):
        if hasattr(command, "commands"):  # a group (typer's own click)
            for name, sub in command.commands.items():
                walk(sub, [*path, name])
            return
        found[" ".join(path)] = {
            opt: p for p in command.params if not getattr(p, "hidden", False) for opt in p.opts
        }

    walk(typer.main.get_command(app), [])
    return found


def test_one_idea_has_one_option_name_in_every_command():
    commands = options_of()
    # an instance (the seed of a task's hidden parameters) is --instance wherever one is chosen
    for name in ("render", "improve", "show", "figure qualitative"):
        assert "--instance" in commands[name], name
    assert {"--instances", "--first-instance"} <= set(commands["benchmark"])
    assert "--first-instance" in commands["dataset build"]
    # methods are --method (repeatable and comma-separated in benchmark), as tasks are --task
    for name in ("benchmark", "improve", "show", "figure qualitative"):
        assert "--method" in commands[name] and "-m" in commands[name], name
    assert all("--methods" not in opts for opts in commands.values())
    # --seed remains only where it is a random draw's seed, not an instance
    assert [n for n, opts in commands.items() if "--seed" in opts] == ["dataset collect"]
    # the same names take the same kind of value everywhere (one, or a list where repeatable)
    for option in ("--task", "--method", "--instance", "--out", "--model", "--cache",
                   "--frames", "--format", "--dataset", "--iterations"):  # fmt: skip
        kinds = {
            opts[option].bare_type().removeprefix("list[").removesuffix("]")
            for opts in commands.values()
            if option in opts
        }
        assert len(kinds) == 1, (option, kinds)


def test_the_first_release_spellings_still_work_with_a_note(tmp_path):
    result = invoke("benchmark", "-t", "fake", "--methods", "halfway", "--instances", "1",
                    "--iterations", "1", "--out", str(tmp_path / "run"))  # fmt: skip
    assert result.exit_code == 0, result.output
    assert "--methods is now --method" in " ".join(result.output.split())
    assert {r["method"] for r in records(tmp_path / "run")} == {"halfway"}
    both = invoke("benchmark", "-t", "fake", "--methods", "halfway", "--method", "noisy")
    assert both.exit_code == 2 and "give only --method" in " ".join(both.output.split())
    help_text = invoke("benchmark", "--help").output
    assert "--methods" not in help_text and "--method" in help_text


def test_listings_in_an_80_column_terminal_cut_no_name_short():
    import subprocess

    icpi_command = Path(sys.executable).with_name("icpi")
    env = {"PATH": str(icpi_command.parent), "COLUMNS": "80", "HOME": str(Path.home())}
    names = "import json, icpi.methods as m, icpi.tasks as t; print(json.dumps([m.names(), "
    names += "t.names()]))"
    methods, tasks = json.loads(subprocess.run([sys.executable, "-c", names], capture_output=True,
                                               text=True, env=env, check=True).stdout)  # fmt: skip
    for listing, names in (("methods", methods), ("tasks", tasks)):
        shown = subprocess.run(
            [str(icpi_command), listing], capture_output=True, text=True, env=env, check=True
        ).stdout
        assert "…" not in shown
        firsts = [line.split("│")[1].strip() for line in shown.splitlines() if "│" in line]
        assert set(names) <= set(firsts), listing
