"""Find a white ball in a camera frame: colour segmentation, blob selection, sub-pixel centroid.

The roll tasks' state s_t is the ball's pixel location in a top-down camera (paper Sec.
3.1.5). The same code tracks rendered frames of the simulated twin (`roll-gc`) and frames or
videos of a real camera (`roll-gc-real`, an executor that returns ``{"video": PATH}``):

1. **Segment**: a pixel is "ball-coloured" when its darkest channel is at least
   `BallTracker.threshold` (0-255): white and light grey pass, the green cloth, the dark
   cushions, shadows and saturated colours do not. An optional region of interest (the
   playing surface, in pixels) masks everything else.
2. **Select**: the 8-connected blobs of that mask are scored; a blob is a ball candidate if
   its area lies in [`min_area`, `max_area`] (pixels) and it is round: its area fills at least
   `min_fill` of the circle spanning its bounding box. With `expected_area` (a calibrated
   camera knows the ball's size in pixels) candidates must also lie within a factor
   `area_ratio` of it and the closest one (in log area) is the ball; without it the largest
   candidate is. Others, e.g. the white links of an arm, are elongated, too large or too small.
   No candidate is a `TrackingError` that says what was seen.
3. **Refine**: the centre is the centroid of the blob's pixels (grown by `refine_margin`
   pixels) weighted by how white they are, a ramp of the darkest channel from `ramp[0]` to
   `ramp[1]`: the anti-aliased or blurred rim of the ball then counts in proportion to its
   coverage, which gives sub-pixel accuracy (measured on rendered frames of `roll-gc`: within
   0.25 px of the pinhole projection of the true centre, `tests/tasks/test_tracker.py`).

Pixels follow OpenCV's convention (`icpi.tasks.real.camera`): u to the right, v down, pixel
centres at integer coordinates. Frames are RGB (or BGR with ``bgr=True``) uint8 arrays
(height x width x 3).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from icpi.errors import InputError, SimulationError


class TrackingError(SimulationError):
    """No ball (or no unambiguous ball) in a frame, or a video that cannot be read."""


@dataclass(frozen=True)
class BallTracker:
    """Colour-segmentation ball tracker; see the module docstring for the algorithm."""

    #: darkest channel (0-255) at or above which a pixel is ball-coloured
    threshold: int = 110
    #: darkest-channel ramp (0-255) of the refinement weights: 0 below ramp[0], 1 above ramp[1]
    ramp: tuple[int, int] = (60, 160)
    #: accepted blob area, pixels
    min_area: int = 20
    max_area: int = 2000
    #: minimum area / area of the circle whose diameter is the blob's longer bounding-box side
    min_fill: float = 0.5
    #: the ball's area in the image (pixels) if known; candidates then lie within a factor
    #: `area_ratio` of it and the closest is chosen
    expected_area: float | None = None
    area_ratio: float = 2.5
    #: pixels the chosen blob is grown by before the weighted centroid
    refine_margin: int = 2
    #: region of interest (u_min, v_min, u_max, v_max), pixels inclusive; None = whole frame
    roi: tuple[int, int, int, int] | None = None

    def __post_init__(self) -> None:
        if not 0 <= self.ramp[0] < self.ramp[1] <= 255:
            raise InputError(f"ramp must satisfy 0 <= low < high <= 255, got {self.ramp}")
        if self.expected_area is not None and not (self.expected_area > 0 and self.area_ratio > 1):
            raise InputError(
                f"expected_area must be > 0 and area_ratio > 1, got {self.expected_area}, "
                f"{self.area_ratio}"
            )
        if not 0 < self.min_area <= self.max_area:
            raise InputError(
                f"areas must satisfy 0 < min_area <= max_area, got {self.min_area}, {self.max_area}"
            )

    def track(self, frame: np.ndarray, *, bgr: bool = False) -> np.ndarray:
        """The ball's centre (u, v) in `frame`, pixels; TrackingError if there is none."""
        frame = np.asarray(frame)
        if frame.ndim != 3 or frame.shape[2] != 3 or frame.dtype != np.uint8:
            raise InputError(
                f"a frame must be a height x width x 3 uint8 image, got shape {frame.shape} "
                f"and dtype {frame.dtype}"
            )
        darkest = frame.min(axis=2)
        mask = (darkest >= self.threshold).astype(np.uint8)
        if self.roi is not None:
            u0, v0, u1, v1 = self.roi
            keep = np.zeros_like(mask)
            keep[max(v0, 0) : v1 + 1, max(u0, 0) : u1 + 1] = 1
            mask &= keep
        count, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
        best, best_score, seen = -1, np.inf, []
        for label in range(1, count):
            x, y, w, h, area = (int(v) for v in stats[label])
            fill = area / (np.pi * (max(w, h) / 2) ** 2)
            seen.append(f"{area} px at ({x + w / 2:.0f}, {y + h / 2:.0f}) fill {fill:.2f}")
            if not (self.min_area <= area <= self.max_area and fill >= self.min_fill):
                continue
            if self.expected_area is None:
                score = -area  # the largest
            else:
                score = abs(np.log(area / self.expected_area))
                if score > np.log(self.area_ratio):
                    continue
            if score < best_score:
                best, best_score = label, score
        if best < 0:
            shown = "; ".join(seen[:5]) + (" ..." if len(seen) > 5 else "") if seen else "none"
            raise TrackingError(
                f"no ball in the {frame.shape[1]}x{frame.shape[0]} frame: no round blob of "
                f"{self.min_area}-{self.max_area} px with its darkest channel >= "
                f"{self.threshold} (blobs seen: {shown})"
            )
        return self._refine(darkest, labels == best)

    def _refine(self, darkest: np.ndarray, blob: np.ndarray) -> np.ndarray:
        rows, cols = np.nonzero(blob)
        m = self.refine_margin
        r0, r1 = max(rows.min() - m, 0), min(rows.max() + m + 1, blob.shape[0])
        c0, c1 = max(cols.min() - m, 0), min(cols.max() + m + 1, blob.shape[1])
        window = blob[r0:r1, c0:c1].astype(np.uint8)
        if m > 0:
            kernel = np.ones((2 * m + 1, 2 * m + 1), dtype=np.uint8)
            window = cv2.dilate(window, kernel)
        low, high = self.ramp
        weight = np.clip((darkest[r0:r1, c0:c1].astype(float) - low) / (high - low), 0.0, 1.0)
        weight *= window
        total = weight.sum()
        vv, uu = np.mgrid[r0:r1, c0:c1]
        return np.array([(uu * weight).sum() / total, (vv * weight).sum() / total])


