"""Shared MuJoCo helpers of the simulated tasks: scenes, warnings as failures, native rollouts.

Every simulated task follows one template (see `icpi.tasks` and DEVELOPERS.md): its scene is an
MJCF file beside its module, loaded with `load_scene` and edited per instance through
`mujoco.MjSpec`; it steps MuJoCo only through `native_rollout`, which holds the checks every
rollout needs (warnings, the clock, finiteness); it reads states through `StateIndex` and
`sensor_columns`, by name.

docs/simulation.md: MuJoCo silently resets the state after a warning (e.g. a bad
acceleration), so a warning must fail the rollout instead of producing a result; and
`mujoco.rollout` with precomputed open-loop controls is ~5x faster than a Python stepping loop.
`mujoco.rollout` stops stepping at the first warning and repeats the last state to the end of the
buffer, so a rollout is accepted only if no warning counter is set *and* simulated time advanced
by exactly one timestep per step.
"""

from __future__ import annotations

from importlib import resources
from typing import NamedTuple

import mujoco
import numpy as np
from mujoco import rollout as mj_rollout

from icpi.tasks.base import SimulationError

_WARNING_NAMES = {
    int(getattr(mujoco.mjtWarning, name)): name
    for name in dir(mujoco.mjtWarning)
    if name.startswith("mjWARN_")
}

#: the state layout exchanged with `mujoco.rollout`
STATE_SPEC = mujoco.mjtState.mjSTATE_FULLPHYSICS
#: the control layout of `native_rollout`: actuator controls only
CONTROL_SPEC = mujoco.mjtState.mjSTATE_CTRL


def active_warnings(data: mujoco.MjData) -> list[str]:
    """Names and counts of the warnings raised on `data` since its counters were last cleared."""
    return [
        f"{_WARNING_NAMES.get(i, f'warning {i}')} x{int(data.warning[i].number)}"
        for i in range(len(data.warning))
        if data.warning[i].number > 0
    ]


def check_warnings(data: mujoco.MjData, context: str) -> None:
    """Raise SimulationError naming every MuJoCo warning raised on `data`."""
    warnings = active_warnings(data)
    if warnings:
        raise SimulationError(
            f"MuJoCo warning during {context} at t = {data.time:.4f} s: {', '.join(warnings)}; "
            "the simulation went unstable and its result is discarded"
        )


def clear_warnings(data: mujoco.MjData) -> None:
    for i in range(len(data.warning)):
        data.warning[i].number = 0


def load_scene(filename: str, package: str = "icpi.tasks") -> mujoco.MjSpec:
    """The packaged scene `filename` (an MJCF file beside the task modules of `package`; a
    plugin's task names its own package) as an MjSpec.

    Its arm models (``arms/*.xml``) are resolved relative to it, so it also opens as it is in
    MuJoCo's viewer: ``python -m mujoco.viewer --mjcf=src/icpi/tasks/slide.xml``.
    """
    with resources.as_file(resources.files(package) / filename) as path:
        if not path.is_file():
            raise FileNotFoundError(f"task scene {filename!r} is not installed at {path}")
        return mujoco.MjSpec.from_file(str(path))


def mjcf_number(value: float, digits: int) -> float:
    """`value` as an MJCF attribute written with `digits` significant digits reads back.

    Version 1 of the tasks wrote per-instance values (lengths, radius, friction) into MJCF text
    at that precision; the MjSpec edits round them the same way, so outcomes stay bit for bit
    those of the datasets built with version 1.
    """
    return float(f"{value:.{digits}g}")


INTEGRATORS = {
    "Euler": mujoco.mjtIntegrator.mjINT_EULER,
    "RK4": mujoco.mjtIntegrator.mjINT_RK4,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
}


def set_integrator(spec: mujoco.MjSpec, name: str) -> None:
    """Set the integrator of `spec` by its MJCF name (Euler, RK4, implicit, implicitfast)."""
    try:
        spec.option.integrator = INTEGRATORS[name]
    except KeyError:
        raise ValueError(f"unknown integrator {name!r}; known: {', '.join(INTEGRATORS)}") from None


