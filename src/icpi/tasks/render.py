"""Offscreen rendering of a compiled MuJoCo model's named cameras, headless.

    >>> from icpi.tasks.render import Renderer
    >>> with Renderer(model, width=640, height=480) as renderer:
    ...     rgb = renderer.render(data, camera="top")          # (480, 640, 3) uint8
    ...     frames = [renderer.render_state(s, camera="top") for s in states]

A thin layer over `mujoco.Renderer` that adds what icpi needs from it:

* **One choice of GL backend, made before MuJoCo is imported.** MuJoCo picks its OpenGL
  backend once, when the `mujoco` package is imported, from the environment variable
  ``MUJOCO_GL``. `configure_gl` (called by ``icpi.tasks`` on import, before any task module
  imports MuJoCo) keeps a value the user set and otherwise chooses ``egl`` when libEGL is
  installed, else ``osmesa`` when libOSMesa is, and writes that choice into ``MUJOCO_GL``
  (so MuJoCo and any subprocess agree). On Linux headless machines ``egl`` (Mesa's software
  EGL, or a GPU's) and ``osmesa`` (``apt-get install libosmesa6``) work; ``glfw`` needs a
  display.
* **One clear error when no backend works**: :class:`RenderError` names ``MUJOCO_GL``, its
  value, the accepted values and what failed, instead of MuJoCo's FatalError or PyOpenGL's
  AttributeError. It is an :class:`~icpi.errors.InputError` (the fix is a setting).
* **Cheap reuse.** Creating a renderer (GL context, MuJoCo render context, offscreen buffer)
  costs ~0.5-1 s; each frame after that only updates the scene and reads pixels (a 320x240
  frame of a small scene: ~50 ms with software EGL on a busy 2-core machine). Create one
  renderer per model and keep it; `render(..., out=buffer)` reuses a frame buffer.
* **Named cameras**, checked against the model (an unknown name lists the model's cameras),
  and the model's offscreen buffer grown to the requested size if it is smaller.
* **Clean closing**: a context manager, an idempotent `close`, and a finalizer that closes a
  renderer still open at interpreter exit (with osmesa an unclosed renderer otherwise prints a
  harmless traceback at exit).

* **Goal markers**: `render(..., markers=[GoalMarker])` draws each goal into the frame (a
  translucent magenta disc on a surface or sphere in the air, with an opaque centre), added
  to MuJoCo's scene after it is updated: it takes no part in the physics.
* **Fitted views**: `fit_view` keeps a named camera's direction and field of view but aims
  and zooms it to frame a rollout tightly (every body over the recorded states, and
  the goal), so a small scene does not sit in a corner of a grey frame.

Pixel convention of the returned frames: row 0 is the top of the image, column 0 its left
(MuJoCo's Renderer flips OpenGL's bottom-up buffer); RGB, uint8.
"""

from __future__ import annotations

import ctypes.util
import os
import sys
import weakref
from typing import TYPE_CHECKING

import numpy as np

from icpi.errors import InputError
from icpi.tasks.base import GoalMarker

if TYPE_CHECKING:  # mujoco is imported lazily: `configure_gl` must run before it is imported
    import mujoco

#: the values of MUJOCO_GL that icpi accepts, headless ones first
ACCEPTED_BACKENDS = ("egl", "osmesa", "glfw")
#: the shared library each headless backend needs (found with ctypes.util.find_library)
_BACKEND_LIBRARY = {"egl": "EGL", "osmesa": "OSMesa"}
_INSTALL_HINT = (
    "on Debian/Ubuntu `apt-get install libegl1` (MUJOCO_GL=egl) or `apt-get install "
    "libosmesa6` (MUJOCO_GL=osmesa)"
)


class RenderError(InputError):
    """No usable OpenGL backend, a bad MUJOCO_GL, an unknown camera or a closed renderer."""


#: values MuJoCo itself accepts on Linux (any other makes `import mujoco` fail)
_MUJOCO_ACCEPTS = frozenset(
    ("disable", "disabled", "off", "false", "0", "enable", "enabled", "on", "true", "1")
    + ("glfw", "glx", "egl", "osmesa")
)


