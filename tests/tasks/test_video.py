"""Rendered rollouts: `TaskInstance.record`, videos that play back, key-frame strips, `icpi
render`. Low resolution and few frames keep it cheap."""

from __future__ import annotations

import imageio.v3 as iio
import mujoco
import numpy as np
import pytest
from typer.testing import CliRunner

import icpi.tasks
from icpi.cli import app
from icpi.tasks import TaskError
from icpi.tasks.render import RenderError
from icpi.tasks.video import render_rollout

W, H = 64, 48


@pytest.fixture(scope="module")
def slide_instance():
    return icpi.tasks.make("slide").sample(0)


@pytest.fixture(scope="module")
def rope_instance():
    return icpi.tasks.make("rope-swing-gc").sample(1)


@pytest.mark.parametrize("name", ["slide", "slide-gc", "rope-swing", "rope-swing-gc"])
def test_a_recording_is_the_rollout_with_its_physics(name: str) -> None:
    task = icpi.tasks.make(name)
    instance = task.sample(3)
    theta = task.theta_min + 0.6 * task.space.width
    recording = instance.record(theta, rate=20.0)
    rollout = instance.rollout(theta)
    np.testing.assert_array_equal(recording.rollout.states, rollout.states)
    assert recording.rollout.cost == rollout.cost
    # full-physics rows of the instance's model, at 20 Hz from 0 through the rollout's end
    full_physics = mujoco.mjtState.mjSTATE_FULLPHYSICS
    assert recording.states.shape[1] == mujoco.mj_stateSize(recording.model, full_physics)
    np.testing.assert_array_equal(recording.states[:, 0], recording.times)
    assert recording.times[0] == 0.0
    assert recording.times[-1] == pytest.approx(rollout.times[-1], abs=1.5e-3)
    np.testing.assert_allclose(np.diff(recording.times)[:-1], 0.05, atol=1e-3)
    assert recording.model.camera(recording.camera).id >= 0
    with pytest.raises(TaskError, match="rate"):
        instance.record(theta, rate=0.0)


@pytest.mark.parametrize("name", ["slide", "slide-gc", "rope-swing", "rope-swing-gc"])
def test_the_goal_marker_stands_where_the_state_reaches_the_goal(name: str) -> None:
    # world position of the tracked point at s_t, minus the marker: the error e = s_t - tau_g
    task = icpi.tasks.make(name)
    instance = task.sample(2)
    theta = task.theta_min + 0.55 * task.space.width
    recording = instance.record(theta, rate=100.0)
    marker, rollout = recording.goal, recording.rollout
    data = mujoco.MjData(recording.model)
    full_physics = mujoco.mjtState.mjSTATE_FULLPHYSICS
    if name.startswith("slide"):
        mujoco.mj_setState(recording.model, data, recording.states[-1], full_physics)
        mujoco.mj_kinematics(recording.model, data)
        puck = data.body("puck")
        np.testing.assert_allclose(puck.xpos[:2] - marker.position[:2], rollout.error, atol=1e-9)
        assert marker.shape == "disc" and marker.position[2] == 0.0  # on the table
    else:
        # the recorded frame nearest the closest approach, and the state logged at its time
        row = int(np.argmin(np.abs(recording.times - rollout.info["t_star"])))
        k = int(np.argmin(np.abs(rollout.times - recording.times[row])))
        assert abs(rollout.times[k] - recording.times[row]) < 1e-6
        mujoco.mj_setState(recording.model, data, recording.states[row], full_physics)
        mujoco.mj_kinematics(recording.model, data)
        tip = data.site("ur5e/rope_tip").xpos
        np.testing.assert_allclose(
            tip[1:] - marker.position[1:], rollout.states[k] - rollout.goal, atol=1e-9
        )
        assert abs(tip[0] - marker.position[0]) < 0.01  # the swing plane
        assert marker.shape == "sphere"


def test_an_mp4_plays_back_with_every_frame(slide_instance, tmp_path) -> None:
    out = tmp_path / "push.mp4"
    rendered = render_rollout(slide_instance, [0.0, 0.3, 0.6], out, width=W, height=H, fps=10)
    frames = _read_video(out)
    assert len(frames) == rendered.frames == len(rendered.times)
    assert frames[0].shape == (H, W, 3)
    # the scene is in the frames (not a blank image), and something moves
    assert frames[0].std() > 5 and np.abs(frames[-1].astype(int) - frames[0]).mean() > 0.1


