"""The qualitative figure: one episode re-executed from its records and drawn."""

from __future__ import annotations

import json

import numpy as np
import pytest
from experiment_fakes import CrashAtMethod, FakeLLMMethod, FakeTask, HalfwayMethod, register_task

from icpi.experiments import TaskPlan, run_benchmark
from icpi.report.qualitative import (
    FigureError,
    episode_records,
    qualitative_figure,
    replay_episode,
)
from icpi.report.summary import load_run
from icpi.tasks import Recording, Rollout

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture
def run_folder(tmp_path, monkeypatch):
    register_task(monkeypatch, "fake", FakeTask)
    methods = {"halfway": HalfwayMethod(), "crash": CrashAtMethod(at=3), "icpi": FakeLLMMethod()}
    plans = [TaskPlan(task=FakeTask(), methods=methods, models=("m",))]
    run_benchmark(plans, instances=[0, 1], iterations=6, out=tmp_path)
    return tmp_path


class Frames:
    """A frame source that records what it was asked to render."""

    def __init__(self) -> None:
        self.calls = []

    def __call__(self, instance, theta, n):
        self.calls.append((instance.seed, np.asarray(theta).tolist(), n))
        images = [np.full((24, 32, 3), 40 * i, dtype=np.uint8) for i in range(n)]
        return np.linspace(0.0, 1.0, n), images


def test_renders_the_first_and_the_best_rollout(run_folder):
    frames = Frames()
    path = qualitative_figure(run_folder, task="fake", instance=1, method="halfway",
                              frames=frames, n_frames=3)  # fmt: skip
    assert path == run_folder / "qualitative-fake-halfway-1.png"
    assert path.read_bytes()[:8] == PNG
    records = [r for r in load_run(run_folder).records
               if r["method"] == "halfway" and r["instance"] == 1]  # fmt: skip
    best = min(records, key=lambda r: (r["cost"], r["iteration"]))
    assert best["iteration"] > 0
    assert frames.calls == [(1, FakeTask.theta_0.tolist(), 3), (1, best["theta"], 3)]


def test_without_frames_only_the_states_are_drawn(run_folder, tmp_path):
    out = tmp_path / "figs" / "q.png"
    path = qualitative_figure(run_folder, task="fake", instance=0, method="icpi", out=out,
                              frames=None)  # fmt: skip
    assert path == out and out.read_bytes()[:8] == PNG


def test_failed_iterations_have_no_path_but_the_rest_is_drawn(run_folder):
    run = load_run(run_folder)
    records, _ = episode_records(run, "fake", 0, "crash")
    replayed = replay_episode(records, FakeTask(), "crash", None)
    assert [it.rollout is None for it in replayed.iterations] == [False] * 3 + [True]
    assert replayed.best.cost == min(r["cost"] for r in records if r["cost"] is not None)
    qualitative_figure(run_folder, task="fake", instance=0, method="crash", frames=Frames())


def test_a_rollout_that_no_longer_reproduces_its_record_is_refused(run_folder):
    path = run_folder / "results.jsonl"
    lines = [json.loads(line) for line in path.read_text().splitlines()]
    target = next(r for r in lines if r["method"] == "halfway" and r["iteration"] == 2)
    target["cost"] += 1e-12
    path.write_text("".join(json.dumps(r) + "\n" for r in lines))
    with pytest.raises(FigureError, match="iteration 2.*identical bits"):
        qualitative_figure(run_folder, task="fake", instance=0, method="halfway", frames=None)


@pytest.mark.parametrize(
    ("kwargs", "needles"),
    [
        ({"task": "slide", "instance": 0, "method": "icpi"}, ["no task 'slide'", "fake"]),
        ({"task": "fake", "instance": 0, "method": "knn-5"}, ["no method 'knn-5'", "halfway"]),
        ({"task": "fake", "instance": 7, "method": "icpi"}, ["instance 7", "0, 1"]),
        ({"task": "fake", "instance": 0, "method": "icpi", "model": "gpt"}, ["'gpt'", "m"]),
    ],
)
def test_an_episode_the_run_does_not_hold_is_refused_by_name(run_folder, kwargs, needles):
    with pytest.raises(FigureError) as caught:
        qualitative_figure(run_folder, frames=None, **kwargs)
    for needle in needles:
        assert needle in str(caught.value)