class StateIndex:
    """Columns of named joints in full-physics state vectors (`mj_getState` layout: time, qpos,
    qvel, ...) of one model, e.g. the rows `native_rollout` returns."""

    time = 0

    def __init__(self, model: mujoco.MjModel) -> None:
        self.model = model
        self.nstate = mujoco.mj_stateSize(model, STATE_SPEC)

    def qpos(self, *joints: str) -> np.ndarray:
        """Columns of the qpos coordinates of `joints` (by name), in the order given."""
        return np.concatenate([1 + self._addresses(j, "qpos") for j in joints])

    def qvel(self, *joints: str) -> np.ndarray:
        """Columns of the velocity coordinates (dofs) of `joints` (by name)."""
        return np.concatenate([1 + self.model.nq + self._addresses(j, "dof") for j in joints])

    def _addresses(self, name: str, kind: str) -> np.ndarray:
        joint = self.model.joint(name)
        size = {0: (7, 6), 1: (4, 3), 2: (1, 1), 3: (1, 1)}[int(joint.type[0])]  # free, ball,...
        start = int(joint.qposadr[0] if kind == "qpos" else joint.dofadr[0])
        return start + np.arange(size[0] if kind == "qpos" else size[1])


def sensor_columns(model: mujoco.MjModel, name: str) -> slice:
    """Columns of sensor `name` in the sensor data rows `native_rollout` returns."""
    sensor = model.sensor(name)
    start = int(sensor.adr[0])
    return slice(start, start + int(sensor.dim[0]))


def get_state(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """The full-physics state of `data` (time, qpos, qvel, act, ...)."""
    state = np.empty(mujoco.mj_stateSize(model, STATE_SPEC))
    mujoco.mj_getState(model, data, state, STATE_SPEC)
    return state


class Trajectory(NamedTuple):
    """What `native_rollout` returns, one row per step."""

    #: full-physics state after each step (nstep x nstate)
    states: np.ndarray
    #: sensor data of each step, evaluated before the step's integration (nstep x nsensordata)
    sensors: np.ndarray
    #: qacc_warmstart after the last step (to continue in chunks exactly as one call would)
    warmstart: np.ndarray


def native_rollout(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    initial_state: np.ndarray,
    control: np.ndarray,
    *,
    initial_warmstart: np.ndarray | None = None,
    context: str = "rollout",
) -> Trajectory:
    """Step one trajectory natively with open-loop actuator controls (nstep x nu).

    The one way the tasks step MuJoCo. Raises SimulationError on any MuJoCo warning, a stalled
    clock or a non-finite state or sensor value. Passing the returned warm start to the next
    call continues exactly as a single call would (same steps, same solver warm start).
    """
    control = np.ascontiguousarray(control, dtype=float)
    if control.ndim != 2 or control.shape[1] != model.nu:
        raise ValueError(f"control must be nstep x {model.nu}, got shape {control.shape}")
    nstep = control.shape[0]
    states, sensors = mj_rollout.rollout(
        model,
        data,
        np.asarray(initial_state, dtype=float)[None, :],
        control[None, :, :],
        control_spec=CONTROL_SPEC,
        initial_warmstart=None if initial_warmstart is None else initial_warmstart[None, :],
    )
    states, sensors = states[0], sensors[0]
    # `data` now holds the last step; its warning counters were cleared at the start of the call
    check_warnings(data, context)
    expected = initial_state[0] + model.opt.timestep * np.arange(1, nstep + 1)
    stalled = ~np.isclose(states[:, 0], expected, rtol=0.0, atol=0.25 * model.opt.timestep)
    if np.any(stalled):
        bad = int(np.argmax(stalled))
        raise SimulationError(
            f"{context}: simulation clock stalled or reset at step {bad} "
            f"(t = {states[bad, 0]:.4f} s, expected {expected[bad]:.4f} s): MuJoCo stopped stepping"
        )
    if not (np.all(np.isfinite(states)) and np.all(np.isfinite(sensors))):
        raise SimulationError(f"{context}: non-finite state; the simulation diverged")
    return Trajectory(states, sensors, data.qacc_warmstart.copy())