@dataclass(frozen=True)
class TrackedVideo:
    """The ball tracked through a video: one row per frame in which it was found."""

    states: np.ndarray  #: (T, 2) pixels, the last frame's last
    times: np.ndarray  #: (T,) seconds from the first frame, from the video's frame rate
    frames: int  #: frames in the video
    missing: int  #: frames without a ball (skipped; the last frame must have one)


def read_video(path: str | Path) -> Iterator[np.ndarray]:
    """The frames of the video file `path` as RGB uint8 arrays (OpenCV's FFmpeg reader)."""
    path = Path(path)
    if not path.is_file():
        raise TrackingError(f"video file {path} does not exist")
    capture = cv2.VideoCapture(str(path))
    try:
        if not capture.isOpened():
            raise TrackingError(f"video file {path} cannot be opened as a video")
        while True:
            ok, frame = capture.read()
            if not ok:
                return
            yield cv2.cvtColor(frame, cv2.COLOR_BGR2RGB)
    finally:
        capture.release()


def video_rate(path: str | Path) -> float:
    """Frames per second of the video at `path` (0 if the file does not say)."""
    capture = cv2.VideoCapture(str(path))
    try:
        return float(capture.get(cv2.CAP_PROP_FPS) or 0.0)
    finally:
        capture.release()


def track_video(path: str | Path, tracker: BallTracker) -> TrackedVideo:
    """Track the ball in every frame of a video; its final state is the last frame's.

    Frames without a ball (e.g. the arm passing over it) are skipped and counted; a video
    without frames, or whose last frame shows no ball, is a TrackingError.
    """
    rate = video_rate(path)
    states, times, frames, missing = [], [], 0, 0
    last_error: TrackingError | None = None
    for index, frame in enumerate(read_video(path)):
        frames += 1
        try:
            states.append(tracker.track(frame))
        except TrackingError as exc:
            missing += 1
            last_error = exc
            continue
        else:
            last_error = None
        times.append(index / rate if rate > 0 else float(index))
    if frames == 0:
        raise TrackingError(f"video file {path} holds no frame that can be decoded")
    if last_error is not None:
        raise TrackingError(f"the last frame of video {path} shows no ball: {last_error}")
    return TrackedVideo(np.array(states), np.array(times), frames, missing)
