"""Behaviour of the slide tasks: interface, bad input, physics against analytic results."""

from __future__ import annotations

import numpy as np
import pytest

import icpi.tasks
from icpi.tasks import SimulationError, TaskError
from icpi.tasks.slide import (
    GC_FRICTION,
    GC_GOAL_HIGH,
    GC_GOAL_LOW,
    PUCK_START,
    SLIDE_FRICTION,
    SLIDE_GOAL,
    SLIDE_RADIUS,
    SimOptions,
    SlideGoalTask,
    SlideSim,
    SlideTask,
)

G = 9.81  # m/s^2, the model's gravity


@pytest.fixture(scope="module")
def slide() -> SlideTask:
    return icpi.tasks.make("slide")


@pytest.fixture(scope="module")
def slide_gc() -> SlideGoalTask:
    return icpi.tasks.make("slide-gc")


def test_registry_and_interface(slide: SlideTask, slide_gc: SlideGoalTask) -> None:
    assert isinstance(slide, SlideTask) and isinstance(slide_gc, SlideGoalTask)
    assert not slide.goal_conditioned and slide_gc.goal_conditioned
    for task in (slide, slide_gc):
        assert task.param_names == ("angle", "distance", "duration")
        assert task.param_units == ("rad", "m", "s")
        np.testing.assert_allclose(task.theta_min, [-0.464, 0.112, 0.5])
        np.testing.assert_allclose(task.theta_max, [0.464, 0.35, 5.0])
        np.testing.assert_allclose(task.theta_0, (task.theta_min + task.theta_max) / 2)
        assert task.state_dim == 2 and task.version


def test_sample_is_deterministic_and_in_documented_ranges(
    slide: SlideTask, slide_gc: SlideGoalTask
) -> None:
    taus = [slide.sample(seed).tau for seed in range(50)]
    assert slide.sample(7).tau == taus[7]
    radii = np.array([t["radius"] for t in taus])
    mus = np.array([t["friction"] for t in taus])
    assert np.all((radii >= SLIDE_RADIUS[0]) & (radii <= SLIDE_RADIUS[1]))
    assert np.all((mus >= SLIDE_FRICTION[0]) & (mus <= SLIDE_FRICTION[1]))
    assert len(set(radii.round(12))) == 50  # seeds differ
    goals = np.array([slide_gc.sample(seed).goal for seed in range(50)])
    assert np.all((goals >= GC_GOAL_LOW) & (goals <= GC_GOAL_HIGH))
    np.testing.assert_array_equal(slide_gc.sample(3).goal, goals[3])
    np.testing.assert_array_equal(slide.sample(3).goal, SLIDE_GOAL)
    for bad in (-1, 1.5, "3", True):
        with pytest.raises(TaskError, match="seed"):
            slide.sample(bad)


def test_rollout_result_is_complete(slide: SlideTask) -> None:
    inst = slide.sample(0)
    r = inst.rollout(slide.theta_0)
    assert r.states.ndim == 2 and r.states.shape[1] == 2
    assert r.times.shape == (r.states.shape[0],)
    assert np.all(np.diff(r.times) > 0) and r.times[0] == 0.0
    # 100 Hz samples
    np.testing.assert_allclose(np.diff(r.times)[:-1], 0.01, atol=1e-9)
    np.testing.assert_allclose(r.states[0], PUCK_START)
    np.testing.assert_allclose(r.error, r.states[-1] - SLIDE_GOAL)
    assert r.cost == pytest.approx(float(np.linalg.norm(r.error)))
    assert not r.clipped
    np.testing.assert_array_equal(r.theta, slide.theta_0)
    info = r.info
    assert info["tau"] == inst.tau
    assert info["sim_steps"] > 1000
    assert info["path_error_m"] < 1e-3
    assert info["tool_line_error_m"] < 1e-3
    assert info["tracking_error_rad"] < 0.01
    assert info["puck_moved"]


@pytest.mark.parametrize("angle", [-0.464, 0.0, 0.464])
def test_arm_tracks_the_fastest_push_within_a_millimetre(
    slide: SlideTask, slide_gc: SlideGoalTask, angle: float
) -> None:
    """The arm (IK + spline + servos) keeps the tool on the paper's line while it pushes."""
    for task in (slide, slide_gc):
        info = task.sample(2).rollout([angle, 0.35, 0.5]).info
        assert info["path_error_m"] < 1e-5  # the planned spline
        assert info["tool_line_error_m"] < 1e-3  # the executed motion, until theta_t
        assert info["tool_stop_error_m"] < 3e-3  # while decelerating, puck already gone
        assert info["tracking_error_rad"] < 0.01


def test_out_of_bounds_theta_is_clipped_and_recorded(slide: SlideTask) -> None:
    inst = slide.sample(1)
    r = inst.rollout([1.0, 0.3, 0.1])
    assert r.clipped
    np.testing.assert_array_equal(r.requested_theta, [1.0, 0.3, 0.1])
    np.testing.assert_allclose(r.theta, [0.464, 0.3, 0.5])
    # the clipped rollout is the rollout of the clipped theta
    np.testing.assert_array_equal(inst.rollout(r.theta).states, r.states)


@pytest.mark.parametrize(
    "theta", [[np.nan, 0.2, 1.0], [0.0, np.inf, 1.0], [0.1, 0.2], [0, 0.2, 1, 2], "fast"]
)
def test_bad_theta_raises_task_error(slide: SlideTask, theta: object) -> None:
    with pytest.raises(TaskError, match="theta"):
        slide.sample(0).rollout(theta)