def _read_video(path) -> list[np.ndarray]:
    import imageio.v2 as imageio

    with imageio.get_reader(path, format="FFMPEG") as reader:
        return [frame for frame in reader]


def test_a_gif_has_every_frame(rope_instance, tmp_path) -> None:
    out = tmp_path / "swing.gif"
    rendered = render_rollout(rope_instance, [3.0, -2.0, -1.0], out, width=W, height=H, fps=5)
    frames = iio.imread(out, index=None)
    assert frames.shape[0] == rendered.frames == 21  # 4 s at 5 Hz, both ends
    assert frames.shape[1:3] == (H, W)


@pytest.mark.parametrize("name", ["slide", "rope-swing-gc", "roll-gc"])
def test_a_png_is_a_strip_of_key_frames(name, tmp_path) -> None:
    """Every simulated task renders (the roll task through the same recording interface)."""
    task = icpi.tasks.make(name)
    instance = task.sample(1)
    out = tmp_path / "strip.png"
    rendered = render_rollout(instance, task.theta_0, out, width=W, height=H, key_frames=4)
    strip = iio.imread(out)
    assert strip.shape[:2] == (H, 4 * W) and rendered.frames == 4
    assert rendered.times[0] == 0.0 and rendered.times[-1] == pytest.approx(
        rendered.rollout.times[-1], abs=1.5e-3
    )
    # the key frames differ from each other: the rollout moves
    first, last = strip[:, :W].astype(int), strip[:, -W:].astype(int)
    assert np.abs(first - last).mean() > 0.1


def test_bad_outputs_are_refused_by_name(slide_instance, tmp_path) -> None:
    with pytest.raises(RenderError, match=r"\.mp4, \.gif, \.png"):
        render_rollout(slide_instance, [0.0, 0.3, 0.6], tmp_path / "a.avi")
    with pytest.raises(RenderError, match="even"):
        render_rollout(slide_instance, [0.0, 0.3, 0.6], tmp_path / "a.mp4", width=65, height=48)
    with pytest.raises(RenderError, match="does not exist"):
        render_rollout(slide_instance, [0.0, 0.3, 0.6], tmp_path / "no" / "a.png")
    with pytest.raises(RenderError, match="no camera named 'top'"):
        render_rollout(
            slide_instance, [0.0, 0.3, 0.6], tmp_path / "a.png", width=W, height=H, camera="top"
        )


def test_a_task_that_cannot_record_refuses_by_name() -> None:
    from icpi.tasks.base import TaskInstance

    class Real(TaskInstance):
        task = icpi.tasks.make("slide")

        def rollout(self, theta):  # pragma: no cover - never called
            raise AssertionError

    with pytest.raises(TaskError, match="'slide' cannot record"):
        Real().record([0.0, 0.3, 0.6])


def test_icpi_render_writes_the_file_and_says_what_it_did(tmp_path) -> None:
    out = tmp_path / "strip.png"
    args = ["render", "--task", "slide-gc", "--instance", "1", "--theta", "0.1,0.3,0.7"]
    size = ["--width", str(W), "--height", str(H), "--frames", "3"]
    result = CliRunner().invoke(app, [*args, "--out", str(out), *size])
    assert result.exit_code == 0, result.output
    assert iio.imread(out).shape[:2] == (H, 3 * W)
    assert "3 frames" in result.output and "cost" in result.output
    # the policy under its parameters' names and units
    assert "theta: angle 0.1 rad, distance 0.3 m, duration 0.7 s" in " ".join(result.output.split())
    bad = CliRunner().invoke(app, [*args[:-1], "0.1,fast,0.7", "--out", str(out)])
    assert bad.exit_code == 1 and "'fast'" in bad.output


def test_recording_frames_are_the_nearest_rows_and_always_end_on_the_last() -> None:
    from icpi.tasks.base import sample_indices

    times = np.arange(0.0, 1.0005, 0.001)  # 1 ms rows, 0 .. 1.0 s
    picks = sample_indices(times, 30.0)
    np.testing.assert_allclose(times[picks][:4], [0.0, 0.033, 0.067, 0.1])
    assert picks[-1] == len(times) - 1 and len(picks) == 31
    # a last row less than half a frame after the last regular frame replaces it
    assert len(sample_indices(np.arange(0.0, 1.0015, 0.001), 30.0)) == 31
    assert sample_indices(np.array([0.0]), 30.0).tolist() == [0]
    assert sample_indices(np.array([0.0, 0.5]), 30.0).tolist() == [0, 1]
