"""roll-gc: the ball's physics against billiards theory, the camera and tracker against the
pinhole model, and the task's behaviour (direction, speed, clipping, goals, determinism)."""

from __future__ import annotations

import re
from pathlib import Path

import mujoco
import numpy as np
import pytest

import icpi.tasks
from icpi.tasks import TaskError, roll
from icpi.tasks.real.tracker import TrackingError

MU, MU_R, G, R = roll.SLIDING_FRICTION, roll.ROLLING_RESISTANCE, roll.GRAVITY, roll.BALL_RADIUS


@pytest.fixture(scope="module")
def task() -> roll.RollGoalTask:
    return icpi.tasks.make("roll-gc")


@pytest.fixture(scope="module")
def scene(task: roll.RollGoalTask) -> roll.RollSim:
    return task.simulation()


def spin_world(scene: roll.RollSim, full: np.ndarray) -> np.ndarray:
    """The ball's angular velocity in the world frame (free joints give it in the body's)."""
    w_cols = scene.index.qvel("ball")[3:6]
    q_cols = scene.index.qpos("ball")[3:7]
    out = np.zeros((len(full), 3))
    for i, row in enumerate(full):
        mujoco.mju_rotVecQuat(out[i], row[w_cols], row[q_cols])
    return out


@pytest.mark.parametrize("v0", [0.35, 0.7])
def test_free_roll_slides_then_rolls_then_stops_as_billiards_theory_says(
    scene: roll.RollSim, v0: float
) -> None:
    full = scene.free_roll((v0, 0.0))
    t = full[:, 0] - full[0, 0]
    x = scene._ball(full)[:, 0] - roll.BALL_START[0]
    v = full[:, scene.ball_velocity[0]]
    slip = v - spin_world(scene, full)[:, 1] * R  # contact-point speed
    # sliding phase: rolling without slipping after 12 v0^2 / (49 mu g), at t_s = 2 v0 / (7 mu g)
    t_s = 2 * v0 / (7 * MU * G)
    x_s = 12 * v0**2 / (49 * MU * G)
    at_ts = int(np.searchsorted(t, t_s))
    assert x[at_ts] == pytest.approx(x_s, rel=0.03)
    assert abs(slip[at_ts]) < 0.06 * v0  # MuJoCo's soft friction leaves a short tail
    assert np.all(np.abs(slip[t > 1.5 * t_s]) < 0.01 * v0)
    # rolling phase: at 5/7 v0 from t_s, decelerating at mu_r g
    rolling = (t > t_s + 0.1) & (v > 0.05 * v0)
    slope, intercept = np.polyfit(t[rolling], v[rolling], 1)
    assert -slope == pytest.approx(MU_R * G, rel=0.005)
    assert slope * t_s + intercept == pytest.approx(5 / 7 * v0, rel=0.005)
    # it stops where the two phases put it, on its line
    rest = x_s + (5 / 7 * v0) ** 2 / (2 * MU_R * G)
    assert x[-1] == pytest.approx(rest, rel=0.01)
    assert np.max(np.abs(scene._ball(full)[:, 1])) < 1e-6
    assert abs(v[-1]) < roll.REST_SPEED


def test_mujoco_friction_coefficients_realise_the_billiards_constants(
    scene: roll.RollSim,
) -> None:
    pair = scene.model.pair("ball_cloth")
    assert pair.friction[0] == MU
    # rolling torque mu_roll N decelerates a rolling solid sphere at (5/7) mu_roll g / R
    assert 5 / 7 * pair.friction[3] * G / R == pytest.approx(MU_R * G)
    # torsional torque mu_t N slows the vertical spin at mu_t m g / ((2/5) m R^2)
    assert pair.friction[2] * G / (0.4 * R**2) == pytest.approx(roll.SPIN_DECELERATION)
    # the scene file (for MuJoCo's viewer) carries the same values, to 4 digits
    xml = (Path(roll.__file__).parent / roll.SCENE).read_text()
    written = re.search(r'name="ball_cloth".*?friction="([^"]+)"', xml, re.S).group(1)
    np.testing.assert_allclose([float(v) for v in written.split()], pair.friction, rtol=1e-3)
    assert scene.model.geom("ball").size[0] == R
    assert scene.model.body("ball").mass[0] == pytest.approx(roll.BALL_MASS)


