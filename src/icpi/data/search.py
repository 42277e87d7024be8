"""Brute-force search for theta* = argmin_theta C_tau (paper Eq. 1), task-agnostic.

Paper Sec. 4.4: the training data's labels Delta theta = theta* - theta need a solution theta*
per training task, found for the simulated tasks by brute force. The same search decides
whether a sampled instance is solvable (tests).

Scheme:
1. Coarse grid: `grid_points` evenly spaced values per parameter over the policy bounds
   (endpoints included), every combination rolled out (grid_points ** dim rollouts). The
   default, 3, is odd so the middle of the bounds is on the grid: for the slide tasks that is
   the straight push (angle 0), which an even grid misses, and Gauss-Newton cannot climb back
   from an off-centre hit (the reach falls 30 % within 0.12 rad of it).
2. Refinement: projected Gauss-Newton on the rollout's error vector e = s_t - tau_g
   (Sec. 4.2; cost = ||e||) in bound-normalised coordinates, with central-difference
   Jacobians (step `fd_step` of each parameter's range, 2 dim rollouts) and a backtracking line
   search, started from each of the `refine` best grid points in turn, at most
   `max_rollouts_per_start` rollouts each. Gauss-Newton on e uses the direction of the miss,
   which a derivative-free simplex on ||e|| spends many rollouts rediscovering (Nelder-Mead
   was tried: it stalled at 2-3 cm on most slide instances with 240 rollouts), and scipy's
   `least_squares` stalled at the duration bound (its trust region collapsed).
3. If no rollout reached `tol` yet, repeat 1-2 once on the grid of 2 * grid_points - 1
   points per parameter (it contains the coarse grid, whose rollouts are not repeated):
   multimodal costs such as rope-swing's can hide the solution's basin from a 3-point grid
   (seen: 4.1 cm after the coarse pass, 2 mm after the finer one, on a rope-swing instance).
4. Stop as soon as any rollout has cost < `tol` (task cost units, e.g. metres); otherwise
   return the best rollout seen.

Solutions away from the bounds first (issue: the rope tasks' goals are reached by many theta,
and a search that starts on the box's corners stops at the first solution, often on a bound:
13 of 29 rope-swing theta* before this rule). Steps 1-3 run twice: first in the inner box
that keeps a `margin` (fraction of each parameter's range, default 5 %) from every bound
(grid ``linspace(margin, 1 - margin, points)``, Gauss-Newton projected onto that box); only if
that pass reaches no solution within `tol` do they run on the whole box, as before (rollouts
already made are not repeated). So a solution within the same tolerance at least `margin`
inside every bound is returned whenever the inner pass finds one, and a goal reachable only at
a bound is still solved. The rule costs nothing extra where the inner pass succeeds, and at
most the inner pass's rollouts (the same budget as a whole-box pass) where it fails;
``margin=0`` gives the whole-box search alone.

A rollout that fails with SimulationError counts as a rollout with infinite cost (and is
counted in `failures`); any other error propagates.
"""

from __future__ import annotations

import inspect
import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from icpi.tasks.base import PolicySpace, Rollout, SimulationError, TaskInstance


@dataclass(frozen=True)
class SearchResult:
    """The best policy found for one instance and what it took."""

    theta: np.ndarray
    cost: float
    n_rollouts: int
    #: rollouts that raised SimulationError (scored as infinite cost)
    failures: int = 0
    #: whether `cost` < the requested tolerance
    solved: bool = False
    #: the rollout of `theta`
    rollout: Rollout | None = None


class _Solved(Exception):
    """Raised inside the objective to stop the optimiser once the tolerance is met."""


#: a parameter within this fraction of its range of a bound is "on the bound" (`on_bound`)
BOUND_TOL = 1e-3


def on_bound(theta: np.ndarray, space: PolicySpace, rel: float = BOUND_TOL) -> bool:
    """Whether any parameter of `theta` is within `rel` of its range from a bound."""
    theta = np.asarray(theta, dtype=float)
    near = rel * space.width
    return bool(np.any((theta - space.low <= near) | (space.high - theta <= near)))


def margin(theta: np.ndarray, space: PolicySpace) -> float:
    """The smallest distance of `theta` to a bound, as a fraction of that parameter's range."""
    x = (np.asarray(theta, dtype=float) - space.low) / space.width
    return float(np.min(np.minimum(x, 1.0 - x)))


class _Evaluator:
    def __init__(self, instance: TaskInstance, tol: float) -> None:
        self.instance = instance
        self.space = instance.task.space
        self.tol = tol
        self.n = 0
        self.failures = 0
        self.best_cost = np.inf
        self.best_theta: np.ndarray | None = None
        self.best_rollout: Rollout | None = None
        self.error_size = 0
        #: rollouts by executed-theta, so a point visited twice is simulated once
        self.seen: dict[tuple[float, ...], Rollout | None] = {}

    def theta(self, x: np.ndarray) -> np.ndarray:
        """Policy from bound-normalised coordinates x in [0, 1]^dim."""
        return self.space.low + np.clip(x, 0.0, 1.0) * self.space.width

    def rollout(self, x: np.ndarray) -> Rollout | None:
        theta = self.theta(np.asarray(x, dtype=float))
        key = tuple(theta.tolist())
        if key in self.seen:
            return self.seen[key]
        self.n += 1
        try:
            result = self.instance.rollout(theta)
        except SimulationError:
            self.failures += 1
            self.seen[key] = None
            return None
        self.seen[key] = result
        if result.cost < self.best_cost:
            self.best_cost = result.cost
            self.best_theta = result.theta.copy()
            self.best_rollout = result
        if result.cost < self.tol:
            raise _Solved
        return result

    def cost(self, x: np.ndarray) -> float:
        result = self.rollout(x)
        return np.inf if result is None else result.cost

    def error(self, x: np.ndarray) -> np.ndarray:
        result = self.rollout(x)
        if result is None:
            # a failed rollout inside the refinement: a large, finite residual (the line
            # search then backs off from it)
            size = self.error_size or self.instance.task.state_dim
            return np.full(size, 1e3)
        error = np.asarray(result.error, dtype=float).reshape(-1)
        self.error_size = error.size
        return error


