"""Time roll-gc rollouts: simulation vs rendering + tracking, final frame only vs trajectory.

    taskset -c 0 env LP_NUM_THREADS=1 .venv/bin/python benchmarks/roll_speed.py

(one core: `taskset` pins the process, LP_NUM_THREADS=1 keeps Mesa's software rasteriser to
one thread). For each tracking rate it runs the same policies on one instance and prints the
median wall time of a rollout and of its parts; the first rollout (compiling the scene,
creating the renderer, tracking s_0) is timed separately.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from icpi.tasks import roll


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rollouts", type=int, default=12)
    parser.add_argument("--rates", type=float, nargs="+", default=[0.0, 2.0, 10.0])
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    space = roll.POLICY_SPACE
    thetas = rng.uniform(space.low, space.high, size=(args.rollouts, space.dim))
    print(
        f"{'track rate':>10} {'first s':>8} {'rollout s':>10} {'sim s':>7} {'track s':>8} "
        f"{'frames':>7} {'sim steps':>9}"
    )
    for rate in args.rates:
        task = roll.RollGoalTask(roll.SimOptions(track_rate=rate))
        instance = task.sample(0)
        started = time.perf_counter()
        instance.rollout(task.theta_0)
        first = time.perf_counter() - started
        infos = [instance.rollout(theta).info for theta in thetas]
        med = {
            k: float(np.median([i[k] for i in infos]))
            for k in ("wall_time_s", "sim_wall_s", "track_wall_s", "frames_tracked", "sim_steps")
        }
        label = "final" if rate == 0 else f"{rate:g} Hz"
        print(
            f"{label:>10} {first:8.2f} {med['wall_time_s']:10.3f} {med['sim_wall_s']:7.3f} "
            f"{med['track_wall_s']:8.3f} {med['frames_tracked']:7.0f} {med['sim_steps']:9.0f}"
        )


if __name__ == "__main__":
    main()