def test_tracked_pixel_agrees_with_the_pinhole_projection(scene: roll.RollSim) -> None:
    """Over a sweep of ball positions over the playing surface in front of the tool (< 0.5 px;
    behind it the arm hides the ball from the camera, as it would on a real table)."""
    low, high = scene.playing_surface()
    spline, _ = scene.plan(scene.tool_start(0.0), 0.0, 0.112)
    hold = np.concatenate([spline(0.0), np.zeros(7)])
    state = scene._initial_state(spline(0.0), hold, (0.0, 0.0))
    x_col, y_col = scene.ball_xyz[:2]
    errors = []
    for x in np.linspace(roll.BALL_START[0], high[0] - 0.01, 9):
        for y in np.linspace(low[1] + 0.01, high[1] - 0.01, 5):
            state[x_col], state[y_col] = scene.origin + [x, y]
            tracked = scene.track(state)
            errors.append(np.linalg.norm(tracked - scene.project(np.array([x, y]))))
    assert max(errors) < 0.5, f"tracking errors (px): max {max(errors):.3f}"
    print(
        f"tracker vs pinhole over {len(errors)} positions: max {max(errors):.3f} px, "
        f"rms {np.sqrt(np.mean(np.square(errors))):.3f} px"
    )
    # the start pixel is tracked with the arm in view
    np.testing.assert_allclose(scene.start_pixel, scene.project(roll.BALL_START), atol=0.5)


def test_tracker_reports_a_ball_it_cannot_see(scene: roll.RollSim) -> None:
    spline, _ = scene.plan(scene.tool_start(0.0), 0.0, 0.112)
    hold = np.concatenate([spline(0.0), np.zeros(7)])
    state = scene._initial_state(spline(0.0), hold, (0.0, 0.0))
    state[scene.ball_xyz[2]] = -1.0  # under the table
    with pytest.raises(TrackingError, match="no ball in the 640x360 frame"):
        scene.track(state)


def test_camera_sees_the_whole_playing_surface(scene: roll.RollSim, task) -> None:
    low, high = scene.playing_surface()
    corners = np.array([[x, y] for x in (low[0], high[0]) for y in (low[1], high[1])])
    assert np.all(scene.camera.contains(scene.project(corners)))
    assert task.image_size == (640, 360) == scene.camera.image_size
    # about 235 px per metre; the ball ~13 px across
    assert 6.0 < scene.ball_pixel_radius() < 7.5


def test_strike_sends_the_ball_along_the_approach_angle_faster_when_pushed_faster(
    task: roll.RollGoalTask,
) -> None:
    instance = task.sample(0)
    angle = 0.25
    distances = []
    for duration in (1.4, 1.0, 0.7):
        result = instance.rollout([angle, 0.3, duration])
        final_m = np.asarray(result.info["ball_final_m"])
        rel = final_m - roll.BALL_START
        assert np.arctan2(rel[1], rel[0]) == pytest.approx(angle, abs=0.005)
        assert not result.info["cushion_contact"]
        assert result.info["tracking_error_px"] < 0.5
        distances.append(np.linalg.norm(rel))
        # pixels: v grows towards -y, u towards +x
        assert result.states[-1][0] > result.states[0][0]
        assert result.states[-1][1] < result.states[0][1]
    assert distances[0] < distances[1] < distances[2]


