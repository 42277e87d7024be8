"""Episodes in threads, worker processes and Ray tasks: the same records as a serial run,
resume, Ctrl-C, a worker killed mid-episode, an error inside a worker."""

from __future__ import annotations

import functools
import json
import multiprocessing
import traceback
import warnings

import pytest
from experiment_fakes import FakeTask, fake_plans

from icpi.experiments import (
    NumericsWarning,
    ProcessPool,
    ResumeError,
    SerialPool,
    ThreadPool,
    WorkerLostWarning,
    read_results,
    run_benchmark,
)
from icpi.experiments.pools import RemoteTraceback
from icpi.experiments.store import check_record
from icpi.llm.base import LLMError

INSTANCES = [0, 1, 2]
K = 4
TIMING = ("propose_s", "rollout_s", "time")


def key(record):
    return (record["task"], record["method"], record["model"], record["instance"],
            record["iteration"])  # fmt: skip


def same(records):
    """The records without their timing fields, in a fixed order (lines interleave)."""
    return sorted(({k: v for k, v in r.items() if k not in TIMING} for r in records), key=key)


def run(out, pool=None, source=fake_plans, **kwargs):
    return read_results(run_benchmark(source, instances=INSTANCES, iterations=K, out=out,
                                      pool=pool, **kwargs))  # fmt: skip


@pytest.fixture(scope="module")
def serial(tmp_path_factory):
    return run(tmp_path_factory.mktemp("serial"))


class StopAfter:
    """A progress display whose user presses Ctrl-C after `n` records."""

    def __init__(self, n: int) -> None:
        self.n = n

    def start(self, *args) -> None:
        pass

    def update(self, record) -> None:
        self.n -= 1
        if self.n <= 0:
            raise KeyboardInterrupt


def no_workers_left() -> bool:
    return not [p for p in multiprocessing.active_children() if p.name == "icpi-worker"]


def test_the_serial_reference_holds_every_episode(serial):
    assert {(r["task"], r["method"], r["model"]) for r in serial} == {
        (t, m, "fake" if m == "fake-llm" else None)
        for t in ("fake", "fake-gc")
        for m in ("halfway", "noisy", "crash", "fake-llm")
    }
    assert any(r["failed"] for r in serial)  # crash episodes end early


@pytest.mark.parametrize("pool", [lambda: ThreadPool(3), lambda: ProcessPool(2)],
                         ids=["threads", "processes"])  # fmt: skip
def test_parallel_records_equal_a_serial_run(tmp_path, serial, pool):
    records = run(tmp_path, pool())
    assert same(records) == same(serial)
    assert len({key(r) for r in records}) == len(records)
    assert no_workers_left()


def test_a_killed_worker_process_is_reported_and_its_episode_resumed(tmp_path, serial):
    marker = tmp_path / "killed"
    source = functools.partial(fake_plans, extra=("kill-once",), marker=str(marker))
    with pytest.warns(WorkerLostWarning, match=r"killed by signal SIGKILL.*'kill-once'"):
        records = run(tmp_path / "run", ProcessPool(2), source)
    assert marker.exists()  # the worker did die
    reference = run(tmp_path / "serial", SerialPool(), source)
    assert same(records) == same(reference)
    kill_once = [r for r in records if r["method"] == "kill-once"]
    assert len(kill_once) == 2 * len(INSTANCES) * (K + 1)
    assert no_workers_left()


@pytest.mark.parametrize("pool", [lambda: ThreadPool(2), lambda: ProcessPool(2)],
                         ids=["threads", "processes"])  # fmt: skip
def test_ctrl_c_stops_every_worker_and_loses_nothing(tmp_path, serial, pool):
    with pytest.raises(KeyboardInterrupt):
        run(tmp_path, pool(), progress=StopAfter(9))
    assert no_workers_left()
    lines = (tmp_path / "results.jsonl").read_text().splitlines()
    assert len(lines) >= 9 and all(json.loads(line) for line in lines)
    before = read_results(tmp_path)
    # resumed by another kind of pool, the run ends with the records of a serial run
    after = run(tmp_path, ProcessPool(2))
    assert after[: len(before)] == before
    assert same(after) == same(serial)


