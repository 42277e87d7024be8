"""Building a task's dataset with the builder it declares, and the refusals of options that do
not fit the builder (``icpi dataset build``); preparing a collection on a real system."""

from __future__ import annotations

import json
from contextlib import contextmanager
from pathlib import Path

import pytest

import icpi.data.build
import icpi.data.hindsight
from icpi.data import shipped_path, user_path
from icpi.errors import InputError
from icpi.experiments import build_task_dataset, prepare_collection


class Built:
    """What a builder returns, as far as the dispatch uses it."""

    training_seeds = {1_000_000, 1_000_001}

    def __len__(self) -> int:
        return 7

    def save(self, path):
        self.saved = Path(path)
        return Path(path)


@pytest.fixture
def builders(monkeypatch):
    """Replace both builders by recorders of their arguments."""
    calls = []

    def brute_force(task, progress=None, **kwargs):
        progress(1, 2)
        calls.append(("brute-force", task.name, kwargs))
        return Built()

    def hindsight(task, settings, journal=None, progress=None, **kwargs):
        calls.append(("hindsight", task.name, settings, journal))
        return Built()

    monkeypatch.setattr(icpi.data.build, "build_dataset", brute_force)
    monkeypatch.setattr(icpi.data.hindsight, "build_hindsight", hindsight)
    return calls


@contextmanager
def progress(label):
    progress.labels.append(label)
    yield lambda done, total: progress.reports.append((done, total))


progress.labels, progress.reports = [], []


def test_the_task_chooses_its_builder_and_unset_counts_stay_the_builders(builders, tmp_path):
    built = build_task_dataset("slide", progress=progress, out=tmp_path / "s.npz", instances=3)
    assert builders == [("brute-force", "slide", {"n_instances": 3})]
    assert progress.labels[-1] == "slide: instances" and progress.reports[-1] == (1, 2)
    assert built.path == tmp_path / "s.npz"
    assert built.summary.startswith("7 examples from 2 instances in ")
    assert f" s -> {tmp_path / 's.npz'} (a benchmark of slide uses the shipped dataset unless " \
           f"given --dataset {tmp_path / 's.npz'})" in built.summary  # fmt: skip


def test_by_default_a_dataset_goes_to_the_user_data_directory_never_into_the_package(builders):
    built = build_task_dataset("slide", progress=progress)
    assert built.path == user_path("slide") != shipped_path("slide")
    assert "ICPI_DATA_DIR" not in str(built.path) and built.path.parent.name.startswith("icpi-data")
    built = build_task_dataset("slide", progress=progress, out=shipped_path("slide"))
    assert built.path == shipped_path("slide") and "uses the shipped" not in built.summary


def test_roll_gc_builds_by_hindsight_with_its_guides_kept_to_the_goal_region(builders):
    built = build_task_dataset("roll-gc", progress=progress, instances=4, samples_per_instance=2)
    (kind, task, settings, journal), = builders  # fmt: skip
    assert (kind, task, journal) == ("hindsight", "roll-gc", None)
    assert (settings.guides, settings.alternatives) == (4, 2)
    assert settings.goal_region == ((210.0, 135.0), (400.0, 225.0))
    assert built.path == user_path("roll-gc") and " 4 guides (hindsight) in " in built.summary
    build_task_dataset("roll-gc", progress=progress, in_goal_region=False)
    assert builders[-1][2].goal_region is None


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [({"builder": "bogus"}, "--builder 'bogus' is not one of: brute-force, hindsight"),
     ({"in_goal_region": True}, "--in-goal-region / --any-guide are for the hindsight builder"),
     ({"journal": Path("j.jsonl")}, "--journal is for the hindsight builder"),
     ({"builder": "hindsight", "in_goal_region": True},
      "hindsight relabelling needs a goal-conditioned task"),
     ({"instances": 0}, "--instances must be an integer >= 1, got 0"),
     ({"first_seed": -1}, "--first-instance must be an integer >= 0, got -1")],
)  # fmt: skip
def test_options_that_do_not_fit_the_builder_are_refused(builders, kwargs, message):
    with pytest.raises(InputError, match=message.replace("(", r"\(").replace(")", r"\)")):
        build_task_dataset("slide", progress=progress, **kwargs)
    assert builders == []