def test_a_real_system_is_drawn_as_recorded_and_never_executed(run_folder, tmp_path):
    class RealTask(FakeTask):
        deterministic = False

        def instance(self, goal, *, seed=0):
            instance = self.sample(seed)
            instance.rollout = None  # executing anything would fail
            return instance

    records, _ = episode_records(load_run(run_folder), "fake", 0, "halfway")
    # a simulated run keeps no states: a real system's figure cannot be drawn from them
    with pytest.raises(FigureError, match="iteration 0: .* holds no states"):
        replay_episode(records, RealTask(), "halfway", None)
    real = [dict(r, states=[[0.0, 0.0], np.add(r["goal"], r["error"]).tolist()], times=[0, 1])
            for r in records]  # fmt: skip
    replayed = replay_episode(real, RealTask(), "halfway", None)
    assert [it.cost for it in replayed.iterations] == [r["cost"] for r in records]
    np.testing.assert_array_equal(replayed.best.rollout.states, real[replayed.best.iteration][
        "states"])  # fmt: skip
    from icpi.report.qualitative import draw

    assert draw(replayed, tmp_path / "real.png", frames=None).read_bytes()[:8] == PNG


BOX = """
<mujoco>
  <worldbody>
    <light pos="0 0 3"/>
    <camera name="overview" pos="0 -3 1" xyaxes="1 0 0 0 0.3 1"/>
    <geom type="plane" size="2 2 0.1" rgba="0.3 0.3 0.3 1"/>
    <body name="box" pos="0 0 0.1">
      <joint name="x" type="slide" axis="1 0 0"/>
      <geom type="box" size="0.1 0.1 0.1" rgba="1 0 0 1"/>
    </body>
  </worldbody>
</mujoco>
"""


def test_frames_are_rendered_from_the_tasks_recording_at_evenly_spaced_times():
    import types

    import mujoco

    from icpi.report.qualitative import FRAME_SIZE, _task_frames

    model = mujoco.MjModel.from_xml_string(BOX)
    data = mujoco.MjData(model)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    states = []
    for x in np.linspace(-1.0, 1.0, 11):  # the box moves left to right at 10 Hz
        data.qpos[0] = x
        state = np.empty(mujoco.mj_stateSize(model, spec))
        mujoco.mj_getState(model, data, state, spec)
        states.append(state)
    times = np.linspace(0.0, 1.0, 11)
    path = np.column_stack([np.linspace(-1.0, 1.0, 11), np.zeros(11)])
    # the error is measured half-way (at 0.5 s), where the middle key frame falls anyway
    rollout = Rollout(theta=np.zeros(2), requested_theta=np.zeros(2), clipped=False, states=path,
                      times=times, goal=path[5], error=np.zeros(2), cost=0.0)  # fmt: skip
    recording = Recording(rollout=rollout, model=model, states=np.array(states), times=times,
                          camera="overview", rate=10.0)  # fmt: skip
    asked = []
    instance = types.SimpleNamespace(record=lambda theta: asked.append(theta) or recording)
    times, frames = _task_frames(instance, np.array([0.1, 0.2]), 3)
    assert asked and times.tolist() == [0.0, 0.5, 1.0]
    assert [f.shape for f in frames] == [(FRAME_SIZE[1], FRAME_SIZE[0], 3)] * 3
    # the red box is left in the first frame, centred in the second, right in the last
    columns = [np.nonzero((f[..., 0] > 150) & (f[..., 1] < 80))[1].mean() for f in frames]
    assert columns[0] < columns[1] < columns[2]


def test_a_task_that_cannot_record_is_refused_with_the_way_out():
    from icpi.report.qualitative import _task_frames

    instance = FakeTask().sample(0)  # `TaskInstance.record` refuses, naming the task
    with pytest.raises(FigureError, match="'fake' cannot record.*--frames 0"):
        _task_frames(instance, np.zeros(2), 3)


def test_key_frames_include_the_moment_the_error_is_measured():
    import types

    from icpi.report.qualitative import key_frame_times, outcome_time

    times = np.linspace(0.0, 4.0, 401)
    states = np.stack([np.cos(times), np.sin(times)], axis=1)  # a tip passing the goal at 1.3 s
    goal = np.array([np.cos(1.3), np.sin(1.3)]) + 0.01
    rollout = types.SimpleNamespace(times=times, states=states, goal=goal, error=states[130] - goal)
    assert outcome_time(rollout) == pytest.approx(1.3)
    assert key_frame_times(rollout, 4) == pytest.approx([0.0, 1.3, 2.667, 4.0], abs=1e-3)


# ------------------------------------------------------------ any state and policy dimension