def test_an_error_in_a_worker_stops_the_run_with_its_traceback(tmp_path):
    source = functools.partial(fake_plans, extra=("endpoint-down",))
    with pytest.raises(LLMError, match="unreachable") as err:
        run(tmp_path, ProcessPool(2), source)
    assert isinstance(err.value.__cause__, RemoteTraceback)
    assert "experiment_fakes.py" in str(err.value.__cause__) and "in propose" in str(
        err.value.__cause__
    )
    assert no_workers_left()
    done = read_results(tmp_path)
    assert done and not any(r["method"] == "endpoint-down" and r["iteration"] >= 2
                            and r["instance"] == 1 for r in done)  # fmt: skip


def test_an_error_in_a_thread_is_raised_as_it_is(tmp_path):
    source = functools.partial(fake_plans, extra=("endpoint-down",))
    with pytest.raises(LLMError, match="unreachable") as err:
        run(tmp_path, ThreadPool(2), source)
    frames = traceback.extract_tb(err.value.__traceback__)
    assert any(f.filename.endswith("experiment_fakes.py") and f.name == "propose" for f in frames)


def test_a_worker_that_dies_while_starting_stops_the_run(tmp_path):
    from experiment_fakes import plans_that_kill_their_worker

    from icpi.experiments import RunnerError

    with pytest.raises(RunnerError, match=r"died while starting \(exit code 3\)"):
        run(tmp_path, ProcessPool(2), plans_that_kill_their_worker)
    assert no_workers_left()


def test_several_models_in_worker_processes(tmp_path):
    source = functools.partial(fake_plans, models=("model-a", "model-b"))
    serial = run(tmp_path / "serial", SerialPool(), source)
    parallel = run(tmp_path / "parallel", ProcessPool(2), source)
    assert same(parallel) == same(serial)
    assert {r["model"] for r in parallel if r["method"] == "fake-llm"} == {"model-a", "model-b"}


def test_ray_tasks_survive_ctrl_c_and_a_dead_worker_and_give_the_serial_records(tmp_path):
    ray = pytest.importorskip("ray")
    from icpi.experiments import RayPool

    marker = tmp_path / "killed"
    source = functools.partial(fake_plans, extra=("kill-once",), marker=str(marker))
    out = tmp_path / "ray"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with pytest.raises(KeyboardInterrupt):
            run(out, RayPool(cpus=2), source, progress=StopAfter(15))
        assert not ray.is_initialized()  # Ctrl-C stopped the tasks and the local instance
        lines = (out / "results.jsonl").read_text().splitlines()
        assert len(lines) >= 15 and all(json.loads(line) for line in lines)
        before = read_results(out)
        records = run(out, RayPool(cpus=2), source)
    assert not ray.is_initialized()
    assert records[: len(before)] == before
    assert marker.exists()  # a Ray worker was killed in one of the two runs
    lost = [w for w in caught if issubclass(w.category, WorkerLostWarning)]
    assert len(lost) == 1 and "Ray worker died" in str(lost[0].message)
    reference = run(tmp_path / "serial", SerialPool(), source)
    assert same(records) == same(reference)


def test_a_plan_request_builds_real_plans_in_worker_processes(tmp_path):
    from icpi.experiments import PlanRequest

    request = PlanRequest(tasks=("slide",), methods=("random-shooting", "knn-5"))
    kwargs = {"instances": [0], "iterations": 1}
    serial = read_results(run_benchmark(request, out=tmp_path / "a", **kwargs))
    parallel = read_results(
        run_benchmark(request, out=tmp_path / "b", pool=ProcessPool(2), **kwargs)
    )

    def outcome(records):  # rollout_info holds the rollout's own wall time
        return [{k: v for k, v in r.items() if k not in (*TIMING, "rollout_info")}
                for r in sorted(records, key=key)]  # fmt: skip

    assert outcome(parallel) == outcome(serial) and len(serial) == 4


@pytest.mark.parametrize(
    ("kwargs", "expected"),
    [({}, "SerialPool"), ({"workers": 3}, "ProcessPool"),
     ({"concurrency": 4}, "ThreadPool"), ({"ray": "local"}, "RayPool"),
     ({"ray": "auto", "workers": 2}, "RayPool")],
)  # fmt: skip
def test_the_command_line_chooses_one_pool(kwargs, expected):
    from icpi.experiments import pool_for

    chosen = pool_for(**kwargs)
    assert type(chosen).__name__ == expected
    if "workers" in kwargs or "concurrency" in kwargs:
        assert chosen.slots == kwargs.get("workers", kwargs.get("concurrency"))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [({"workers": 0}, "--workers must be an integer >= 1, got 0"),
     ({"concurrency": -1}, "--concurrency must be"),
     ({"concurrency": 2, "workers": 2}, "goes with neither"),
     ({"concurrency": 2, "ray": "local"}, "goes with neither")],
)  # fmt: skip
def test_conflicting_or_bad_pool_options_are_refused(kwargs, match):
    from icpi.experiments import RunnerError, pool_for

    with pytest.raises(RunnerError, match=match):
        pool_for(**kwargs)


