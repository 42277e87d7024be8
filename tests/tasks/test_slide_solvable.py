"""Every sampled instance of `slide` and `slide-gc` is solvable: brute force gets within 1 cm.

This is what makes the hidden-parameter ranges (slide) and the goal region (slide-gc)
documented in `icpi.tasks.slide` valid. The search starts from the solutions of similar
training instances (tests/solutions.py); tests/data/test_build.py runs it from scratch, as a
dataset build does.
"""

from __future__ import annotations

import numpy as np
import pytest

import icpi.tasks
from icpi.data.search import brute_force
from solutions import nearest_solutions

pytestmark = pytest.mark.slow

N_INSTANCES = 20
TOLERANCE = 0.01  # m


@pytest.mark.parametrize("name", ["slide", "slide-gc"])
def test_every_sampled_instance_is_solvable(name: str) -> None:
    task = icpi.tasks.make(name)
    unsolved = []
    thetas = []
    for seed in range(N_INSTANCES):
        instance = task.sample(seed)
        # started from similar training instances' theta* (tests/solutions.py)
        result = brute_force(instance, tol=TOLERANCE / 2, starts=nearest_solutions(task, instance))
        # the reported solution reproduces (determinism) and lies inside the bounds
        again = instance.rollout(result.theta)
        assert again.cost == result.cost
        assert not again.clipped
        if result.cost >= TOLERANCE:
            unsolved.append((seed, instance.tau, result.cost))
        thetas.append(result.theta)
    assert not unsolved, f"{name}: instances brute force could not solve to 1 cm: {unsolved}"
    # theta* must depend on the hidden task (else there is nothing to learn in context)
    spread = np.ptp(np.array(thetas), axis=0) / task.space.width
    assert np.max(spread) > 0.1, f"{name}: theta* barely varies across instances: {spread}"
