"""Where episodes run: in this process, in threads, in worker processes or as Ray tasks.

Episodes are independent, so a benchmark may run several at once. Every pool runs the
same thing, :func:`episode_records` (replay an episode's records, then iterate to its end),
and streams each finished iteration back to the one process that writes ``results.jsonl``
(:func:`icpi.experiments.run.run_benchmark`), so the records do not depend on the pool
(apart from timing fields and the order of lines).

=========================  ==========================================================
pool                       runs episodes
=========================  ==========================================================
:class:`SerialPool`        one after the other in this process (the default)
:class:`ThreadPool` (N)    N at once in threads of this process, sharing its tasks,
                           datasets and models; for endpoint models, whose queries
                           wait on the network (``--concurrency N``). Rollouts are
                           serialised by a lock (a task's simulation state is shared)
:class:`ProcessPool` (N)   N at once in N worker processes (``--workers N``), each
                           building the plans once (tasks, datasets, the embedded
                           model on its first query)
:class:`RayPool`           as Ray tasks on an existing cluster or a local Ray instance
                           (``--ray [ADDRESS]``); each Ray worker process builds the
                           plans once and keeps them for later episodes
=========================  ==========================================================

Workers that die (a killed process, a crashed Ray worker) are reported with a
:class:`WorkerLostWarning` and their episode is given again, with the iterations already
received, to another worker, which replays them like a resume; an episode that loses its
worker :data:`MAX_LOSSES` times stops the run. An exception inside an episode (an endpoint
that is down, a bug) stops the run and is raised again in this process, with the worker's
traceback as its cause. Ctrl-C stops every worker at once; what was written stays written.

A parallel pool needs the plans in a form it can send to its workers: a picklable
callable that builds them (e.g. :class:`icpi.experiments.plans.PlanRequest`), or the plans
themselves when they pickle (built-in tasks and methods do; a language model pickles as its
spec and is built again in the worker).
"""

from __future__ import annotations

import contextlib
import itertools
import multiprocessing
import os
import pickle
import queue
import signal
import sys
import threading
import traceback
import uuid
import warnings
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

from icpi.experiments.episodes import RunningEpisode
from icpi.experiments.executions import ExecutionJournal
from icpi.experiments.plans import RunnerError, TaskPlan

#: how often one episode may lose its worker before the run stops
MAX_LOSSES = 3

#: a picklable zero-argument callable that builds the plans (in a worker)
PlanSource = Callable[[], Sequence[TaskPlan]]


class WorkerLostWarning(UserWarning):
    """A worker died while running an episode; the episode is run again from its records."""


class Job(ABC):
    """A unit of work a pool runs: `run` yields its records (picklable dicts or objects) as
    they are done, given what the pool's source built in the process it runs in (a
    benchmark's plans; a dataset build's task)."""

    @abstractmethod
    def run(
        self,
        context: Any,
        *,
        simulation_lock: Any = None,
        stop: threading.Event | None = None,
        journal: ExecutionJournal | None = None,
    ) -> Iterator[Any]:
        """The records of this job; `simulation_lock` is held around every rollout, `stop`
        ends the job between records (threads) and `journal` is the run's execution journal
        (a real system's, which runs in the serial pool only)."""

    def resumed(self, received: Sequence[Any]) -> Job:
        """The job to run again after its worker died, `received` records in (default: all
        of it again)."""
        return self

    @abstractmethod
    def describe(self) -> str:
        """What the job is, for messages."""


@dataclass(frozen=True)
class EpisodeJob(Job):
    """One episode to run: which, for how many iterations, and its records so far."""

    task: str
    method: str
    model: str | None
    seed: int
    iterations: int
    records: tuple[Mapping[str, Any], ...] = ()

    @property
    def key(self) -> tuple[str, str, str | None, int]:
        return (self.task, self.method, self.model, self.seed)

    def describe(self) -> str:
        model = f", model {self.model!r}" if self.model is not None else ""
        return f"task {self.task!r}, method {self.method!r}{model}, instance {self.seed}"

    def run(
        self,
        context: Any,
        *,
        simulation_lock: Any = None,
        stop: threading.Event | None = None,
        journal: ExecutionJournal | None = None,
    ) -> Iterator[dict[str, Any]]:
        return episode_records(context, self, simulation_lock=simulation_lock, stop=stop,
                               journal=journal)  # fmt: skip

    def resumed(self, received: Sequence[Any]) -> EpisodeJob:
        """The episode with the iterations received so far: replayed like a resume."""
        return replace(self, records=(*self.records, *received))


