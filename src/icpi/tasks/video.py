"""A rollout rendered offscreen: a video (.mp4, .gif) or a strip of key frames (.png).

    >>> from icpi.tasks.video import render_rollout
    >>> task = icpi.tasks.make("slide")
    >>> render_rollout(task.sample(0), [0.0, 0.3, 0.6], "push.mp4")

The rollout is executed once with `TaskInstance.record` (its full physics at the video's frame
rate), and every recorded state is rendered by `icpi.tasks.render.Renderer` from the task's
camera (``Task.camera``: "overview" in every scene file, roll-gc's tracking camera "top"),
aimed and zoomed to frame the rollout and its goal tightly where the task allows
(``Task.fit_camera``; `icpi.tasks.render.fit_view`), with the goal drawn
(``TaskInstance.goal_marker``). A camera named with `camera=` is used exactly as the scene
defines it. Defaults: 640 x 480 pixels and 30 frames per second of simulated time, so a
video plays in real time; a .png is `key_frames` (default 6) frames evenly spaced in time, side
by side (width key_frames x 640, height 480). Videos go through imageio: .mp4 with its
imageio-ffmpeg backend (H.264, yuv420p, so width and height must be even), .gif with Pillow
(frame times are whole milliseconds).
"""

from __future__ import annotations

import os
import uuid
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from icpi.errors import storage_error
from icpi.tasks.base import PolicySpace, Recording, Rollout, TaskInstance
from icpi.tasks.render import Renderer, RenderError, fit_view

if TYPE_CHECKING:
    import mujoco

#: output formats by file suffix
FORMATS = (".mp4", ".gif", ".png")
DEFAULT_WIDTH, DEFAULT_HEIGHT = 640, 480  #: pixels
DEFAULT_FPS = 30.0  #: frames per second of simulated time (real-time playback)
DEFAULT_KEY_FRAMES = 6  #: frames of a .png strip


@dataclass(frozen=True)
class Rendered:
    """What `render_rollout` wrote."""

    path: Path
    frames: int  #: frames in the file (a strip: its key frames)
    size: tuple[int, int]  #: (width, height) of one frame, pixels
    times: np.ndarray  #: simulated time of each frame, s
    rollout: Rollout

    def summary(self, unit: str, space: PolicySpace | None = None) -> str:
        """One line: the file, its frames, the simulated time, the executed theta under the
        parameters' names and units of `space` (and the one asked for, when it was clipped)
        and the cost in `unit`."""
        rollout = self.rollout

        def named(theta: np.ndarray) -> str:
            values = np.asarray(theta, dtype=float).tolist()
            if space is None or space.dim != len(values):
                return str(values)
            return ", ".join(
                f"{n} {v:g} {u}" for n, u, v in zip(space.names, space.units, values, strict=True)
            )

        asked = f" (clipped from {named(rollout.requested_theta)})" if rollout.clipped else ""
        return (
            f"{self.path}: {self.frames} frames of {self.size[0]}x{self.size[1]} px, "
            f"{self.times[-1]:.2f} s simulated; theta: {named(rollout.theta)}{asked}; "
            f"cost {rollout.cost:.4f} {unit}"
        )


def output_format(path: str | Path) -> str:
    """The format of `path` from its suffix; RenderError naming it and the accepted ones."""
    suffix = Path(path).suffix.lower()
    if suffix not in FORMATS:
        raise RenderError(
            f"cannot write {str(path)!r}: the file name must end in one of {', '.join(FORMATS)}"
        )
    return suffix


def check_output_folder(out: Path) -> None:
    """Refuse an output file whose folder is missing or is a file, naming which."""
    folder = out.parent
    if folder.is_dir():
        return
    for above in (folder, *folder.parents):
        if above.exists() and not above.is_dir():
            raise RenderError(f"cannot write {str(out)!r}: {str(above)!r} is a file, not a folder")
        if above.is_dir():
            break
    raise RenderError(f"cannot write {str(out)!r}: folder {str(folder)!r} does not exist")


def render_rollout(
    instance: TaskInstance,
    theta: Sequence[float] | np.ndarray,
    out: str | Path,
    *,
    width: int = DEFAULT_WIDTH,
    height: int = DEFAULT_HEIGHT,
    fps: float = DEFAULT_FPS,
    camera: str | None = None,
    key_frames: int = DEFAULT_KEY_FRAMES,
    progress: Callable[[int, int], None] | None = None,
) -> Rendered:
    """Execute `theta` on `instance`, render it and write `out` (.mp4, .gif or .png).

    `progress(done, total)` is called after each rendered frame. Bad sizes, rates, cameras and
    file names raise RenderError (an InputError) naming the value; a missing GL backend raises
    it naming MUJOCO_GL.
    """
    out = Path(out)
    kind = output_format(out)
    if kind == ".mp4" and (width % 2 or height % 2):
        raise RenderError(
            f"an .mp4 (H.264, yuv420p) needs an even width and height, got {width} x {height}"
        )
    if kind == ".png" and (isinstance(key_frames, bool) or int(key_frames) < 1):
        raise RenderError(f"key_frames must be a positive integer, got {key_frames!r}")
    check_output_folder(out)
    recording = instance.record(theta, rate=fps)
    view = recording_view(recording, camera, aspect=width / height)
    markers = [recording.goal] if recording.goal is not None else []
    picks = np.arange(len(recording.times))
    if kind == ".png":
        picks = np.unique(np.round(np.linspace(0, len(picks) - 1, int(key_frames))).astype(int))
    frames = np.empty((len(picks), height, width, 3), dtype=np.uint8)
    with Renderer(recording.model, width=width, height=height) as renderer:
        for done, index in enumerate(picks, start=1):
            renderer.render_state(
                recording.states[index], view, out=frames[done - 1], markers=markers
            )
            if progress is not None:
                progress(done, len(picks))
    tmp = out.with_name(f".{out.stem}.{uuid.uuid4().hex[:8]}{out.suffix}")  # same format
    try:
        _write(tmp, kind, frames, recording.rate)
        os.replace(tmp, out)
    except OSError as exc:
        raise storage_error(exc, out, "nothing was written") from None
    finally:
        tmp.unlink(missing_ok=True)
    return Rendered(out, len(frames), (width, height), recording.times[picks], recording.rollout)


def recording_view(
    recording: Recording, camera: str | None = None, *, aspect: float = 4 / 3
) -> str | mujoco.MjvCamera:
    """What to render a recording from: the named `camera` as it is; without one, the
    recording's camera, fitted to the rollout and its goal when the task allows it."""
    if camera is not None:
        return camera
    if not recording.fit_camera:
        return recording.camera
    goal = None if recording.goal is None else recording.goal.position
    return fit_view(recording.model, recording.states, recording.camera, points=goal,
                    aspect=aspect)  # fmt: skip


def _write(path: Path, kind: str, frames: np.ndarray, fps: float) -> None:
    import imageio.v3 as iio

    if kind == ".png":
        iio.imwrite(path, np.concatenate(list(frames), axis=1))
    elif kind == ".gif":
        iio.imwrite(path, frames, extension=".gif", duration=1000.0 / fps, loop=0)
    else:
        import imageio.v2 as imageio

        with imageio.get_writer(
            path,
            format="FFMPEG",
            fps=fps,
            codec="libx264",
            pixelformat="yuv420p",
            macro_block_size=1,
            quality=8,
            ffmpeg_log_level="error",
        ) as writer:
            for frame in frames:
                writer.append_data(frame)