def configure_gl() -> str | None:
    """Choose MuJoCo's GL backend if the user has not: keep MUJOCO_GL if set, else egl, else
    osmesa, whichever library is installed; returns the value (None if nothing was chosen).

    Has an effect only before `mujoco` is first imported (MuJoCo reads MUJOCO_GL then); it is
    called by ``icpi.tasks`` on import. A MUJOCO_GL that would make `import mujoco` itself fail
    (a value MuJoCo rejects, or egl/osmesa without its library: PyOpenGL then crashes inside
    the import) raises RenderError here, naming the value, instead of that crash. Anything
    else that rendering cannot use is reported when a renderer is created, so simulation
    without rendering keeps working.
    """
    value = os.environ.get("MUJOCO_GL", "").strip().lower()
    if value:
        if "mujoco" not in sys.modules:
            if value not in _MUJOCO_ACCEPTS:
                raise _error(f"MUJOCO_GL={value!r} is not a value MuJoCo accepts")
            library = _BACKEND_LIBRARY.get(value)
            if library is not None and not ctypes.util.find_library(library):
                raise _error(f"MUJOCO_GL={value!r} needs lib{library}, which is not installed")
        return value
    if "mujoco" in sys.modules:
        return None  # too late to choose: MuJoCo has chosen already; `check_backend` says so
    for backend in ("egl", "osmesa"):
        if ctypes.util.find_library(_BACKEND_LIBRARY[backend]):
            os.environ["MUJOCO_GL"] = backend
            return backend
    return None


def _mujoco_backend() -> str:
    """The backend the imported `mujoco` package uses ("egl", "osmesa", "glfw", ...)."""
    import mujoco

    context = getattr(mujoco, "GLContext", None)
    module = getattr(context, "__module__", "") or ""
    return module.rsplit(".", 1)[-1] if module.startswith("mujoco.") else "none"


def _error(problem: str) -> RenderError:
    value = os.environ.get("MUJOCO_GL")
    shown = "unset" if value is None else repr(value)
    return RenderError(
        f"offscreen rendering failed: {problem} (MUJOCO_GL is {shown}; accepted values: "
        f"{', '.join(ACCEPTED_BACKENDS)}; headless machines need egl or osmesa, "
        f"{_INSTALL_HINT}; set MUJOCO_GL before starting Python)"
    )


def check_backend() -> str:
    """The GL backend rendering will use; RenderError if there is none or MUJOCO_GL is bad."""
    configure_gl()
    value = os.environ.get("MUJOCO_GL", "").strip().lower()
    if not value:
        if "mujoco" in sys.modules:
            raise _error(
                f"MuJoCo was imported before icpi.tasks with MUJOCO_GL unset and is using "
                f"{_mujoco_backend()!r}"
            )
        raise _error("no OpenGL library for egl or osmesa was found")
    if value not in ACCEPTED_BACKENDS:
        raise _error(f"MUJOCO_GL={value!r} is not a backend icpi can render with")
    chosen = _mujoco_backend()
    if chosen != value:
        raise _error(
            f"MuJoCo was imported before MUJOCO_GL={value!r} was set and is using {chosen!r}"
        )
    return value


def camera_names(model: mujoco.MjModel) -> list[str]:
    """Names of the model's cameras, in model order (unnamed cameras as "#index")."""
    import mujoco

    return [
        mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_CAMERA, i) or f"#{i}"
        for i in range(model.ncam)
    ]


def camera_id(model: mujoco.MjModel, camera: str) -> int:
    """The id of the camera named `camera`; RenderError listing the model's cameras if none."""
    import mujoco

    cid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
    if cid < 0:
        known = ", ".join(camera_names(model)) or "none"
        raise RenderError(f"the model has no camera named {camera!r}; its cameras: {known}")
    return cid


#: the goal markers' colour (RGBA), also the figures' goal star: magenta stands out against the
#: red puck, the brown table, the green cloth and the grey sky of the scenes
GOAL_COLOR = (0.85, 0.0, 0.85)
GOAL_RGBA = (*GOAL_COLOR, 0.6)
GOAL_CENTRE_RGBA = (*GOAL_COLOR, 1.0)
#: a disc marker's half-thickness, and how far above its surface it floats (m)
DISC_HALF_HEIGHT = 0.001


