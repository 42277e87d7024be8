"""How much of the policy box solves each task, and how far theta_0 starts (paper-comparison.md).

    .venv/bin/python benchmarks/policy_box.py --samples 200

For every simulated task: the cost of theta_0 on the held-out instances 0..S-1 (what every
method starts from), and for one policy drawn uniformly from the bounds on each of them, the
share of draws within 1 cm, 5 cm and 10 cm of the goal (pixels: 2, 10, 20 px for a camera task).
Model-free searches (random shooting, Bayes Opt) live off that share: a task where a large part
of the box is near the goal is solved by random draws within a few iterations.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import icpi.tasks
from icpi.errors import SimulationError

TASKS = ("slide", "slide-gc", "rope-swing", "rope-swing-gc")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=200, help="instances (one draw each)")
    parser.add_argument("--task", action="append", help="task (repeat; default: the four)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the uniform draws")
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    print(
        "| task | cost of theta_0, mean (std) | uniform draws within 1 / 5 / 10 cm "
        "| median cost of a draw | failed | seconds |"
    )
    print("|---|---|---|---|---|---|")
    for name in args.task or TASKS:
        task = icpi.tasks.make(name)
        scale = 100.0 if task.cost_unit == "m" else 0.5  # cost units per "cm" of the table
        started = time.perf_counter()
        start_costs, draw_costs, failed = [], [], 0
        for seed in range(args.samples):
            instance = task.sample(seed)
            start_costs.append(instance.rollout(task.theta_0).cost)
            theta = rng.uniform(task.theta_min, task.theta_max)
            try:
                draw_costs.append(instance.rollout(theta).cost)
            except SimulationError:
                failed += 1
        draws = np.asarray(draw_costs) * scale
        shares = " / ".join(f"{np.mean(draws < c):.1%}" for c in (1, 5, 10))
        print(
            f"| {name} | {np.mean(start_costs):.3f} ({np.std(start_costs):.3f}) {task.cost_unit} "
            f"| {shares} | {np.median(draws) / scale:.3f} {task.cost_unit} | {failed} "
            f"| {time.perf_counter() - started:.0f} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
