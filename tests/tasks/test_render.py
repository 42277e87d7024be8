"""Offscreen rendering: named cameras, state replay, closing, and the MUJOCO_GL errors."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import mujoco
import numpy as np
import pytest

import icpi.tasks  # noqa: F401  (chooses MUJOCO_GL before mujoco is used)
from icpi.errors import InputError
from icpi.tasks.render import Renderer, RenderError, camera_names

SCENE = """
<mujoco>
  <visual><global offwidth="64" offheight="48"/></visual>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1"/>
    <geom type="plane" size="2 2 0.1" rgba="0.1 0.4 0.1 1"/>
    <camera name="top" pos="0 0 2" xyaxes="1 0 0 0 1 0" fovy="45"/>
    <camera name="side" pos="0 -2 0.1" xyaxes="1 0 0 0 0 1" fovy="45"/>
    <body name="ball" pos="0 0 0.1">
      <freejoint/>
      <geom type="sphere" size="0.1" rgba="1 0 0 1"/>
    </body>
  </worldbody>
</mujoco>
"""


def red_centroid(rgb: np.ndarray) -> np.ndarray:
    """(column, row) centroid of the strongly red pixels."""
    r, g, b = (rgb[..., i].astype(int) for i in range(3))
    rows, cols = np.nonzero((r > 120) & (g < 60) & (b < 60))
    assert rows.size > 0, "no red pixel in the frame"
    return np.array([cols.mean(), rows.mean()])


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(SCENE)


def test_renders_named_cameras_at_the_requested_size(model: mujoco.MjModel) -> None:
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    # larger than the model's 64 x 48 offscreen buffer: the renderer grows it
    with Renderer(model, width=160, height=120) as renderer:
        top = renderer.render(data, "top")
        side = renderer.render(data, "side")
        free = renderer.render(data, None)
    assert top.shape == side.shape == free.shape == (120, 160, 3)
    assert top.dtype == np.uint8
    # the ball is at the centre of the top view, and seen from the side it is lower
    np.testing.assert_allclose(red_centroid(top), [79.5, 59.5], atol=1.0)
    assert not np.array_equal(top, side)


def test_render_state_replays_a_recorded_state(model: mujoco.MjModel) -> None:
    data = mujoco.MjData(model)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state = np.empty(mujoco.mj_stateSize(model, spec))
    with Renderer(model, width=160, height=120) as renderer:
        centres = []
        for x in (-0.3, 0.0, 0.3):
            data.qpos[:3] = [x, 0.0, 0.1]
            mujoco.mj_getState(model, data, state, spec)
            buffer = np.zeros((120, 160, 3), dtype=np.uint8)
            frame = renderer.render_state(state, "top", out=buffer)
            assert frame is buffer
            centres.append(red_centroid(frame))
        with pytest.raises(RenderError, match="state must be a vector of"):
            renderer.render_state(state[:-1], "top")
    # camera x is image right: the ball moves right as x grows, symmetric about the centre
    us = [c[0] for c in centres]
    assert us[0] < us[1] < us[2]
    assert abs((us[2] - us[1]) - (us[1] - us[0])) < 1.0


def test_unknown_camera_lists_the_cameras(model: mujoco.MjModel) -> None:
    data = mujoco.MjData(model)
    assert camera_names(model) == ["top", "side"]
    with Renderer(model, width=32, height=24) as renderer:
        with pytest.raises(RenderError, match="no camera named 'front'; its cameras: top, side"):
            renderer.render(data, "front")


def test_closes_cleanly_and_refuses_use_after_close(model: mujoco.MjModel) -> None:
    data = mujoco.MjData(model)
    renderer = Renderer(model, width=32, height=24)
    assert not renderer.closed
    renderer.close()
    renderer.close()  # idempotent
    assert renderer.closed
    with pytest.raises(RenderError, match="closed"):
        renderer.render(data, "top")


@pytest.mark.parametrize("width", [0, -3, 2.5, True])
def test_bad_size_is_refused(model: mujoco.MjModel, width: object) -> None:
    with pytest.raises(RenderError, match="width must be a positive integer"):
        Renderer(model, width=width, height=10)  # type: ignore[arg-type]
    assert issubclass(RenderError, InputError)


def run_python(code: str, **env: str | None) -> subprocess.CompletedProcess:
    environ = dict(os.environ)
    for key, value in env.items():
        if value is None:
            environ.pop(key, None)
        else:
            environ[key] = value
    return subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)],
        capture_output=True,
        text=True,
        env=environ,
        timeout=120,
    )


RENDER_ONE = """
    import os
    import icpi.tasks
    import mujoco
    from icpi.tasks.render import Renderer
    xml = '<mujoco><worldbody><camera name="c"/></worldbody></mujoco>'
    model = mujoco.MjModel.from_xml_string(xml)
    with Renderer(model, width=8, height=8) as r:
        r.render(mujoco.MjData(model), "c")
    print("backend", os.environ["MUJOCO_GL"], r.backend)