def fit_view(
    model: mujoco.MjModel,
    states: np.ndarray,
    camera: str,
    *,
    points: np.ndarray | None = None,
    aspect: float = 4 / 3,
    margin: float = 1.12,
    samples: int = 24,
) -> mujoco.MjvCamera:
    """A free camera looking the way the named `camera` looks, aimed and zoomed so that every
    body and site of the model (their centres, in up to `samples` of the full-physics
    `states`) and any extra world `points` (e.g. the goal) fit in a frame of `aspect` (width /
    height), with `margin` (1.12: 12 % more than the tightest fit). Uses the model's
    free-camera field of view (``visual/global/fovy``)."""
    import mujoco

    cid = camera_id(model, camera)
    data = mujoco.MjData(model)
    spec = int(mujoco.mjtState.mjSTATE_FULLPHYSICS)
    states = np.atleast_2d(np.asarray(states, dtype=float))
    picks = np.unique(np.linspace(0, len(states) - 1, min(samples, len(states))).astype(int))
    moving = list(range(1, model.nbody))
    found = []
    for i in picks:
        mujoco.mj_setState(model, data, states[i], spec)
        mujoco.mj_kinematics(model, data)
        found += [data.xpos[moving].copy(), data.site_xpos.copy()]
    if picks.size:
        mujoco.mj_camlight(model, data)
    cloud = np.concatenate(found) if found else np.zeros((0, 3))
    if points is not None:
        cloud = np.concatenate([cloud, np.atleast_2d(np.asarray(points, dtype=float))])
    frame = data.cam_xmat[cid].reshape(3, 3)  # columns: camera x (right), y (up), z (back)
    right, up, forward = frame[:, 0], frame[:, 1], -frame[:, 2]
    low, high = cloud.min(axis=0), cloud.max(axis=0)
    lookat = (low + high) / 2
    half = np.radians(float(model.vis.global_.fovy)) / 2
    rel = cloud - lookat
    depth = rel @ forward
    need_up = np.abs(rel @ up) / np.tan(half)
    need_right = np.abs(rel @ right) / (np.tan(half) * aspect)
    distance = float(np.max(np.maximum(need_up, need_right) + depth)) * margin
    view = mujoco.MjvCamera()
    view.type = mujoco.mjtCamera.mjCAMERA_FREE
    view.lookat[:] = lookat
    view.distance = max(distance, 0.05)
    view.azimuth = float(np.degrees(np.arctan2(forward[1], forward[0])))
    view.elevation = float(np.degrees(np.arcsin(np.clip(forward[2], -1.0, 1.0))))
    return view