def episode_records(
    plans: Sequence[TaskPlan],
    job: EpisodeJob,
    *,
    simulation_lock: Any = None,
    stop: threading.Event | None = None,
    journal: ExecutionJournal | None = None,
) -> Iterator[dict[str, Any]]:
    """The records of `job`'s remaining iterations, each as soon as it is done.

    The episode is first rebuilt from `job.records` (see :meth:`RunningEpisode.replay`).
    `simulation_lock` (a lock) is held around every rollout; `stop` ends the episode
    between iterations; `journal` is the run's execution journal (a real system's).
    """
    plan = next((p for p in plans if p.task.name == job.task), None)
    method = plan.methods.get((job.method, job.model)) if plan is not None else None
    if method is None:
        raise RunnerError(f"the plans built for this worker hold no {job.describe()}")
    lock = simulation_lock if simulation_lock is not None else contextlib.nullcontext()
    with lock:
        episode = RunningEpisode(
            plan.task, job.method, method, job.seed, job.iterations, job.model,
            simulation_lock=simulation_lock, journal=journal,
        )  # fmt: skip
    episode.replay(job.records)
    while not episode.finished and not (stop is not None and stop.is_set()):
        yield episode.step()


# --------------------------------------------------------------------------------- events


@dataclass
class Record:
    job_id: int
    record: dict[str, Any]


@dataclass
class Done:
    job_id: int


@dataclass
class Lost:
    job_id: int
    reason: str


@dataclass
class Failed:
    job_id: int | None
    error: BaseException


Event = Record | Done | Lost | Failed


class RemoteTraceback(Exception):
    """The traceback of an exception raised in a worker (shown as its cause)."""

    def __init__(self, text: str) -> None:
        super().__init__(text)
        self.text = text

    def __str__(self) -> str:
        return "\n" + self.text


def _portable(exc: BaseException) -> tuple[BaseException, str]:
    """An exception that pickles (itself, or a RuntimeError naming it) and its traceback."""
    text = "".join(traceback.format_exception(exc))
    try:
        pickle.loads(pickle.dumps(exc))
    except Exception:  # an exception that does not survive pickling
        exc = RuntimeError(f"{type(exc).__name__}: {exc}")
    return exc, text


def _with_cause(exc: BaseException, text: str) -> BaseException:
    exc.__cause__ = RemoteTraceback(text)
    return exc


def _pickled_plans(plans: Sequence[TaskPlan]) -> Sequence[TaskPlan]:
    return plans


def plan_source(plans: Sequence[TaskPlan] | PlanSource) -> PlanSource:
    """A picklable builder of `plans` (the plans themselves when they are a list)."""
    if callable(plans):
        return plans
    import functools

    return functools.partial(_pickled_plans, list(plans))


# ------------------------------------------------------------------------------ pools


class Pool(ABC):
    """Runs episode jobs and reports their iterations as events (see the module docstring)."""

    #: episodes this pool runs at once
    slots: int = 1

    @abstractmethod
    def start(self, plans: Sequence[TaskPlan], source: PlanSource) -> None:
        """Get ready: `plans` are built in this process, `source` rebuilds them elsewhere."""

    @abstractmethod
    def submit(self, job_id: int, job: Job) -> None:
        """Start `job` (at most `slots` jobs are running at once)."""

    @abstractmethod
    def events(self, timeout: float) -> Iterator[Event]:
        """What happened since the last call, waiting up to `timeout` seconds for
        something."""

    @abstractmethod
    def stop(self) -> None:
        """Stop every worker now (Ctrl-C, an error); idempotent."""

    def close(self) -> None:
        """Release the workers after the last job is done."""
        self.stop()

    def describe(self) -> str:
        return type(self).__name__


class SerialPool(Pool):
    """Episodes one after the other in this process; exceptions propagate as they are. The
    only pool of a real system: `journal` is its run's execution journal, set by
    `run_benchmark`."""

    slots = 1

    def __init__(self) -> None:
        self._plans: Sequence[TaskPlan] = ()
        self._jobs: list[tuple[int, Job]] = []
        self.journal: ExecutionJournal | None = None

    def start(self, plans: Sequence[TaskPlan], source: PlanSource) -> None:
        self._plans = plans

    def submit(self, job_id: int, job: Job) -> None:
        self._jobs.append((job_id, job))

    def events(self, timeout: float) -> Iterator[Event]:
        while self._jobs:
            job_id, job = self._jobs.pop(0)
            for record in job.run(self._plans, journal=self.journal):
                yield Record(job_id, record)
            yield Done(job_id)

    def stop(self) -> None:
        self._jobs.clear()

    def describe(self) -> str:
        return "serial"


