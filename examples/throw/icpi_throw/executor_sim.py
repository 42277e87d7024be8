"""An executor for `throw-gc-real` that simulates: the real-task path without a robot.

    icpi improve --task throw-gc-real --executor "python -m icpi_throw.executor_sim" \
        --goal 7.5 --method random-shooting --iterations 5

It speaks icpi's executor protocol (`icpi.tasks.real.executor`): one JSON request on stdin
({"task": "throw-gc-real", "theta": [angle, speed], "goal": [distance] or null, ...}), one
JSON answer on stdout, {"states": [[x], ...], "times": [t, ...]} (metres from the hand,
seconds from the release; the landing point last), logs on stderr, exit status 0; a request
it cannot execute exits with status 2 (nothing was thrown). A robot's executor does the same
with a real throw. `--drag` and `--wind` are the physics icpi does not know.
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from icpi_throw.throw import flight


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--drag", type=float, default=0.02, help="drag k, 1/m")
    parser.add_argument("--wind", type=float, default=1.5, help="wind along the throw, m/s")
    args = parser.parse_args(argv)
    try:
        request = json.loads(sys.stdin.read())
        theta = np.array([float(v) for v in request["theta"]])
        if theta.shape != (2,) or not np.all(np.isfinite(theta)):
            raise ValueError(f"theta must be 2 finite numbers, got {request['theta']!r}")
    except (json.JSONDecodeError, KeyError, TypeError, ValueError) as exc:
        print(f"executor_sim: not a valid request: {exc}", file=sys.stderr)
        sys.exit(2)
    times, distances = flight(theta, args.drag, args.wind)
    print(f"executor_sim: threw {theta.tolist()}: landed at {distances[-1]:.3f} m", file=sys.stderr)
    print(json.dumps({"states": [[x] for x in distances.tolist()], "times": times.tolist()}))


if __name__ == "__main__":
    main()
