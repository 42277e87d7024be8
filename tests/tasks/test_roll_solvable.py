"""Every sampled goal of `roll-gc` is reachable within the bounds: brute force gets within
2 px (~8 mm on the table) without a cushion bounce. This is what makes the goal rectangle
documented in `icpi.tasks.roll` valid."""

from __future__ import annotations

import numpy as np
import pytest

import icpi.tasks
from icpi.data.search import brute_force
from solutions import nearest_solutions

pytestmark = pytest.mark.slow

N_INSTANCES = 8
TOLERANCE = 2.0  # px


def test_every_sampled_goal_is_reachable() -> None:
    task = icpi.tasks.make("roll-gc")
    unsolved, thetas = [], []
    for seed in range(N_INSTANCES):
        instance = task.sample(seed)
        # started from similar training instances' theta* (tests/solutions.py)
        result = brute_force(instance, tol=TOLERANCE / 2, starts=nearest_solutions(task, instance))
        again = instance.rollout(result.theta)
        assert again.cost == result.cost and not again.clipped
        if result.cost >= TOLERANCE or again.info["cushion_contact"]:
            unsolved.append((seed, instance.goal.round(1).tolist(), round(result.cost, 2)))
        thetas.append(result.theta)
    assert not unsolved, f"goals brute force could not reach to {TOLERANCE} px: {unsolved}"
    spread = np.ptp(np.array(thetas), axis=0) / task.space.width
    assert np.max(spread) > 0.1, f"theta* barely varies across goals: {spread}"