"""


def test_unset_mujoco_gl_chooses_a_headless_backend() -> None:
    result = run_python(RENDER_ONE, MUJOCO_GL=None, PYOPENGL_PLATFORM=None)
    assert result.returncode == 0, result.stderr
    backend = result.stdout.split()[1:]
    assert backend[0] in ("egl", "osmesa") and backend[0] == backend[1]


@pytest.mark.parametrize(
    ("value", "message"),
    [
        ("bogus", "MUJOCO_GL='bogus' is not a value MuJoCo accepts"),
        ("disable", "MUJOCO_GL='disable' is not a backend icpi can render with"),
    ],
)
def test_bad_mujoco_gl_is_one_clear_error(value: str, message: str) -> None:
    result = run_python(RENDER_ONE, MUJOCO_GL=value)
    assert result.returncode != 0
    last = result.stderr.strip().splitlines()[-1]
    assert last.startswith("icpi.tasks.render.RenderError: offscreen rendering failed")
    assert message in last
    assert "accepted values: egl, osmesa, glfw" in last


def test_mujoco_imported_first_without_a_backend_is_explained() -> None:
    code = "import mujoco\n" + textwrap.dedent(RENDER_ONE)
    result = run_python(code, MUJOCO_GL=None, PYOPENGL_PLATFORM=None)
    assert result.returncode != 0
    last = result.stderr.strip().splitlines()[-1]
    assert "MuJoCo was imported before icpi.tasks with MUJOCO_GL unset" in last


def changed_centroid(before: np.ndarray, after: np.ndarray) -> np.ndarray:
    """(column, row) centroid of the pixels that differ, and that they are reddened."""
    rows, cols = np.nonzero(np.any(before != after, axis=-1))
    assert rows.size > 0, "nothing was drawn"
    redder = after[rows, cols, 0].astype(int) - before[rows, cols, 0].astype(int)
    assert np.median(redder) > 20  # mostly reddened (its rim may darken a few pixels)
    return np.array([cols.mean(), rows.mean()])


def test_a_goal_marker_is_drawn_where_it_is_and_changes_nothing_else(model) -> None:
    from icpi.tasks.base import GoalMarker

    data = mujoco.MjData(model)
    data.qpos[:3] = [0.8, 0.8, 0.1]  # the red ball out of the way, in a corner
    mujoco.mj_forward(model, data)
    with Renderer(model, width=160, height=120) as renderer:
        plain = renderer.render(data, "top").copy()
        disc = renderer.render(data, "top", markers=[GoalMarker([0, 0, 0], 0.1, "disc")]).copy()
        sphere = renderer.render(data, "top", markers=[GoalMarker([-0.4, 0.2, 0.3], 0.05,
                                                                    "sphere")]).copy()  # fmt: skip
    # the top camera looks straight down from 2 m with fovy 45: the origin is the centre
    np.testing.assert_allclose(changed_centroid(plain, disc), [79.5, 59.5], atol=1.0)
    # a sphere at (-0.4, 0.2) m, 1.7 m below the camera: left of and above the centre
    column, row = changed_centroid(plain, sphere)
    focal = 60 / np.tan(np.radians(22.5))  # pixels
    np.testing.assert_allclose([column, row], [79.5 - focal * 0.4 / 1.7,
                                               59.5 - focal * 0.2 / 1.7], atol=1.5)  # fmt: skip
    assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "goal") == -1  # not in the model
    # the ball is where it was in every frame
    np.testing.assert_allclose(red_centroid(disc), red_centroid(plain), atol=0.5)


def test_a_fitted_view_frames_what_moves_from_the_named_cameras_direction() -> None:
    from icpi.tasks.render import fit_view

    far = SCENE.replace(
        'pos="0 -2 0.1" xyaxes="1 0 0 0 0 1"', 'pos="0 -12 0.1" xyaxes="1 0 0 0 0 1"'
    )
    model = mujoco.MjModel.from_xml_string(far)
    data = mujoco.MjData(model)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    states = []
    for x in (-0.5, 0.0, 0.5):  # the ball at three places along x
        data.qpos[:3] = [x, 0.0, 0.1]
        mujoco.mj_forward(model, data)
        state = np.empty(mujoco.mj_stateSize(model, spec))
        mujoco.mj_getState(model, data, state, spec)
        states.append(state)
    view = fit_view(model, np.array(states), "side", aspect=160 / 120)
    assert view.azimuth == pytest.approx(90.0) and view.elevation == pytest.approx(0.0)
    with Renderer(model, width=160, height=120) as renderer:
        seen = []
        for state in states:
            frame = renderer.render_state(state, view)
            seen.append(red_centroid(frame)[0])
        named = red_centroid(renderer.render_state(states[2], "side"))[0]
    # all three positions in view, spread over most of the frame's width, in order; the
    # named camera 12 m away sees the ball near its centre
    assert 0 < seen[0] < seen[1] < seen[2] < 160
    assert seen[2] - seen[0] > 0.6 * 160
    assert abs(named - 79.5) < 10