class ThreadPool(Pool):
    """Up to `threads` episodes at once in threads of this process (``--concurrency``).

    The threads share the plans built in this process; every rollout holds one lock, since
    instances of a task may share a simulation (and simulations are CPU-bound anyway), so
    the gain is in overlapping model queries.
    """

    def __init__(self, threads: int) -> None:
        if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
            raise RunnerError(f"concurrency must be an integer >= 1, got {threads!r}")
        self.slots = threads
        self._events: queue.Queue[Event] = queue.Queue()
        self._jobs: queue.Queue[tuple[int, Job] | None] = queue.Queue()
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._threads: list[threading.Thread] = []
        self._plans: Sequence[TaskPlan] = ()

    def start(self, plans: Sequence[TaskPlan], source: PlanSource) -> None:
        self._plans = plans
        for i in range(self.slots):
            thread = threading.Thread(target=self._work, name=f"icpi-episode-{i}", daemon=True)
            thread.start()
            self._threads.append(thread)

    def _work(self) -> None:
        while not self._stop.is_set():
            item = self._jobs.get()
            if item is None:
                return
            job_id, job = item
            try:
                for record in job.run(self._plans, simulation_lock=self._lock, stop=self._stop):
                    self._events.put(Record(job_id, record))
                self._events.put(Done(job_id))
            except BaseException as exc:  # reported to the main thread, which re-raises it
                self._events.put(Failed(job_id, exc))

    def submit(self, job_id: int, job: Job) -> None:
        self._jobs.put((job_id, job))

    def events(self, timeout: float) -> Iterator[Event]:
        try:
            yield self._events.get(timeout=timeout)
        except queue.Empty:
            return
        while True:
            try:
                yield self._events.get_nowait()
            except queue.Empty:
                return

    def stop(self) -> None:
        # the threads finish the iteration they are in (they are daemons: they never hold
        # up the exit of the process); their records are no longer written
        self._stop.set()
        for _ in self._threads:
            self._jobs.put(None)

    def close(self) -> None:
        self.stop()
        for thread in self._threads:
            thread.join()

    def describe(self) -> str:
        return f"{self.slots} threads"


# ------------------------------------------------------------------------ worker processes