def _gauss_newton(
    ev: _Evaluator, x0: np.ndarray, budget: int, fd_step: float, lo: float, hi: float
) -> None:
    """Projected Gauss-Newton on the error vector in [lo, hi]^dim, within `budget` rollouts.

    Central-difference Jacobian (one-sided at a bound), minimum-norm least-squares step
    (the slide tasks have more parameters than error components), bounds handled by freezing
    the parameters the step would push out, backtracking line search (halving, 4 tries).
    """
    stop = ev.n + budget
    dim = x0.size
    x = np.asarray(x0, dtype=float).copy()
    e = ev.error(x)
    c = float(np.linalg.norm(e))
    while ev.n + 2 * dim + 1 <= stop:
        jac = np.empty((e.size, dim))
        for i in range(dim):
            # central differences (one-sided at a bound): a forward difference across a kink
            # of a symmetric task (e.g. |angle| at a straight push) invents a slope
            a, b = max(x[i] - fd_step, lo), min(x[i] + fd_step, hi)
            xl, xh = x.copy(), x.copy()
            xl[i], xh[i] = a, b
            el = e if a == x[i] else ev.error(xl)
            eh = e if b == x[i] else ev.error(xh)
            jac[:, i] = (eh - el) / (b - a)
        free = np.ones(dim, dtype=bool)
        step = np.zeros(dim)
        for _ in range(dim):
            step = np.zeros(dim)
            step[free] = -np.linalg.lstsq(jac[:, free], e, rcond=None)[0]
            out = ((x <= lo) & (step < 0.0)) | ((x >= hi) & (step > 0.0))
            if not np.any(out):
                break
            free &= ~out
            if not np.any(free):
                return
        # a trust cap: at most half the normalised range per iteration
        big = np.max(np.abs(step))
        if big > 0.5:
            step *= 0.5 / big
        t = 1.0
        for _ in range(4):
            if ev.n >= stop:
                return
            xn = np.clip(x + t * step, lo, hi)
            en = ev.error(xn)
            cn = float(np.linalg.norm(en))
            if cn < c:
                x, e, c = xn, en, cn
                break
            t *= 0.5
        else:
            return


def brute_force(
    instance: TaskInstance,
    *,
    starts: Sequence[np.ndarray] = (),
    grid_points: int = 3,
    refine: int = 3,
    tol: float = 0.005,
    max_rollouts_per_start: int = 60,
    fd_step: float = 0.01,
    margin: float = 0.05,
) -> SearchResult:
    """Search theta* for `instance`: coarse grid, then Gauss-Newton refinement, first in the
    box `margin` (fraction of each range) inside the bounds, then in the whole box.

    `tol` is in the task's cost units (metres for the slide tasks). See the module docstring.
    `starts` are policies tried before the grid (e.g. the solutions of similar instances):
    each is moved into the inner box and refined there as a grid point would be; without them
    the search is the one the module docstring describes.
    """
    if grid_points < 2:
        raise ValueError(f"grid_points must be >= 2, got {grid_points}")
    if refine < 0:
        raise ValueError(f"refine must be >= 0, got {refine}")
    if not 0.0 <= margin < 0.5:
        raise ValueError(f"margin must be in [0, 0.5) (a fraction of each range), got {margin}")
    space = instance.task.space
    dim = space.dim
    starts = [np.asarray(theta, dtype=float) for theta in starts]
    for i, theta in enumerate(starts):
        if theta.shape != (dim,) or not np.all(np.isfinite(theta)):
            raise ValueError(f"starts[{i}] must be {dim} finite numbers, got {theta.tolist()}")
    ev = _Evaluator(instance, tol)
    boxes = [(margin, 1.0 - margin), (0.0, 1.0)] if margin > 0 else [(0.0, 1.0)]
    try:
        lo, hi = boxes[0]
        for theta in starts:
            x0 = np.clip((theta - space.low) / space.width, lo, hi)
            _gauss_newton(ev, x0, max_rollouts_per_start, fd_step, lo, hi)
        for lo, hi in boxes:
            for points in (grid_points, 2 * grid_points - 1):
                axis = np.linspace(lo, hi, points)
                scored: list[tuple[float, np.ndarray]] = []
                for point in itertools.product(axis, repeat=dim):
                    x = np.array(point)
                    scored.append((ev.cost(x), x))
                scored.sort(key=lambda item: item[0])
                for _, x0 in scored[:refine]:
                    _gauss_newton(ev, x0, max_rollouts_per_start, fd_step, lo, hi)
    except _Solved:
        pass
    if ev.best_theta is None:
        raise SimulationError(f"every one of {ev.n} rollouts failed on {instance!r}")
    return SearchResult(
        theta=ev.best_theta,
        cost=float(ev.best_cost),
        n_rollouts=ev.n,
        failures=ev.failures,
        solved=bool(ev.best_cost < tol),
        rollout=ev.best_rollout,
    )


def search_settings() -> dict[str, float | int]:
    """`brute_force`'s default settings (what a dataset's meta records about its search;
    `starts`, a call's own policies, is not a setting)."""
    return {
        name: p.default
        for name, p in inspect.signature(brute_force).parameters.items()
        if p.default is not inspect.Parameter.empty and name != "starts"
    }