def test_rollout_is_bitwise_deterministic(slide: SlideTask, slide_gc: SlideGoalTask) -> None:
    theta = [0.05, 0.3, 0.7]
    for task_name in ("slide", "slide-gc"):
        task = slide if task_name == "slide" else slide_gc
        a = task.sample(5).rollout(theta)
        b = task.sample(5).rollout(theta)
        c = icpi.tasks.make(task_name).sample(5).rollout(theta)  # freshly built and compiled
        for other in (b, c):
            np.testing.assert_array_equal(a.states, other.states)
            np.testing.assert_array_equal(a.times, other.times)
            assert a.cost == other.cost


def test_slide_gc_puck_leaves_along_the_approach_angle(slide_gc: SlideGoalTask) -> None:
    inst = slide_gc.sample(0)
    for angle in (-0.4, 0.0, 0.25):
        final = inst.rollout([angle, 0.3, 0.6]).states[-1]
        moved = final - PUCK_START
        assert np.linalg.norm(moved) > 0.3
        assert np.arctan2(moved[1], moved[0]) == pytest.approx(angle, abs=2e-3)


@pytest.mark.parametrize(("friction", "speed"), [(0.007, 0.4), (0.012, 0.5), (0.02, 0.7)])
def test_free_slide_matches_coulomb_friction(friction: float, speed: float) -> None:
    """A puck launched at v with no tool contact stops after v^2 / (2 mu g) (within 1 %)."""
    scene = SlideSim(0.035, friction)
    final, rest_time = scene.free_slide((speed, 0.0))
    travelled = final[0] - PUCK_START[0]
    assert travelled == pytest.approx(speed**2 / (2 * friction * G), rel=0.01)
    assert final[1] == pytest.approx(0.0, abs=1e-9)
    assert rest_time == pytest.approx(speed / (friction * G), rel=0.02)


def test_halving_the_timestep_moves_outcomes_less_than_half_a_percent() -> None:
    """Final puck displacement at 1 ms vs 0.5 ms. Measured (slide-2, mu 0.012): <= 0.11 % for
    pushes through the puck's centre (the fastest: 0.05 %), 0.74 % and 1.11 % for `slide`'s
    off-centre hits (0.1 and 0.4 rad: the tool only clips the puck), which are bounded
    separately so that the test still catches a regression."""
    centred = [[0.0, 0.35, 0.5], [0.0, 0.3, 0.9], [-0.3, 0.2, 2.0], [0.0, 0.231, 2.75]]
    off_centre = [[0.1, 0.3, 0.8], [0.4, 0.35, 0.6]]
    for make, glancing in (
        (lambda o: SlideTask(o).instance(0.035, GC_FRICTION), 0.015),
        (lambda o: SlideGoalTask(o).instance([0.6, 0.1]), 0.005),  # every push is centred
    ):
        coarse, fine = make(SimOptions(timestep=0.001)), make(SimOptions(timestep=0.0005))
        for theta, bound in [(t, 0.005) for t in centred] + [(t, glancing) for t in off_centre]:
            a = coarse.rollout(theta).states[-1] - PUCK_START
            b = fine.rollout(theta).states[-1] - PUCK_START
            assert np.linalg.norm(a - b) < bound * np.linalg.norm(b), (theta, a, b)


def test_forced_unstable_simulation_raises(tmp_path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)  # MuJoCo writes MUJOCO_LOG.TXT into the working directory
    task = SlideTask(SimOptions(timestep=0.001, integrator="Euler", gain_scale=100.0))
    with pytest.raises(SimulationError, match="mjWARN_BADQACC"):
        task.instance(0.035, 0.012).rollout([0.0, 0.3, 0.6])


def test_a_puck_that_never_stops_is_a_failure(tmp_path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    # a frictionless table: the puck slides forever, which is refused rather than truncated
    task = SlideTask()
    with pytest.raises(SimulationError, match="still moving"):
        task.instance(0.035, 0.0).rollout([0.0, 0.35, 0.5])


def test_bad_explicit_instances_are_refused(slide: SlideTask, slide_gc: SlideGoalTask) -> None:
    with pytest.raises(TaskError, match="radius"):
        slide.instance(-0.01, 0.03)
    with pytest.raises(TaskError, match="friction"):
        slide.instance(0.03, float("nan"))
    with pytest.raises(TaskError, match="goal"):
        slide_gc.instance([0.5, np.inf])


def test_cached_plans_change_nothing(slide_gc: SlideGoalTask) -> None:
    """Plans (IK + spline) are cached by (start, angle, distance): a rollout that reuses one
    is bit for bit the rollout that computed it."""
    SlideSim._plans.clear()
    SlideSim._starts.clear()
    inst = slide_gc.sample(6)
    fresh = inst.rollout([0.1, 0.25, 0.9])
    assert len(SlideSim._plans) == 1
    reused = inst.rollout([0.1, 0.25, 0.9])
    other_duration = inst.rollout([0.1, 0.25, 1.4])
    assert len(SlideSim._plans) == 1  # the duration is not part of a plan
    np.testing.assert_array_equal(fresh.states, reused.states)
    assert fresh.info["path_error_m"] == other_duration.info["path_error_m"]
    SlideSim._plans.clear()
    SlideSim._starts.clear()
    np.testing.assert_array_equal(inst.rollout([0.1, 0.25, 1.4]).states, other_duration.states)
