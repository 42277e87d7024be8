"""An executor that simulates: `roll-gc-real`'s hardware path without hardware.

    icpi improve --task roll-gc-real --executor "python -m icpi.tasks.real.executor_sim" ...
    icpi improve --task roll-gc-real \
        --executor "python -m icpi.tasks.real.executor_sim --video runs/v"

It speaks the executor protocol of `icpi.tasks.real.executor`: it reads one JSON request from
stdin, executes theta on the simulated twin `roll-gc` (rendering and tracking the ball as that
task does) and prints ``{"states": [[u, v], ...]}``; with ``--video DIR`` it instead writes the
top camera's view of the rollout as a lossless video (FFV1 in .avi, ``--fps`` frames per
second, the rest frame last) into DIR and prints ``{"video": PATH}``, so that icpi tracks the
ball in the video itself. Logs go to stderr; a request it cannot execute exits with status 2.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np


def fail(message: str) -> None:
    print(f"executor_sim: {message}", file=sys.stderr)
    sys.exit(2)


def write_video(scene: object, full: np.ndarray, path: Path, fps: float) -> int:
    """Frames of the `top` camera at `fps` through the rollout, and its rest frame."""
    import cv2

    times = full[:, 0] - full[0, 0]
    rows = np.searchsorted(times, np.arange(0.0, times[-1], 1.0 / fps) - 1e-9)
    rows = [*sorted(set(int(r) for r in rows if r < len(full) - 1)), len(full) - 1]
    width, height = scene.camera.image_size
    path.parent.mkdir(parents=True, exist_ok=True)
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"FFV1"), fps, (width, height))
    if not writer.isOpened():
        fail(f"cannot write video {path}")
    for row in rows:
        writer.write(cv2.cvtColor(scene.frame(full[row]), cv2.COLOR_RGB2BGR))
    writer.release()
    return len(rows)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--video", type=Path, default=None, help="write a video into this folder")
    parser.add_argument("--fps", type=float, default=10.0, help="video frames per second")
    args = parser.parse_args(argv)
    try:
        request = json.loads(sys.stdin.read())
        theta = [float(v) for v in request["theta"]]
        goal = request.get("goal")
    except (json.JSONDecodeError, KeyError, TypeError, ValueError) as exc:
        fail(f"not a valid request: {exc}")
    import icpi.tasks
    from icpi.errors import IcpiError

    task = icpi.tasks.make("roll-gc")
    started = time.perf_counter()
    try:
        instance = task.instance(goal)
        if args.video is None:
            rollout = instance.rollout(theta)
            reply: dict = {"states": rollout.states.tolist()}
        else:
            angle, distance, duration = task.space.check(theta)[1]
            scene = task.simulation()
            result = scene.strike(float(angle), float(distance), float(duration))
            stamp = time.strftime("%Y%m%d-%H%M%S")
            path = args.video / f"roll-{stamp}-{time.perf_counter_ns() % 10**9:09d}.avi"
            frames = write_video(scene, result.full, path, args.fps)
            reply = {"video": str(path), "info": {"frames": frames}}
    except IcpiError as exc:
        fail(f"{type(exc).__name__}: {exc}")
    print(
        f"executor_sim: executed {theta} in {time.perf_counter() - started:.2f} s", file=sys.stderr
    )
    print(json.dumps(reply))


if __name__ == "__main__":
    main()