def test_a_goal_region_is_needed_to_keep_guides_to_it(builders):
    with pytest.raises(InputError, match="'slide-gc' does not declare a goal region"):
        build_task_dataset("slide-gc", builder="hindsight", in_goal_region=True,
                           progress=progress)  # fmt: skip


def test_a_collection_is_for_real_tasks_and_attaches_their_executor():
    with pytest.raises(InputError, match="'slide' is simulated: build its dataset with"):
        prepare_collection("slide", "manual", None, guides=2, alternatives=1, seed=0,
                           in_goal_region=False)  # fmt: skip
    task, settings = prepare_collection("roll-gc-real", "manual", None, guides=2, alternatives=1,
                                        seed=3, in_goal_region=True)  # fmt: skip
    assert task.executor is not None and (settings.guides, settings.seed) == (2, 3)
    assert settings.goal_region == task.goal_region
    with pytest.raises(InputError, match="--guides must be an integer >= 1, got 0"):
        prepare_collection("roll-gc-real", "manual", None, guides=0, alternatives=1, seed=0,
                           in_goal_region=False)  # fmt: skip


# ------------------------------------------------------------------- in worker processes

#: the example plugin's pure-Python task, named as MODULE:NAME (a worker imports the module)
THROW = "icpi_throw.throw:throw-gc"


@pytest.fixture
def throw_on_path(monkeypatch):
    monkeypatch.syspath_prepend(str(Path(__file__).resolve().parents[2] / "examples" / "throw"))


def same_content(a, b) -> bool:
    import numpy as np

    arrays = zip(a.arrays().values(), b.arrays().values(), strict=True)
    return all(np.array_equal(x, y) for x, y in arrays) and a.meta["settings"] == b.meta[
        "settings"] and a.meta["stats"] == b.meta["stats"]  # fmt: skip


def test_a_build_in_worker_processes_is_the_serial_build_bit_for_bit(throw_on_path, tmp_path):
    serial = build_task_dataset(THROW, progress=progress, instances=4, samples_per_instance=3,
                                out=tmp_path / "serial.npz")  # fmt: skip
    parallel = build_task_dataset(THROW, progress=progress, instances=4, samples_per_instance=3,
                                  out=tmp_path / "parallel.npz", workers=2)  # fmt: skip
    assert " in 2 worker processes -> " in parallel.summary
    assert progress.reports[-1] == (4, 4)
    assert same_content(serial.dataset, parallel.dataset) and len(parallel.dataset) == 12


def test_a_hindsight_build_in_workers_journals_every_guide_and_resumes(throw_on_path, tmp_path):
    from icpi.data import load

    kwargs = dict(builder="hindsight", instances=3, samples_per_instance=2, progress=progress)
    serial = build_task_dataset(THROW, out=tmp_path / "serial.npz", **kwargs)
    journal = tmp_path / "j.jsonl"
    parallel = build_task_dataset(THROW, out=tmp_path / "p.npz", journal=journal, workers=2,
                                  **kwargs)  # fmt: skip
    lines = journal.read_text().splitlines()
    kinds = [json.loads(line)["kind"] for line in lines]
    executions = serial.dataset.meta["stats"]["executions"]
    # the header, then each execution's intent and its outcome, a guide's lines together
    assert kinds[0] == "header" and kinds.count("intent") == executions
    assert len(kinds) == 1 + 2 * executions
    for key in ("executions", "guides_outside_goal_region", "cost"):
        assert serial.dataset.meta["stats"][key] == parallel.dataset.meta["stats"][key]
    import numpy as np

    assert np.array_equal(serial.dataset.theta, parallel.dataset.theta)
    again = build_task_dataset(THROW, out=tmp_path / "p.npz", journal=journal, workers=2,
                               **kwargs)  # fmt: skip
    assert again.dataset.meta["stats"]["reused_from_journal"] == 3 * 3  # nothing executed twice
    assert journal.read_text().splitlines() == lines
    assert np.array_equal(load(tmp_path / "p.npz").theta, serial.dataset.theta)
