"""Starting points for the solvability tests' searches: the solutions the shipped dataset holds
for the training instances most like a sampled one.

A search from scratch spends most of its rollouts finding the basin of a solution (a rope
rollout takes a third of a second, and one rope-swing instance took 205 rollouts); started from
a similar instance's theta* it refines within a few. The tests check what the search finds the
same way either way: a policy whose rollout reaches the goal within the tolerance.
"""

from __future__ import annotations

import numpy as np

from icpi.data.dataset import load_for
from icpi.tasks.base import Task, TaskInstance


def _features(instance: TaskInstance) -> np.ndarray:
    """The task an instance poses (hidden parameters, then goal) as one vector."""
    return np.array(list(instance.task_parameters().values()), dtype=float)


_TRAINING: dict[tuple[str, str], tuple[np.ndarray, np.ndarray, np.ndarray]] = {}


def _training(task: Task) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per training instance of the shipped dataset (loaded once per task and version): its
    features scaled by their spread over the instances, and its theta*; and the scale."""
    key = (task.name, task.version)
    if key not in _TRAINING:
        dataset = load_for(task.name, task.version)
        seeds, first = np.unique(dataset.instance_seed, return_index=True)
        features = np.array([_features(task.sample(int(seed))) for seed in seeds])
        spread = features.std(axis=0)
        scale = np.where(spread > 0, spread, 1.0)
        _TRAINING[key] = (features / scale, dataset.theta_star[first], scale)
    return _TRAINING[key]


def nearest_solutions(task: Task, instance: TaskInstance, k: int = 3) -> list[np.ndarray]:
    """theta* of the `k` training instances nearest to `instance` in hidden parameters and goal."""
    features, theta_star, scale = _training(task)
    distance = np.linalg.norm(features - _features(instance) / scale, axis=1)
    return [theta_star[j] for j in np.argsort(distance, kind="stable")[:k]]