def _process_main(conn: Any, source: PlanSource) -> None:
    """A worker process: build the plans once, then run the jobs sent on `conn`."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    _quiet_plugins()
    try:
        plans = source()
    except BaseException as exc:
        conn.send(("failed", None, *_portable(exc)))
        return
    conn.send(("ready",))
    while True:
        try:
            item = conn.recv()
        except EOFError:
            return
        if item is None:
            return
        job_id, job = item
        try:
            for record in job.run(plans):
                conn.send(("record", job_id, record))
            conn.send(("done", job_id))
        except BaseException as exc:
            conn.send(("failed", job_id, *_portable(exc)))


def _quiet_plugins() -> None:
    """In a worker: a plugin that fails to load was reported once, by the main process."""
    from icpi.tasks.registry import PluginWarning

    warnings.filterwarnings("ignore", category=PluginWarning)


@dataclass
class _Worker:
    process: Any
    conn: Any
    job_id: int | None = None
    #: True once it has built its plans
    ready: bool = False


class ProcessPool(Pool):
    """Up to `processes` episodes at once, one per worker process (``--workers N``).

    Workers are started with the ``spawn`` method (a fresh interpreter: nothing of this
    process's threads or loaded models is copied) and build the plans from the plan source
    once. Each worker has its own pipe, so a worker killed in the middle of sending loses
    only its own unfinished message.
    """

    def __init__(self, processes: int) -> None:
        if isinstance(processes, bool) or not isinstance(processes, int) or processes < 1:
            raise RunnerError(f"workers must be an integer >= 1, got {processes!r}")
        self.slots = processes
        self._context = multiprocessing.get_context("spawn")
        self._source: PlanSource | None = None
        self._workers: list[_Worker] = []
        self._waiting: list[tuple[int, Job]] = []
        self._pending: list[Event] = []

    def start(self, plans: Sequence[TaskPlan], source: PlanSource) -> None:
        self._source = source
        for _ in range(self.slots):
            self._workers.append(self._spawn())

    def _spawn(self) -> _Worker:
        parent, child = self._context.Pipe(duplex=True)
        process = self._context.Process(
            target=_process_main, args=(child, self._source), name="icpi-worker", daemon=True
        )
        process.start()
        child.close()
        return _Worker(process=process, conn=parent)

    def submit(self, job_id: int, job: Job) -> None:
        self._waiting.append((job_id, job))
        self._assign()

    def _assign(self) -> None:
        for worker in self._workers:
            if not self._waiting:
                return
            if worker.job_id is None and worker.ready:
                job_id, job = self._waiting.pop(0)
                worker.job_id = job_id
                try:
                    worker.conn.send((job_id, job))
                except OSError:  # died before it got the job: seen as lost by events()
                    pass

    def events(self, timeout: float) -> Iterator[Event]:
        from multiprocessing.connection import wait

        self._assign()
        waitables = [w.conn for w in self._workers] + [w.process.sentinel for w in self._workers]
        ready = set(wait(waitables, timeout=timeout))
        for worker in list(self._workers):
            if worker.conn in ready:
                yield from self._receive(worker)
        for worker in list(self._workers):
            if worker.process.sentinel in ready or not worker.process.is_alive():
                if worker in self._workers:
                    yield from self._bury(worker)
        self._assign()

    def _receive(self, worker: _Worker) -> Iterator[Event]:
        while True:
            try:
                if not worker.conn.poll():
                    return
                message = worker.conn.recv()
            except (EOFError, OSError, pickle.UnpicklingError):
                yield from self._bury(worker)
                return
            kind = message[0]
            if kind == "ready":
                worker.ready = True
            elif kind == "record":
                yield Record(message[1], message[2])
            elif kind == "done":
                worker.job_id = None
                yield Done(message[1])
            elif kind == "failed":
                worker.job_id = None
                yield Failed(message[1], _with_cause(message[2], message[3]))

    def _bury(self, worker: _Worker) -> Iterator[Event]:
        """A worker that exited: drain what it sent, report its job lost, start another."""
        if worker not in self._workers:
            return
        with contextlib.suppress(EOFError, OSError, pickle.UnpicklingError):
            while worker.conn.poll():
                message = worker.conn.recv()
                if message[0] == "record":
                    yield Record(message[1], message[2])
                elif message[0] == "done":
                    worker.job_id = None
                    yield Done(message[1])
                elif message[0] == "failed":
                    worker.job_id = None
                    yield Failed(message[1], _with_cause(message[2], message[3]))
        worker.process.join(timeout=5)
        code = worker.process.exitcode
        self._workers.remove(worker)
        worker.conn.close()
        how = (
            f"killed by signal {signal.Signals(-code).name}"
            if code is not None and code < 0
            else f"exit code {code}"
        )
        if not worker.ready:
            # it died before it could build the plans: another one would too
            yield Failed(None, RunnerError(
                f"a worker process died while starting ({how}); run without --workers to see "
                "why"
            ))  # fmt: skip
            return
        if worker.job_id is not None:
            yield Lost(worker.job_id, f"worker process {worker.process.pid} died ({how})")
        self._workers.append(self._spawn())

    def stop(self) -> None:
        for worker in self._workers:
            if worker.process.is_alive():
                worker.process.terminate()
        for worker in self._workers:
            worker.process.join(timeout=10)
            if worker.process.is_alive():  # pragma: no cover - a worker ignoring SIGTERM
                worker.process.kill()
                worker.process.join()
            worker.conn.close()
        self._workers = []

    def close(self) -> None:
        for worker in self._workers:
            with contextlib.suppress(OSError):
                worker.conn.send(None)
        for worker in self._workers:
            worker.process.join(timeout=30)
        self.stop()

    def describe(self) -> str:
        return f"{self.slots} worker processes"


# ------------------------------------------------------------------------------------ Ray

#: plans built in a Ray worker process, by the token of the run that sent them
_RAY_PLANS: dict[str, Sequence[TaskPlan]] = {}


def _ray_episode(token: str, source: PlanSource, job: Job) -> Iterator[tuple]:
    """The body of the Ray task: records of one episode, or the error that stopped it."""
    _quiet_plugins()
    try:
        if token not in _RAY_PLANS:
            _RAY_PLANS.clear()  # one run's plans at a time per worker process
            _RAY_PLANS[token] = source()
        for record in job.run(_RAY_PLANS[token]):
            yield ("record", record)
    except Exception as exc:
        yield ("failed", *_portable(exc))


class RayPool(Pool):
    """Episodes as Ray tasks (``--ray [ADDRESS]``).

    `address` None starts a local Ray instance with `cpus` CPUs (default: this machine's) and
    stops it at the end; an address (``ray://HOST:10001``, ``HOST:6379`` or ``auto``) joins
    an existing cluster. `slots` episodes are in flight at once (default: the cluster's CPUs).
    Each task streams its records back (a Ray streaming generator); a worker that dies
    (``WorkerCrashedError``, a lost node) is reported and its episode run again.
    A local instance's workers get this process's ``sys.path`` (so user modules and
    registrations found here are found there); on a cluster, icpi and any user code must be
    installed on the nodes (or shipped with a Ray runtime environment).
    """

    def __init__(
        self, address: str | None = None, *, slots: int | None = None, cpus: int | None = None
    ) -> None:
        for name, value in (("slots", slots), ("cpus", cpus)):
            if value is not None and (isinstance(value, bool) or not isinstance(value, int)
                                      or value < 1):  # fmt: skip
                raise RunnerError(f"Ray {name} must be an integer >= 1, got {value!r}")
        self.address = address
        self.cpus = cpus
        self._slots = slots
        self.slots = slots or 1
        self._ray: Any = None
        self._started_here = False
        self._running: dict[Any, int] = {}
        self._remote: Any = None
        self._token = uuid.uuid4().hex
        self._source_ref: Any = None

    def start(self, plans: Sequence[TaskPlan], source: PlanSource) -> None:
        try:
            import ray
        except ImportError:
            raise RunnerError(
                "--ray needs Ray, an optional dependency: pip install 'icpi[ray]'"
            ) from None
        self._ray = ray
        if not ray.is_initialized():
            import logging

            kwargs: dict[str, Any] = {
                "include_dashboard": False,
                "log_to_driver": False,
                "logging_level": logging.WARNING,
            }
            if self.address is None:
                paths = os.pathsep.join(p for p in sys.path if p)
                kwargs |= {
                    "num_cpus": self.cpus or os.cpu_count() or 1,
                    "runtime_env": {"env_vars": {"PYTHONPATH": paths}},
                }
            else:
                kwargs["address"] = self.address
            try:
                ray.init(**kwargs)
            except (ConnectionError, ValueError, RuntimeError) as exc:
                where = self.address or "a local instance"
                raise RunnerError(f"could not start Ray on {where}: {exc}") from None
            self._started_here = True
        if self._slots is None:
            self.slots = max(1, int(ray.cluster_resources().get("CPU", 1)))
        self._remote = ray.remote(num_returns="streaming", max_retries=0)(_ray_episode)
        self._source_ref = ray.put(source)

    def submit(self, job_id: int, job: Job) -> None:
        generator = self._remote.remote(self._token, self._source_ref, job)
        self._running[generator] = job_id

    def events(self, timeout: float) -> Iterator[Event]:
        ray = self._ray
        if not self._running:
            return
        ready, _ = ray.wait(list(self._running), num_returns=1, timeout=timeout)
        for generator in ready:
            job_id = self._running[generator]
            while True:
                try:
                    ref = next(generator)
                except StopIteration:
                    del self._running[generator]
                    yield Done(job_id)
                    break
                try:
                    item = ray.get(ref)
                except (ray.exceptions.WorkerCrashedError, ray.exceptions.NodeDiedError,
                        ray.exceptions.ObjectLostError, ray.exceptions.OwnerDiedError,
                        ray.exceptions.LocalRayletDiedError) as exc:  # fmt: skip
                    del self._running[generator]
                    yield Lost(job_id, f"Ray worker died ({type(exc).__name__})")
                    break
                except ray.exceptions.RayTaskError as exc:
                    del self._running[generator]
                    yield Failed(job_id, RuntimeError(f"Ray task failed: {exc}"))
                    break
                if item[0] == "record":
                    yield Record(job_id, item[1])
                else:
                    del self._running[generator]
                    yield Failed(job_id, _with_cause(item[1], item[2]))
                    break
                # take what else is ready now without waiting
                more, _ = ray.wait([generator], num_returns=1, timeout=0)
                if not more:
                    break

    def stop(self) -> None:
        ray = self._ray
        if ray is None:
            return
        for generator in list(self._running):
            with contextlib.suppress(Exception):
                ray.cancel(generator, force=True)
        self._running.clear()
        if self._started_here and ray.is_initialized():
            ray.shutdown()
        self._ray = None

    def describe(self) -> str:
        where = self.address or f"a local Ray instance ({self.cpus or os.cpu_count()} CPUs)"
        return f"Ray tasks on {where}, {self.slots} at once"


def warn_lost(job: Job, reason: str, losses: int) -> None:
    again = (
        f"the episode runs again from its {len(job.records)} recorded iterations"
        if isinstance(job, EpisodeJob)
        else "it runs again"
    )
    warnings.warn(
        f"{reason} while running {job.describe()}; {again} (loss {losses} of at most {MAX_LOSSES})",
        WorkerLostWarning,
        stacklevel=3,
    )


#: seconds a pool waits for news before the driver checks on its workers again
POLL_S = 0.5


@dataclass
class Pending:
    """A job to run, the records received for it and how often it lost its worker."""

    job: Job
    received: list[Any] = field(default_factory=list)
    losses: int = 0

    def resumable(self) -> Job:
        return self.job.resumed(self.received)


def drive(
    pool: Pool,
    context: Any,
    source: PlanSource,
    pending: list[Pending],
    on_record: Callable[[Pending, Any], Any],
) -> None:
    """Run every pending job on `pool` until all are done, keeping its slots busy.

    `context` is what the jobs run on in this process (the plans; a task), `source` builds it
    in a worker. `on_record(pending, record)` is called in this process for every record, in
    the order each job produced them; what it returns is kept as received (a lost job runs
    again from `Pending.resumable`). A job that loses its worker `MAX_LOSSES` times stops
    the run; an exception in a job is raised here, with the worker's traceback as its cause;
    anything raised stops every worker.
    """
    ids = itertools.count()
    running: dict[int, Pending] = {}
    pool.start(context, source)
    try:
        while pending or running:
            while pending and len(running) < pool.slots:
                job_id = next(ids)
                running[job_id] = pending.pop(0)
                pool.submit(job_id, running[job_id].resumable())
            for event in pool.events(POLL_S):
                if isinstance(event, Record):
                    item = running[event.job_id]
                    item.received.append(on_record(item, event.record))
                elif isinstance(event, Done):
                    running.pop(event.job_id)
                elif isinstance(event, Lost):
                    lost = running.pop(event.job_id)
                    lost.losses += 1
                    if lost.losses >= MAX_LOSSES:
                        raise RunnerError(
                            f"{lost.job.describe()} lost its worker {lost.losses} times (last: "
                            f"{event.reason}); stopping the run; what was done is kept"
                        )
                    warn_lost(lost.resumable(), event.reason, lost.losses)
                    pending.insert(0, lost)
                elif isinstance(event, Failed):
                    raise event.error
    except BaseException:
        pool.stop()
        raise
    pool.close()


def pool_for(*, workers: int = 1, concurrency: int = 1, ray: str | None = None) -> Pool:
    """The pool of the command line's ``--workers N``, ``--concurrency N`` and
    ``--ray ADDRESS`` (``local``: a local instance; with ``--workers N``: N CPUs and N
    episodes at once). ``--concurrency`` (threads in this process) goes with neither."""
    for name, value in (("--workers", workers), ("--concurrency", concurrency)):
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise RunnerError(f"{name} must be an integer >= 1, got {value!r}")
    if concurrency > 1 and (workers > 1 or ray is not None):
        raise RunnerError(
            "--concurrency N (threads of this process, for endpoint models) goes with neither "
            "--workers nor --ray; choose one way to run episodes at once"
        )
    if ray is not None:
        address = None if ray.strip() in ("", "local") else ray.strip()
        if address is None:
            return RayPool(slots=workers if workers > 1 else None,
                               cpus=workers if workers > 1 else None)  # fmt: skip
        return RayPool(address, slots=workers if workers > 1 else None)
    if workers > 1:
        return ProcessPool(workers)
    if concurrency > 1:
        return ThreadPool(concurrency)
    return SerialPool()
