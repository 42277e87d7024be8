"""Build a policy-improvement dataset by brute force (paper Sec. 4.4).

For each training instance tau_j (seeds ``first_seed, first_seed + 1, ...``, disjoint from the
held-out test seeds ``[0, TRAINING_SEED_START)`` that the benchmark uses):

1. theta*_j = brute-force search over the policy bounds (`icpi.data.search.brute_force`: a
   coarse grid refined locally, first in the box 5 % inside the bounds, so that theta* lies
   away from the bounds wherever a solution does);
2. draw `samples_per_instance` policies near theta*_j: theta = theta* + eta * w * z with
   z ~ N(0, I), w = theta_max - theta_min and a per-sample scale eta drawn log-uniformly in
   [NEAR_SCALE_MIN, NEAR_SCALE_MAX], clipped to the bounds. The spread of scales gives labels
   both for fine corrections and for the large first corrections a run starts with;
3. roll each theta out and label it delta_theta = theta* - theta (theta as executed).

A sample whose rollout fails (SimulationError) is redrawn, up to a bounded number of times,
and counted in the dataset's meta; so is an instance whose theta* misses the goal by more
than SOLVED_TOL_M.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from icpi.data.dataset import ExampleRows, ImprovementDataset
from icpi.data.search import brute_force, on_bound, search_settings
from icpi.errors import InputError
from icpi.tasks import numerics
from icpi.tasks.base import TRAINING_SEED_START as TRAINING_SEED_START  # re-exported
from icpi.tasks.base import PolicySpace, Rollout, SimulationError, Task

NEAR_SCALE_MIN = 0.02
NEAR_SCALE_MAX = 0.30
SOLVED_TOL_M = 0.01
MAX_REDRAWS = 20


def theta_star_on_bound(theta_star: np.ndarray, space: PolicySpace) -> dict[str, int]:
    """How many distinct theta* (rows of `theta_star`) there are and how many of them sit on a
    bound (within 0.1 % of a parameter's range, `search.on_bound`)."""
    distinct = np.unique(np.asarray(theta_star, dtype=float), axis=0)
    return {
        "distinct": len(distinct),
        "on_bound": int(sum(on_bound(t, space) for t in distinct)),
    }


@dataclass
class InstanceExamples:
    """One training instance of a brute-force build: theta*, its cost, the rollouts of the
    policies drawn near it and what the search took."""

    seed: int
    theta_star: np.ndarray
    star_cost: float
    rollouts: list[Rollout]
    search_rollouts: int
    failed_rollouts: int


def build_instance(task: Task, seed: int, samples_per_instance: int) -> InstanceExamples:
    """Steps 1-3 of the module docstring for the training instance `seed`; deterministic (a
    build in worker processes, ``icpi dataset build --workers N``, runs its instances through
    here too)."""
    space = task.space
    instance = task.sample(seed)
    found = brute_force(instance)
    theta_star = np.asarray(found.theta, dtype=float)
    rng = np.random.default_rng([seed, 7])
    rollouts: list[Rollout] = []
    failed = redraws = 0
    while len(rollouts) < samples_per_instance:
        eta = np.exp(rng.uniform(np.log(NEAR_SCALE_MIN), np.log(NEAR_SCALE_MAX)))
        theta = np.clip(
            theta_star + eta * space.width * rng.standard_normal(space.dim),
            space.low,
            space.high,
        )
        try:
            rollouts.append(instance.rollout(theta))
        except SimulationError:
            failed += 1
            redraws += 1
            if redraws > MAX_REDRAWS:
                raise
    return InstanceExamples(seed, theta_star, float(found.cost), rollouts, found.n_rollouts,
                            failed)  # fmt: skip


def check_build(n_instances: int, samples_per_instance: int, first_seed: int) -> None:
    """Refuse counts below 1 and training seeds among the held-out ones."""
    if n_instances < 1 or samples_per_instance < 1:
        raise InputError(
            f"n_instances and samples_per_instance must be >= 1, got {n_instances}, "
            f"{samples_per_instance}"
        )
    if first_seed < TRAINING_SEED_START:
        raise InputError(
            f"training seeds must start at or above {TRAINING_SEED_START} (seeds below are "
            f"held-out test instances), got first_seed={first_seed}"
        )


def assemble(
    task: Task,
    instances: list[InstanceExamples],
    *,
    samples_per_instance: int,
    first_seed: int,
    elapsed: float,
) -> ImprovementDataset:
    """The dataset of built training instances (in seed order), with the build's meta."""
    instances = sorted(instances, key=lambda built: built.seed)
    rows = ExampleRows()
    for built in instances:
        for rollout in built.rollouts:
            rows.add(rollout, built.theta_star, built.seed)
    star = np.asarray([built.star_cost for built in instances])
    stars = np.asarray([built.theta_star for built in instances])
    meta = {
        "builder": "icpi.data.build.build_dataset",
        "settings": {
            "n_instances": len(instances),
            "samples_per_instance": samples_per_instance,
            "first_seed": first_seed,
            "near_scale": [NEAR_SCALE_MIN, NEAR_SCALE_MAX],
            "max_redraws": MAX_REDRAWS,
            "search": search_settings(),
        },
        "stats": {
            "theta_star_cost_m": {"max": float(star.max()), "mean": float(star.mean())},
            "unsolved_instances": int(np.sum(star > SOLVED_TOL_M)),
            "theta_star_on_bound": theta_star_on_bound(stars, task.space),
            "failed_rollouts": sum(built.failed_rollouts for built in instances),
            "search_rollouts": sum(built.search_rollouts for built in instances),
        },
        "build_seconds": round(elapsed, 1),
        "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        # the numerics that built it: a rebuild elsewhere agrees within the task's tolerance
        # where the search takes the same branches (docs/reproducibility.md)
        "numerics": numerics.fingerprint(),
    }
    return rows.dataset(task.name, task.version, meta)


def build_dataset(
    task: Task,
    *,
    n_instances: int = 30,
    samples_per_instance: int = 10,
    first_seed: int = TRAINING_SEED_START,
    progress: Callable[[int, int], None] | None = None,
) -> ImprovementDataset:
    """Brute-force `n_instances` training instances and label policies sampled near theta*.

    `progress(done, total)` is called after each instance. Deterministic for given arguments.
    """
    check_build(n_instances, samples_per_instance, first_seed)
    started = time.perf_counter()
    built = []
    for j in range(n_instances):
        built.append(build_instance(task, first_seed + j, samples_per_instance))
        if progress is not None:
            progress(j + 1, n_instances)
    return assemble(task, built, samples_per_instance=samples_per_instance,
                    first_seed=first_seed, elapsed=time.perf_counter() - started)  # fmt: skip
