"""A benchmark's settings from the command line's values: defaults, presets, a resumed
folder's own settings, the models' options and the executors of real systems."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from experiment_fakes import FakeTask, install_fake_registries

from icpi.errors import InputError
from icpi.experiments import (
    BenchmarkSettings,
    SerialPool,
    ThreadPool,
    attach_executors,
    build_plans,
    model_options,
    parse_theta,
    read_config,
    resolve_benchmark,
    run_benchmark,
)


@pytest.fixture
def fakes(monkeypatch):
    install_fake_registries(monkeypatch)


def test_defaults_fill_what_is_not_given(fakes):
    got = resolve_benchmark(tasks=["fake"], first_instance=4)
    assert (got.tasks, got.methods, got.seeds, got.iterations) == (("fake",), None, range(4, 7), 10)
    assert got.models == ("embedded",) and got.datasets == () and got.resumed is None
    assert got.model_options == {"constrain": "auto", "cache": True}


def test_a_preset_gives_what_the_options_leave_out(fakes, monkeypatch):
    import icpi.experiments.presets as presets

    monkeypatch.setattr(presets.Preset, "resolve_tasks", lambda self: ["fake", "fake-gc"])
    got = resolve_benchmark(preset="paper", iterations=3, methods=["halfway"])
    assert got.tasks == ("fake", "fake-gc") and got.methods == ("halfway",)
    assert (len(got.seeds), got.iterations) == (100, 3)


def test_a_folder_resumes_with_its_own_settings(fakes, tmp_path):
    plans = build_plans(["fake"], ["halfway"], models=["fake"])
    run_benchmark(plans, instances=[3, 4], iterations=2, out=tmp_path / "run")
    told = []
    got = resolve_benchmark(out=tmp_path / "run", notify=told.append)
    assert told == [f"resuming {tmp_path / 'run'} with its settings"]
    assert got.resumed == tmp_path / "run"
    assert (got.tasks, got.methods, got.seeds, got.iterations) == (("fake",), ("halfway",),
                                                                   (3, 4), 2)  # fmt: skip
    assert got.models == ("fake",) and got.constrain == read_config(tmp_path / "run")["constrain"]
    with pytest.raises(InputError, match="--instances 3 differs from the run's 2"):
        resolve_benchmark(out=tmp_path / "run", instances=3)


def test_without_tasks_preset_or_folder_the_refusal_says_what_to_give(fakes, tmp_path):
    with pytest.raises(
        InputError,
        match=r"give --task TASK \(known: .*fake.*\) or --preset "
        r"\(quickstart \| paper \| ablations\), or --out DIR",
    ):
        resolve_benchmark(out=tmp_path / "nothing-here")


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [({"instances": 0}, "--instances must be an integer >= 1, got 0"),
     ({"iterations": 0}, "--iterations must be an integer >= 1, got 0"),
     ({"first_instance": -1}, "--first-instance must be an integer >= 0, got -1"),
     ({"constrain": "maybe"}, "--constrain must be one of auto, on, off, got 'maybe'"),
     ({"cache": Path("c"), "no_cache": True}, "give --cache DIR or --no-cache, not both"),
     ({"request_timeout": 0.0}, "--request-timeout must be a positive number of seconds"),
     ({"request_retries": -1}, "--request-retries must be an integer >= 0, got -1")],
)  # fmt: skip
def test_bad_values_are_refused_naming_the_option(fakes, kwargs, message):
    with pytest.raises(InputError, match=message.replace("(", r"\(").replace(")", r"\)")):
        resolve_benchmark(tasks=["fake"], **kwargs)


def test_model_options_are_what_make_model_takes():
    assert model_options(None, None, True, 5.0, 2) == {
        "constrain": "auto", "cache": False, "timeout": 5.0, "retries": 2
    }  # fmt: skip
    assert model_options("off", Path("/c"), False, None, None)["cache"] == Path("/c")


def test_the_plan_request_carries_the_settings(fakes):
    settings = BenchmarkSettings(
        tasks=("fake",), methods=("halfway",), seeds=(0,), iterations=1, models=("fake",),
        options={}, constrain=None, datasets=(Path("d.npz"),), model_options={"cache": False},
    )  # fmt: skip
    request = settings.plan_request()
    assert request.tasks == ("fake",) and request.dataset_files == ("d.npz",)
    assert request.model_options == {"cache": False}


class RealTask(FakeTask):
    name = "fake-real"
    deterministic = False

    def attach(self, spec, *, timeout_s=None):
        self.attached = (spec, timeout_s)
        return spec


def test_executors_go_to_real_tasks_and_only_there():
    real, simulated = RealTask(), FakeTask()
    attach_executors([simulated, real], "manual", 5.0, SerialPool())
    assert real.attached == ("manual", 5.0)
    attach_executors([simulated], None, None)  # nothing to attach, nothing asked
    with pytest.raises(InputError, match="'fake-real' runs on a real system: give --executor"):
        attach_executors([RealTask()], None, None)
    with pytest.raises(InputError, match="--executor is for real tasks.*fake are simulated"):
        attach_executors([simulated], "manual", None)
    with pytest.raises(InputError, match="--executor-timeout needs --executor"):
        attach_executors([simulated], None, 3.0)
    with pytest.raises(InputError, match="one episode at a time.*drop --workers"):
        attach_executors([RealTask()], "manual", None, ThreadPool(2))


def test_theta_text_is_numbers_or_refused_naming_the_part():
    assert parse_theta("0.1, 0.3,0.6") == [0.1, 0.3, 0.6]
    assert np.isnan(parse_theta("nan")[0])  # the task refuses it, naming its parameters
    with pytest.raises(InputError, match="'x' in '0,x,1' is not a number"):
        parse_theta("0,x,1")


def test_the_paper_presets_run_the_papers_loop_unless_an_option_says_otherwise():
    paper = resolve_benchmark(preset="paper")
    llm = [m for m in paper.methods if m in ("icpi", "icsi", "in-weights")]
    assert len(llm) == 3 and all(paper.options[m] == {"resample_repeats": False} for m in llm)
    assert paper.options["random-shooting"] == {}
    again = resolve_benchmark(preset="ablations", options=["icpi:resample_repeats=true"])
    assert again.options["icpi"] == {"resample_repeats": True}
    assert again.options["icpi-state-goal"] == {"resample_repeats": False}
    quick = resolve_benchmark(preset="quickstart")
    assert quick.options["icpi"] == {}  # the method's default: resample repeats


def test_start_policies_go_to_every_task_or_to_the_one_named(fakes):
    every = resolve_benchmark(tasks=["fake", "fake-gc"], theta_0=["0.2,0.4"])
    assert every.theta_0 == {"fake": [0.2, 0.4], "fake-gc": [0.2, 0.4]}
    one = resolve_benchmark(tasks=["fake", "fake-gc"], theta_0=["fake-gc=0.1,-0.5"])
    assert one.theta_0 == {"fake-gc": [0.1, -0.5]} and one.plan_request().theta_0 == one.theta_0
    with pytest.raises(InputError, match="two start policies"):
        resolve_benchmark(tasks=["fake"], theta_0=["0.2,0.4", "fake=0.1,0.1"])
    with pytest.raises(InputError, match="--theta0 must be .* got 'fake=0.1,x'"):
        resolve_benchmark(tasks=["fake"], theta_0=["fake=0.1,x"])


def test_a_resumed_folder_keeps_its_start_policy(fakes, tmp_path):
    plans = build_plans(["fake"], ["halfway"], models=["fake"], theta_0={"fake": [0.2, 0.4]})
    run_benchmark(plans, instances=[3], iterations=2, out=tmp_path / "run")
    got = resolve_benchmark(out=tmp_path / "run")
    assert got.theta_0 == {"fake": [0.2, 0.4]}
    assert resolve_benchmark(out=tmp_path / "run", theta_0=["0.3,0.4"]).theta_0 == {
        "fake": [0.3, 0.4]
    }  # given beside a resume: the folder's config check then refuses it (test_runner)


# ------------------------------------------------- where tasks and datasets are found again


def run_with_dataset(tmp_path, monkeypatch, where="data/fake.npz"):
    """A finished run of the fake task with a dataset file given by a relative path, started
    from `tmp_path`; returns (run folder, dataset path)."""
    from experiment_fakes import fake_dataset

    monkeypatch.chdir(tmp_path)
    path = fake_dataset(FakeTask()).save(tmp_path / where)
    settings = resolve_benchmark(tasks=["fake"], methods=["halfway"], models=["fake"],
                                 instances=2, iterations=1, datasets=[Path(where)])  # fmt: skip
    run_benchmark(settings.plan_request(), instances=list(settings.seeds), iterations=1,
                  out=Path("run"))  # fmt: skip
    return tmp_path / "run", path


def test_a_run_records_the_dataset_by_absolute_path_and_resumes_from_anywhere(
    fakes, tmp_path, monkeypatch
):
    folder, path = run_with_dataset(tmp_path, monkeypatch)
    config = read_config(folder)
    assert config["dataset_files"] == {"fake": str(path.resolve())}
    assert config["task_sources"] == {"fake": {"kind": "registered", "module": None,
                                               "distribution": None, "version": None,
                                               "entry_point": None}}  # fmt: skip
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    got = resolve_benchmark(out=folder)
    assert got.datasets == (path.resolve(),)
    run_benchmark(got.plan_request(), instances=list(got.seeds), iterations=got.iterations,
                  out=folder)  # fmt: skip


def test_a_relative_path_of_an_older_folder_is_found_beside_the_run_by_its_checksum(
    fakes, tmp_path, monkeypatch
):
    import json

    folder, path = run_with_dataset(tmp_path, monkeypatch)
    config = json.loads((folder / "config.json").read_text())
    config["dataset_files"] = {"fake": "data/fake.npz"}  # as written before absolute paths
    del config["task_sources"]  # ... and before sources were recorded
    (folder / "config.json").write_text(json.dumps(config))
    monkeypatch.chdir(tmp_path / "data")
    assert resolve_benchmark(out=folder).datasets == (path.resolve(),)
    got = resolve_benchmark(out=folder)
    # the older folder's config lacks task_sources: resume does not compare it
    run_benchmark(got.plan_request(), instances=list(got.seeds), iterations=1, out=folder)


def test_a_missing_or_changed_dataset_names_the_file_and_what_to_pass(fakes, tmp_path, monkeypatch):
    from experiment_fakes import fake_dataset

    folder, path = run_with_dataset(tmp_path, monkeypatch)
    moved = path.rename(tmp_path / "moved.npz")
    with pytest.raises(
        InputError,
        match=(
            rf"cannot resume {folder}: its task 'fake' used the dataset {path.resolve()} \(sha256 "
            r"[0-9a-f]{16}\.\.\., 4 examples\), which is not there now; pass --dataset FILE"
        ),
    ):
        resolve_benchmark(out=folder)  # fmt: skip
    assert resolve_benchmark(out=folder, datasets=[moved]).datasets == (moved,)
    fake_dataset(FakeTask(), seeds=(200, 201)).save(path)  # other content at the same path
    with pytest.raises(InputError, match=f"{path.resolve()} exist but hold other content"):
        resolve_benchmark(out=folder)


def test_resume_refuses_a_task_from_another_source(fakes, tmp_path, monkeypatch):
    import json

    folder, _ = run_with_dataset(tmp_path, monkeypatch)
    config = json.loads((folder / "config.json").read_text())
    config["task_sources"]["fake"] = {"kind": "entry-point", "module": "lab_tasks",
                                      "distribution": "lab-tasks", "version": "1.0",
                                      "entry_point": "lab = lab_tasks"}  # fmt: skip
    (folder / "config.json").write_text(json.dumps(config))
    got = resolve_benchmark(out=folder)
    with pytest.raises(InputError, match="its config differs in task_sources .*lab-tasks"):
        run_benchmark(got.plan_request(), instances=list(got.seeds), iterations=1, out=folder)


def test_a_module_task_resumes_as_module_colon_name():
    from icpi.experiments.config import task_reference, task_references

    module = {"kind": "module", "module": "my_tasks", "distribution": None, "version": None}
    assert task_reference("throw-gc", module) == "my_tasks:throw-gc"
    assert task_reference("slide", {"kind": "builtin", "module": "icpi.tasks.slide"}) == "slide"
    assert task_references({"tasks": ["a", "b"], "task_sources": {"a": module}}) == {
        "a": "my_tasks:a", "b": "b"}  # fmt: skip


def test_seeds_are_a_range_and_a_count_above_the_maximum_is_refused_before_anything(fakes):
    got = resolve_benchmark(tasks=["fake"], instances=100_000)
    assert got.seeds == range(0, 100_000)  # never a list built from the user's number
    with pytest.raises(InputError, match="--instances 1000000000 is more than the 100,000"):
        resolve_benchmark(tasks=["fake"], instances=10**9)
