"""Nearest neighbours in a policy-improvement dataset, shared by ICPI, KNN-5 and Lin. KNN-20.

Paper Sec. 4.3: a k-D tree over v = [theta, e], "normalised to have comparable scale along
each dimension". Our choice: each dimension of v is divided by that dimension's standard
deviation over the dataset (population std, ddof 0), so a distance of 1 along any axis is one
typical spread of the data along it; theta (task units, e.g. metres, radians) and e (metres)
then weigh alike. A dimension that does not vary in the dataset (std below 1e-12 of its
largest magnitude, or exactly 0) is left unscaled (divisor 1) rather than divided by zero.
Centring is unnecessary: it does not change distances.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.spatial import cKDTree

from icpi.data.dataset import ImprovementDataset
from icpi.methods.base import MethodError, best_so_far
from icpi.tasks.base import Rollout, Task


def check_dataset(task: Task, dataset: ImprovementDataset | None) -> ImprovementDataset:
    """Refuse a missing dataset or one built for another task, task version or shape."""
    if dataset is None:
        raise MethodError(f"this method needs a policy-improvement dataset for task {task.name!r}")
    if dataset.task != task.name:
        raise MethodError(f"dataset is for task {dataset.task!r}, not {task.name!r}")
    if str(dataset.task_version) != str(task.version):
        raise MethodError(
            f"dataset for {task.name!r} was built with task version {dataset.task_version!r}, "
            f"the task is version {task.version!r}; rebuild it with "
            f"`icpi dataset build --task {task.name}`"
        )
    if len(dataset) == 0:
        raise MethodError(f"dataset for task {task.name!r} has no examples")
    theta = np.asarray(dataset.theta)
    error = np.asarray(dataset.error)
    if theta.ndim != 2 or theta.shape[1] != task.space.dim:
        raise MethodError(
            f"dataset theta has shape {theta.shape}, task {task.name!r} has {task.space.dim} "
            f"parameters {task.space.names}"
        )
    if error.ndim != 2 or error.shape[1] != task.state_dim:
        raise MethodError(
            f"dataset error has shape {error.shape}, task {task.name!r} has a "
            f"{task.state_dim}-dimensional error"
        )
    return dataset


def query_vector(best: Rollout) -> np.ndarray:
    """v^i = [theta^i, e^i] of a rollout (Sec. 4.3)."""
    return np.concatenate([np.asarray(best.theta, float).ravel(), np.asarray(best.error, float)])


class NeighbourIndex:
    """A k-D tree over the dataset's normalised [theta, e]; built once, then read only."""

    def __init__(self, dataset: ImprovementDataset) -> None:
        inputs = np.asarray(dataset.inputs, dtype=float)
        if inputs.ndim != 2 or len(inputs) == 0:
            raise MethodError(
                f"dataset inputs must be a non-empty (N, d + 2) array: {inputs.shape}"
            )
        std = inputs.std(axis=0)
        magnitude = np.abs(inputs).max(axis=0)
        flat = (std == 0) | (std <= 1e-12 * magnitude)
        #: per-dimension divisor of v (task units of each dimension)
        self.scale = np.where(flat, 1.0, std)
        self.inputs = inputs
        self.labels = np.asarray(dataset.delta, dtype=float)
        self._points = inputs / self.scale
        self._tree = cKDTree(self._points)

    def __len__(self) -> int:
        return len(self.inputs)

    def normalise(self, v: np.ndarray) -> np.ndarray:
        """v in the tree's coordinates (divided by the per-dimension scale)."""
        return np.asarray(v, dtype=float) / self.scale

    def nearest(self, v: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
        """Indices and normalised distances of the min(k, N) nearest examples, nearest first.

        Ties in distance are broken by dataset index (lower first), so the answer does not
        depend on the tree's internals.
        """
        v = np.asarray(v, dtype=float).ravel()
        if v.shape != (self.inputs.shape[1],):
            raise MethodError(
                f"query has {v.size} values, the dataset's keys have {self.inputs.shape[1]}"
            )
        if not np.all(np.isfinite(v)):
            raise MethodError(f"query [theta, e] must be finite, got {v.tolist()}")
        if k < 1:
            raise MethodError(f"k must be at least 1, got {k}")
        k = min(int(k), len(self))
        q = self.normalise(v)
        d_k, _ = self._tree.query(q, k=k)
        # everything as near as the k-th neighbour (with rounding slack), then an exact, stable
        # order: distance first, dataset index second
        radius = float(np.max(d_k)) * (1 + 1e-9) + 1e-12
        candidates = np.array(sorted(self._tree.query_ball_point(q, r=radius)), dtype=int)
        dist = np.linalg.norm(self._points[candidates] - q, axis=1)
        keep = np.lexsort((candidates, dist))[:k]
        return candidates[keep], dist[keep]


def neighbours_of(
    index: NeighbourIndex, history: Sequence[Rollout], k: int
) -> tuple[Rollout, np.ndarray, np.ndarray]:
    """The best rollout so far and its k nearest examples (indices, distances, nearest first)."""
    best = best_so_far(history)
    idx, dist = index.nearest(query_vector(best), k)
    return best, idx, dist
