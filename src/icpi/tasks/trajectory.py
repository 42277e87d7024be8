"""The strike path of the arm tasks (paper Sec. 3.1.1): the policy space and its start, the
timing of the tool's straight push, and the joint reference the servos follow along it.

`slide`, `slide-gc` and `roll-gc` (and `roll-gc-real`) share it: theta = (angle rad, distance
m, duration s), the tool's contact point moving from its start along `angle` by `distance` in
`duration` on the paper's straight line, with both velocity steps softened over
`CORNER_BLEND` (`path_timing`). Each task plans the line through IK at `IK_KNOTS` points into a
cubic spline q(s) (its own scene and tool), and `joint_reference` turns that spline into the
per-step position + velocity references of the joint servos.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline

from icpi.tasks.arms import panda
from icpi.tasks.base import PolicySpace, SimulationError

#: theta = (angle, distance, duration): the paper's bounds (Sec. 3.1.1)
POLICY_SPACE = PolicySpace(
    names=("angle", "distance", "duration"),
    units=("rad", "m", "s"),
    low=np.array([-0.464, 0.112, 0.5]),
    high=np.array([0.464, 0.35, 5.0]),
)
#: the start of every method: the middle of the bounds
THETA_0 = (POLICY_SPACE.low + POLICY_SPACE.high) / 2
#: IK solutions along the path parameter s in [0, 1], splined into q(s)
IK_KNOTS = 41
#: the splined tool path must stay this close to the paper's line, m
PATH_TOLERANCE = 1e-3
#: moving-average width that softens the velocity steps of the linear push, s (`path_timing`)
CORNER_BLEND = 0.06
#: the joint reference runs this long past the push (the rollout's first chunk of hold), s
REFERENCE_MARGIN = 1.0


def path_timing(t: np.ndarray, duration: float) -> tuple[np.ndarray, np.ndarray]:
    """Path parameter s(t) in [0, 1] and ds/dt (1/s) of the push at times t (s).

    The paper's linear interpolation s = t / theta_t (Sec. 3.1.1), with its two velocity steps
    softened by a moving average over `CORNER_BLEND` s: s(t) = mean of clip(tau / theta_t, 0, 1)
    over tau in [t - CORNER_BLEND, t]. The tool moves at exactly theta_d / theta_t between the
    blends, over exactly theta_d, and the acceleration stays bounded (<= 11.7 m/s^2 at the
    fastest push, inside the Panda's 13 m/s^2 Cartesian limit). An infinite deceleration made
    the tool tip whip into the puck at the stop, a kick that changed by 14 % when the timestep
    was doubled.
    """
    t = np.asarray(t, dtype=float)
    tb = CORNER_BLEND

    def integral(x: np.ndarray) -> np.ndarray:
        # integral of clip(tau / duration, 0, 1) from 0 to x
        x = np.maximum(x, 0.0)
        return np.where(x <= duration, x**2 / (2 * duration), x - duration / 2)

    def linear(x: np.ndarray) -> np.ndarray:
        return np.clip(x / duration, 0.0, 1.0)

    s = (integral(t) - integral(t - tb)) / tb
    sdot = (linear(t) - linear(t - tb)) / tb
    return np.clip(s, 0.0, 1.0), sdot


@dataclass(frozen=True)
class JointReference:
    """What the joint servos follow during a push along a splined tool path (paper Sec.
    3.1.1): the reference of each step until `n_first`, and the hold after it."""

    #: joint positions aimed at after steps 1 .. n_first, rad
    q_ref: np.ndarray
    #: per step [q_ref, qdot_ref] (rad, rad/s), the servos' control
    control: np.ndarray
    #: the control once the path has ended: its last posture, at rest
    hold: np.ndarray
    #: the push with its stop blend, s, and in steps
    motion_time: float
    n_push: int
    #: the largest joint speed along the path over the Panda's limit (1 = at the limit)
    max_speed_ratio: float


def joint_reference(
    spline: CubicSpline, path_error: float, angle: float, distance: float, duration: float,
    dt: float,
) -> JointReference:  # fmt: skip
    """The reference of a push that follows `spline` (q(s), s in [0, 1]) with `path_timing`
    over `duration` s, at timestep `dt` s; refuses a path further than `PATH_TOLERANCE` from
    its line (the planner could not trace it)."""
    if path_error > PATH_TOLERANCE:
        raise SimulationError(
            f"the splined tool path deviates {path_error * 1e3:.2f} mm from the line "
            f"(tolerance {PATH_TOLERANCE * 1e3:.1f} mm) for angle {angle} rad, "
            f"distance {distance} m"
        )
    dspline = spline.derivative()
    motion_time = duration + CORNER_BLEND
    n_push = int(np.ceil(motion_time / dt))
    n_first = n_push + int(round(REFERENCE_MARGIN / dt))
    # the control of step k acts over [k dt, (k+1) dt]: aim at the reference at (k+1) dt
    t_ref = dt * np.arange(1, n_first + 1)
    s_ref, sdot_ref = path_timing(t_ref, duration)
    q_ref = spline(s_ref)
    qdot_ref = dspline(s_ref) * sdot_ref[:, None]
    return JointReference(
        q_ref=q_ref,
        control=np.hstack([q_ref, qdot_ref]),
        hold=np.concatenate([spline(1.0), np.zeros(7)]),
        motion_time=motion_time,
        n_push=n_push,
        max_speed_ratio=float(
            np.max(np.abs(dspline(np.linspace(0, 1, 101))) / duration / panda.QDOT_MAX)
        ),
    )


def tracking_error(q_actual: np.ndarray, q_ref: np.ndarray) -> float:
    """max |q - q_ref| (rad) over the push's steps (none: 0)."""
    return float(np.max(np.abs(q_actual - q_ref[: len(q_actual)]))) if len(q_actual) else 0.0