def test_rollout_is_deterministic_and_scored_in_pixels(task: roll.RollGoalTask) -> None:
    instance = task.sample(3)
    a = instance.rollout([0.1, 0.28, 0.9])
    b = instance.rollout([0.1, 0.28, 0.9])
    assert np.array_equal(a.states, b.states) and a.cost == b.cost
    np.testing.assert_array_equal(a.error, a.states[-1] - instance.goal)
    assert a.cost == pytest.approx(np.linalg.norm(a.error))
    assert a.states.shape == (2, 2) and a.times[0] == 0.0 and a.times[-1] > 0.9
    assert task.cost_unit == "px" and task.deterministic
    assert np.all(np.abs(a.error) <= task.error_bound)


def test_outcome_barely_moves_when_the_timestep_changes() -> None:
    theta = (0.2, 0.3, 0.8)
    finals = {
        dt: roll.RollSim(roll.SimOptions(timestep=dt)).strike(*theta).ball[-1]
        for dt in (0.0005, 0.001, 0.002)
    }
    for dt in (0.0005, 0.002):
        assert np.linalg.norm(finals[dt] - finals[0.001]) < 1e-3  # m (< 0.25 px)


def test_trajectory_tracking_at_a_rate() -> None:
    task = roll.RollGoalTask(roll.SimOptions(track_rate=2.0))
    result = task.sample(0).rollout([0.0, 0.3, 0.8])
    # s_0, every 0.5 s while it rolls, s_T; u grows monotonically along the straight roll
    assert len(result.states) == result.info["frames_tracked"] + 1
    assert len(result.states) >= 2 + int(result.times[-1] * 2) - 1
    np.testing.assert_allclose(np.diff(result.times[1:-1]), 0.5, atol=0.002)
    assert np.all(np.diff(result.states[:, 0]) >= -0.2)
    with pytest.raises(TaskError, match="track_rate"):
        roll.RollGoalTask(roll.SimOptions(track_rate=-1.0))


def test_policy_is_clipped_and_recorded_non_finite_refused(task: roll.RollGoalTask) -> None:
    instance = task.sample(1)
    result = instance.rollout([0.9, 0.3, 0.3])
    assert result.clipped
    np.testing.assert_array_equal(result.theta, [0.464, 0.3, 0.5])
    np.testing.assert_array_equal(result.requested_theta, [0.9, 0.3, 0.3])
    with pytest.raises(TaskError, match="finite"):
        instance.rollout([np.nan, 0.3, 1.0])


def test_goals_are_sampled_in_the_documented_pixel_region(task: roll.RollGoalTask) -> None:
    goals = np.array([task.sample(seed).goal for seed in range(200)])
    assert np.all(goals >= roll.GOAL_LOW) and np.all(goals <= roll.GOAL_HIGH)
    assert np.array_equal(task.sample(7).goal, task.sample(7).goal)
    assert task.sample(7).tau == {
        "goal_u": task.sample(7).goal[0],
        "goal_v": task.sample(7).goal[1],
    }
    with pytest.raises(TaskError, match="outside the 640x360 image"):
        task.instance([700.0, 10.0])
    with pytest.raises(TaskError, match="finite"):
        task.instance([np.inf, 10.0])


def test_the_goal_region_lies_within_reach_on_the_table(scene: roll.RollSim) -> None:
    corners = np.array(
        [
            [u, v]
            for u in (roll.GOAL_LOW[0], roll.GOAL_HIGH[0])
            for v in (roll.GOAL_LOW[1], roll.GOAL_HIGH[1])
        ]
    )
    table = scene.table_plane(scene.camera.unproject(corners, scene.rest_height)[:, :2])
    rel = table - roll.BALL_START
    bearings = np.arctan2(rel[:, 1], rel[:, 0])
    assert np.all(np.abs(bearings) < roll.POLICY_SPACE.high[0] - 0.05)
    low, high = scene.playing_surface()
    assert np.all(table > low + 0.2) and np.all(table < high - 0.2)  # away from the cushions