def dimension_task(dim: int, policy_dim: int):
    """A task with a `dim`-D state and a `policy_dim`-D policy (its rollouts cannot record)."""
    from icpi.tasks import PolicySpace, Task, TaskInstance
    from icpi.tasks.base import check_seed

    class Instance(TaskInstance):
        def __init__(self, task, seed):
            self.task, self.seed = task, check_seed(seed)
            self.goal = np.linspace(0.2, 0.6, dim)
            self.tau = {"g": float(self.goal[0])}

        def rollout(self, theta):
            requested, executed, clipped = self.task.space.check(theta)
            times = np.linspace(0.0, 1.0, 6)
            end = np.resize(executed, dim)
            states = np.outer(times, end)
            error = states[-1] - self.goal
            return Rollout(executed, requested, clipped, states, times, self.goal.copy(), error,
                           float(np.linalg.norm(error)))  # fmt: skip

    class DimTask(Task):
        name = f"dim-{dim}"
        goal_conditioned = False
        space = PolicySpace(tuple(f"p{i}" for i in range(policy_dim)), ("m",) * policy_dim,
                            np.zeros(policy_dim), np.ones(policy_dim))  # fmt: skip
        theta_0 = np.full(policy_dim, 0.5)
        error_bound = 2.0
        state_dim = dim

        def sample(self, seed):
            return Instance(self, seed)

    return DimTask


@pytest.mark.parametrize(("dim", "policy_dim"), [(1, 2), (3, 1), (4, 5)])
def test_the_figure_draws_any_state_and_policy_dimension(tmp_path, monkeypatch, dim, policy_dim):
    from icpi.methods.base import Method, Proposal, best_so_far

    class Step(Method):  # a step against the error, whatever the two dimensions
        def propose(self, task, history, seed):
            best = best_so_far(history)
            return Proposal(theta=best.theta - 0.5 * np.resize(best.error, best.theta.size))

    cls = dimension_task(dim, policy_dim)
    register_task(monkeypatch, cls.name, cls)
    plans = [TaskPlan(task=cls(), methods={"halfway": Step()})]
    run_benchmark(plans, instances=[0], iterations=3, out=tmp_path)
    # the default frame source: the task cannot record, so no frames and a warning
    with pytest.warns(UserWarning, match=f"'{cls.name}' does not record its rollouts"):
        path = qualitative_figure(tmp_path, task=cls.name, instance=0, method="halfway")
    assert path.read_bytes()[:8] == PNG
    path = qualitative_figure(tmp_path, task=cls.name, instance=0, method="halfway",
                              frames=None, out=tmp_path / "no-frames.png")  # fmt: skip
    assert path.read_bytes()[:8] == PNG


def test_state_labels_name_every_coordinate():
    from icpi.report.qualitative import _state_labels

    cls = dimension_task(3, 1)
    assert _state_labels(cls(), 3) == ["s_t, first coordinate [m]", "s_t, second coordinate [m]",
                                       "s_t, third coordinate [m]"]  # fmt: skip
    cls.state_labels = ("x", "y", "z")
    assert _state_labels(cls(), 3) == ["x [m]", "y [m]", "z [m]"]


def test_titles_use_the_tables_labels_and_name_the_parameters_with_units(run_folder, monkeypatch):
    from matplotlib.figure import Figure

    saved = []
    monkeypatch.setattr(Figure, "savefig", lambda fig, fh, **kw: saved.append((fig, kw)))
    path = qualitative_figure(run_folder, task="fake", instance=1, method="icpi",
                              frames=Frames(), n_frames=2, fmt="svg")  # fmt: skip
    ((fig, options),) = saved
    assert path == run_folder / "qualitative-fake-icpi-1.svg" and options["format"] == "svg"
    titles = [ax.get_title(loc) for ax in fig.axes for loc in ("center", "left")]
    text = " ".join(t for t in titles if t)
    # "icpi" is registered here as "ICPI" (the method registry's label, as in the tables)
    assert "fake, instance 1: ICPI (m), 6 iterations" in text
    assert "first (theta_0): iteration 0" in text and "x 0.500 m, y 0.000 m" in text


def test_the_figure_is_written_in_the_format_asked(run_folder, tmp_path):
    for fmt, magic in (("pdf", b"%PDF"), ("svg", b"<?xml")):
        path = qualitative_figure(run_folder, task="fake", instance=0, method="halfway",
                                  frames=None, out=tmp_path / "q.png", fmt=fmt)  # fmt: skip
        assert path == tmp_path / f"q.{fmt}" and path.read_bytes().startswith(magic)
    from icpi.report.style import FormatError

    with pytest.raises(FormatError, match=r"q.tiff'?: a figure's file name ends in .png, .pdf"):
        qualitative_figure(run_folder, task="fake", instance=0, method="halfway", frames=None,
                           out=tmp_path / "q.tiff")  # fmt: skip
