"""Episodes in threads, worker processes and Ray tasks: the same records as a serial run,
resume, Ctrl-C, a worker killed mid-episode, an error inside a worker."""

from __future__ import annotations

import functools
import json
import multiprocessing
import traceback
import warnings

import pytest
from experiment_fakes import fake_plans

from icpi.experiments import (
    ProcessPool,
    SerialPool,
    ThreadPool,
    WorkerLostWarning,
    read_results,
    run_benchmark,
)
from icpi.experiments.pools import RemoteTraceback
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