def test_instance_without_goal_takes_its_outcome_as_goal(task: roll.RollGoalTask) -> None:
    result = task.instance(None, seed=5).rollout([0.0, 0.25, 1.0])
    np.testing.assert_array_equal(result.goal, result.states[-1])
    assert result.cost == 0.0


def test_describe_carries_the_task_numbers(task: roll.RollGoalTask) -> None:
    goal = np.array([333.3, 150.25])
    text = task.describe(goal)
    paragraphs = text.split("\n")  # one paragraph per line (the appendix boxes' one reading)
    assert len(paragraphs) == 6
    assert paragraphs[0].startswith("A robot is positioned in front of a billiards table.")
    assert paragraphs[-1].startswith("The previous interactions will be provided")

    def numbers(paragraph: str) -> list[float]:
        return [float(n) for n in re.findall(r"-?\d+(?:\.\d+)?", paragraph)]

    start = task.start_pixel
    expected = [640, 360, *start, roll.GC_APPROACH, *goal]
    assert numbers(paragraphs[1]) == [
        float(f"{v:.3f}") if i in (2, 3, 5, 6) else v for i, v in enumerate(expected)
    ]
    space = roll.POLICY_SPACE
    bounds = [v for pair in zip(space.low, space.high, strict=True) for v in pair]
    assert numbers(paragraphs[3]) == pytest.approx(bounds, abs=5e-4)
    with pytest.raises(TaskError):
        task.describe([1000.0, 5.0])


def test_gymnasium_wrapper_works_for_roll_gc() -> None:
    import gymnasium

    import icpi.tasks.gym as task_gym

    env = gymnasium.make(task_gym.register_envs()["roll-gc"])
    obs, info = env.reset(seed=0)
    assert obs.shape == (2,) and env.observation_space.contains(obs)
    obs, reward, terminated, truncated, info = env.step(np.array([0.1, 0.3, 0.9]))
    assert terminated and not truncated
    assert reward == pytest.approx(-np.linalg.norm(obs), rel=1e-6)
    assert info["goal"].shape == (2,)


def test_record_keeps_the_physics_for_rendering(task: roll.RollGoalTask) -> None:
    instance = task.sample(2)
    recording = instance.record([0.0, 0.3, 0.8], rate=5.0)
    plain = instance.rollout([0.0, 0.3, 0.8])
    assert np.array_equal(recording.rollout.states, plain.states)
    # renders look through the tracking camera, as the scene defines it: its pixels are s_t
    assert recording.camera == "top" and not recording.fit_camera and recording.rate == 5.0
    # the goal is drawn where the camera sees the goal pixel: a resting ball on it covers it
    scene = task.simulation()
    centre = recording.goal.position + [0.0, 0.0, scene.rest_height]
    np.testing.assert_allclose(scene.camera.project(centre), instance.goal, atol=1e-9)
    assert recording.goal.shape == "disc" and recording.goal.radius == roll.BALL_RADIUS
    assert task.instance(None).goal_marker() is None
    np.testing.assert_allclose(np.diff(recording.times[:-1]), 0.2, atol=1e-9)
    assert recording.times[-1] == pytest.approx(plain.info["rest_time_s"])
    from icpi.tasks.render import Renderer

    with Renderer(recording.model, width=64, height=48) as renderer:
        frame = renderer.render_state(recording.states[-1], "top")
    assert frame.shape == (48, 64, 3)


def test_shipped_dataset_is_hindsight_labelled_in_the_goal_region(task) -> None:
    from icpi.data import load_for

    data = load_for("roll-gc", task.version)
    assert len(data) == 300 and data.meta["builder"] == "icpi.data.hindsight.build_hindsight"
    low, high = data.meta["settings"]["goal_region"]
    assert [low, high] == [list(c) for c in task.goal_region]
    assert np.all(data.goal >= low) and np.all(data.goal <= high)
    np.testing.assert_allclose(data.delta, data.theta_star - data.theta)
