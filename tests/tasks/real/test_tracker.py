"""The ball tracker on synthetic frames and videos (the rendered roll-gc sweep is in
test_roll.py): sub-pixel centres, distractors, missing balls, videos."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from icpi.errors import InputError
from icpi.tasks.real.tracker import BallTracker, TrackingError, track_video

CLOTH = (20, 110, 50)  # RGB
SHIFT = 4  # cv2 drawing with 1/16 pixel precision


def frame_with_ball(u: float, v: float, radius: float = 7.0, size=(160, 120)) -> np.ndarray:
    """A green frame with an anti-aliased white disc centred at (u, v) pixels."""
    width, height = size
    frame = np.empty((height, width, 3), dtype=np.uint8)
    frame[:] = CLOTH
    scale = 1 << SHIFT
    # cv2's sub-pixel drawing takes the centre in 1/16 px with pixel centres at integers
    cv2.circle(
        frame,
        (int(round(u * scale)), int(round(v * scale))),
        int(round(radius * scale)),
        (240, 240, 235),
        thickness=-1,
        lineType=cv2.LINE_AA,
        shift=SHIFT,
    )
    return frame


@pytest.mark.parametrize("offset", [(0.0, 0.0), (0.25, 0.5), (0.4, 0.85), (0.75, 0.1)])
def test_sub_pixel_centre_of_an_anti_aliased_ball(offset: tuple[float, float]) -> None:
    u, v = 70.0 + offset[0], 50.0 + offset[1]
    found = BallTracker().track(frame_with_ball(u, v))
    np.testing.assert_allclose(found, [u, v], atol=0.1)


def test_elongated_white_distractor_is_not_the_ball() -> None:
    frame = frame_with_ball(120.3, 80.6)
    # a white arm link: a long bar, larger than any ball
    cv2.rectangle(frame, (5, 10), (90, 30), (230, 230, 235), thickness=-1)
    found = BallTracker().track(frame)
    np.testing.assert_allclose(found, [120.3, 80.6], atol=0.1)


def test_region_of_interest_masks_the_rest() -> None:
    frame = frame_with_ball(30.0, 30.0, radius=9.0)
    cv2.circle(frame, (120, 90), 7, (240, 240, 240), thickness=-1)  # the ball to find
    tracker = BallTracker(roi=(80, 60, 159, 119))
    np.testing.assert_allclose(tracker.track(frame), [120.0, 90.0], atol=0.1)


def test_no_ball_names_what_was_seen() -> None:
    frame = np.empty((120, 160, 3), dtype=np.uint8)
    frame[:] = CLOTH
    with pytest.raises(TrackingError, match=r"no ball in the 160x120 frame.*blobs seen: none"):
        BallTracker().track(frame)
    cv2.rectangle(frame, (5, 10), (150, 30), (230, 230, 235), thickness=-1)
    with pytest.raises(TrackingError, match=r"blobs seen: 3066 px at"):
        BallTracker().track(frame)


def test_bad_frames_and_settings_are_refused() -> None:
    with pytest.raises(InputError, match="height x width x 3 uint8"):
        BallTracker().track(np.zeros((10, 10), dtype=np.uint8))
    with pytest.raises(InputError, match="height x width x 3 uint8"):
        BallTracker().track(np.zeros((10, 10, 3), dtype=float))
    with pytest.raises(InputError, match="ramp"):
        BallTracker(ramp=(200, 100))
    with pytest.raises(InputError, match="min_area"):
        BallTracker(min_area=0)


def write_video(path: Path, frames: list[np.ndarray], fps: float = 20.0) -> Path:
    height, width = frames[0].shape[:2]
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"FFV1"), fps, (width, height))
    assert writer.isOpened()
    for frame in frames:
        writer.write(cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
    writer.release()
    return path


def test_video_is_tracked_frame_by_frame(tmp_path: Path) -> None:
    path_px = [(20.0 + 10 * k + 0.3, 60.0 - 2 * k) for k in range(8)]
    frames = [frame_with_ball(u, v) for u, v in path_px]
    # the arm hides the ball in one frame: it is skipped, not a failure
    frames[3][:] = CLOTH
    video = track_video(write_video(tmp_path / "roll.avi", frames), BallTracker())
    assert video.frames == 8 and video.missing == 1
    expected = [p for k, p in enumerate(path_px) if k != 3]
    np.testing.assert_allclose(video.states, expected, atol=0.15)
    np.testing.assert_allclose(video.times, [k / 20.0 for k in range(8) if k != 3])


def test_video_whose_last_frame_has_no_ball_is_an_error(tmp_path: Path) -> None:
    frames = [frame_with_ball(40.0, 40.0), np.full((120, 160, 3), CLOTH, dtype=np.uint8)]
    with pytest.raises(TrackingError, match="the last frame of video .* shows no ball"):
        track_video(write_video(tmp_path / "lost.avi", frames), BallTracker())


def test_unreadable_videos_are_errors(tmp_path: Path) -> None:
    with pytest.raises(TrackingError, match="does not exist"):
        track_video(tmp_path / "missing.mp4", BallTracker())
    junk = tmp_path / "junk.mp4"
    junk.write_bytes(b"not a video at all")
    with pytest.raises(TrackingError, match="cannot be opened|holds no frame"):
        track_video(junk, BallTracker())