class Renderer:
    """An offscreen renderer of one compiled model at one image size (pixels).

    `render(data, camera)` renders `data`'s current kinematics from the named camera (or
    MuJoCo's free camera when `camera` is None); `render_state(state, camera)` first loads a
    full-physics state vector (`mujoco.mj_getState` layout with `spec`, e.g. a row of
    `icpi.tasks.sim.native_rollout`'s states) into the renderer's own MjData, so a recorded
    rollout replays frame by frame without touching the simulation's data.
    """

    def __init__(self, model: mujoco.MjModel, *, width: int, height: int) -> None:
        for name, value in (("width", width), ("height", height)):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
                raise RenderError(
                    f"image {name} must be a positive integer (pixels), got {value!r}"
                )
        self.width, self.height = int(width), int(height)
        self.backend = check_backend()
        import mujoco

        # the offscreen buffer is allocated from these when the render context is created
        glob = model.vis.global_
        glob.offwidth = max(int(glob.offwidth), self.width)
        glob.offheight = max(int(glob.offheight), self.height)
        self.model = model
        try:
            self._renderer = mujoco.Renderer(model, height=self.height, width=self.width)
        except (ImportError, OSError, RuntimeError, AttributeError, mujoco.FatalError) as exc:
            raise _error(f"{type(exc).__name__}: {exc}") from exc
        self._data = mujoco.MjData(model)
        self._finalizer = weakref.finalize(self, self._renderer.close)

    @property
    def closed(self) -> bool:
        return not self._finalizer.alive

    def _check_open(self) -> None:
        if self.closed:
            raise RenderError("this renderer is closed; create a new one")

    def render(
        self,
        data: mujoco.MjData,
        camera: str | mujoco.MjvCamera | None,
        *,
        out: np.ndarray | None = None,
        markers: tuple[GoalMarker, ...] | list[GoalMarker] = (),
    ) -> np.ndarray:
        """An RGB frame (height x width x 3, uint8) of `data` seen from camera `camera` (a
        named camera, a `fit_view`, or None: MuJoCo's free camera), with `markers` drawn."""
        import mujoco

        self._check_open()
        cam: int | str | mujoco.MjvCamera
        if camera is None:
            cam = -1
        elif isinstance(camera, mujoco.MjvCamera):
            cam = camera
        else:
            cam = camera_id(self.model, camera)
        self._renderer.update_scene(data, camera=cam)
        for marker in markers:
            self._draw(marker)
        return self._renderer.render(out=out)

    def _draw(self, marker: GoalMarker) -> None:
        """Add `marker` to the updated scene: the translucent shape and an opaque centre."""
        import mujoco

        scene = self._renderer.scene
        position = np.asarray(marker.position, dtype=float)
        if marker.shape == "disc":
            shapes = [
                (mujoco.mjtGeom.mjGEOM_CYLINDER, [marker.radius, DISC_HALF_HEIGHT, 0.0],
                 position + [0, 0, DISC_HALF_HEIGHT], GOAL_RGBA),
                (mujoco.mjtGeom.mjGEOM_CYLINDER, [marker.radius / 4, 2 * DISC_HALF_HEIGHT, 0.0],
                 position + [0, 0, 2 * DISC_HALF_HEIGHT], GOAL_CENTRE_RGBA),
            ]  # fmt: skip
        else:
            shapes = [
                (mujoco.mjtGeom.mjGEOM_SPHERE, [marker.radius, 0, 0], position, GOAL_RGBA),
                (mujoco.mjtGeom.mjGEOM_SPHERE, [marker.radius / 4, 0, 0], position,
                 GOAL_CENTRE_RGBA),
            ]  # fmt: skip
        for kind, size, pos, rgba in shapes:
            if scene.ngeom >= scene.maxgeom:
                return  # the scene is full: drawing the model comes first
            mujoco.mjv_initGeom(
                scene.geoms[scene.ngeom], kind, np.asarray(size, dtype=float),
                np.asarray(pos, dtype=float), np.eye(3).ravel(),
                np.asarray(rgba, dtype=np.float32),
            )  # fmt: skip
            scene.ngeom += 1

    def render_state(
        self,
        state: np.ndarray,
        camera: str | mujoco.MjvCamera | None,
        *,
        spec: int | None = None,
        out: np.ndarray | None = None,
        markers: tuple[GoalMarker, ...] | list[GoalMarker] = (),
    ) -> np.ndarray:
        """Load full-physics `state` (layout `spec`, default mjSTATE_FULLPHYSICS), then render
        (`render`'s `camera` and `markers`)."""
        import mujoco

        self._check_open()
        spec = int(mujoco.mjtState.mjSTATE_FULLPHYSICS) if spec is None else int(spec)
        state = np.asarray(state, dtype=float)
        expected = mujoco.mj_stateSize(self.model, spec)
        if state.shape != (expected,):
            raise RenderError(
                f"state must be a vector of {expected} numbers for this model, got shape "
                f"{state.shape}"
            )
        mujoco.mj_setState(self.model, self._data, state, spec)
        mujoco.mj_kinematics(self.model, self._data)
        mujoco.mj_camlight(self.model, self._data)
        return self.render(self._data, camera, out=out, markers=markers)

    def close(self) -> None:
        """Free the GL and render contexts; safe to call more than once."""
        self._finalizer()

    def __enter__(self) -> Renderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        state = "closed" if self.closed else self.backend
        return f"Renderer({self.width}x{self.height}, {state})"