# ------------------------------------------------------------- a resume on other numerics

#: a fingerprint of a machine that is not this one (as a record made elsewhere holds it)
ELSEWHERE = {"id": "0123456789ab", "cpu": "elsewhere", "numpy": "0.0", "env": {}}


def recorded_elsewhere(tmp_path, shift: float):
    """A partial run whose records say another machine made them, with every cost `shift`
    (m) away from what this machine computes."""
    folder = tmp_path / "elsewhere"
    with pytest.raises(KeyboardInterrupt):
        run(folder, SerialPool(), progress=StopAfter(40))
    path = folder / "results.jsonl"
    records = [json.loads(line) for line in path.read_text().splitlines()]
    for record in records:
        record["numerics"] = ELSEWHERE
        for name in ("cost", "best_cost"):
            if record[name] is not None:
                record[name] += shift
    path.write_text("".join(json.dumps(r) + "\n" for r in records))
    return folder, records


def pools():
    def ray():
        pytest.importorskip("ray")
        from icpi.experiments import RayPool

        return RayPool(cpus=2)

    return {
        "serial": SerialPool,
        "threads": lambda: ThreadPool(2),
        "processes": lambda: ProcessPool(2),
        "ray": ray,
    }


@pytest.mark.numerics
@pytest.mark.parametrize("name", list(pools()))
def test_every_pool_resumes_other_numerics_from_the_recorded_history(tmp_path, name):
    """Within the tolerance the resume goes on, from the history the file holds, and says so
    (a warning, and a replay note on each replayed episode's next record)."""
    shift = 0.4 * FakeTask.outcome_tolerance.atol
    folder, before = recorded_elsewhere(tmp_path, shift)
    pool = pools()[name]()
    with pytest.warns(NumericsWarning, match="2 sets of numerics.*elsewhere"):
        after = run(folder, pool)
    assert after[: len(before)] == before and len(after) == len(serial_like(tmp_path))
    # the file is one consistent trace: best_cost is the running minimum of its own costs
    episodes: dict = {}
    for record in after:
        episodes.setdefault(key(record)[:4], []).append(record)
    for records in episodes.values():
        costs = [r["cost"] for r in records if r["cost"] is not None]
        best = [r["best_cost"] for r in records if r["cost"] is not None]
        assert best == [min(costs[: i + 1]) for i in range(len(costs))]
    partial = {k for k, recs in episodes.items() if 0 < sum(r in before for r in recs) < len(recs)}
    notes = {key(r)[:4]: r["replay"] for r in after[len(before) :] if r["replay"] is not None}
    assert set(notes) == partial and partial
    for note in notes.values():
        assert note["recorded_numerics"] == [ELSEWHERE["id"]] and note["identical"] == 0
        assert note["max_difference"]["cost"] == pytest.approx(shift, rel=0.01)
    assert all(r["numerics"]["id"] != ELSEWHERE["id"] for r in after[len(before) :])
    # every pool continues the same way
    reference = tmp_path / "reference"
    recorded_elsewhere(reference, shift)
    with pytest.warns(NumericsWarning):
        expected = run(reference / "elsewhere", SerialPool())
    assert same(after) == same(expected)


def serial_like(tmp_path):
    return run(tmp_path / "whole", SerialPool())


@pytest.mark.numerics
@pytest.mark.parametrize("name", list(pools()))
def test_every_pool_refuses_other_numerics_beyond_the_tolerance(tmp_path, name):
    folder, before = recorded_elsewhere(tmp_path, 3 * FakeTask.outcome_tolerance.atol)
    pool = pools()[name]()
    with warnings.catch_warnings():
        # another worker may have started a new episode (on this machine's numerics) first
        warnings.simplefilter("ignore", NumericsWarning)
        with pytest.raises((ResumeError, RuntimeError)) as err:
            run(folder, pool)
    message = str(err.value)
    for needle in ("beyond the task's tolerance of 1e-12 m", "Likely cause: the numerics "
                   "changed (cpu: elsewhere ->", "Recorded on numerics 0123456789ab",
                   "Way forward", "start a new --out"):  # fmt: skip
        assert needle in message, (needle, message)
    # what was recorded stays as it was
    assert read_results(folder)[: len(before)] == [check_record("x", r) for r in before]
