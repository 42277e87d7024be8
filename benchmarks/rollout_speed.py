"""Time per rollout of every simulated task on one core, against raw `mj_step` of the same steps.

    .venv/bin/python benchmarks/rollout_speed.py [--rollouts 20] [--tasks slide,slide-gc]

For each task: `instance.rollout(theta)` for distinct random policies of instance 0
(construction and a warm-up excluded; each policy once, so no cache helps). Every simulated
task steps MuJoCo only through `icpi.tasks.sim.native_rollout`; the benchmark records each of
those calls (initial state, warm start, controls) and then replays exactly the same steps
with a Python loop of `mujoco.mj_step` (setting each step's controls), which must reproduce
the rollout's final state bit for bit (checked): the ceiling a rollout can approach. The ratio
rollout / replay is the overhead of everything that is not stepping: planning (IK), control
precomputation, logging and checks.

Also printed, as earlier versions of this benchmark measured it: `mj_step` for the same number
of steps with the model held still at the rollout's final state ("held"). For a task with
contacts that ceiling is lower than the real steps' cost (a resting puck is cheaper to
simulate than a struck, sliding one), so its ratio overstates the overhead.

Times are CPU time of this process (`time.process_time`, the fastest of `--repeats` timings of
each ceiling), not wall time: on a shared machine wall time mostly measures the other
processes. Ratios are sums over the policies, comparable within one run.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import icpi.tasks
from icpi.tasks import sim
from icpi.tasks.base import SimulatedInstance

# MuJoCo picks its OpenGL backend when it is first imported: icpi.tasks must choose a headless
# one (MUJOCO_GL) first, so that this script runs on a machine without a display (importing
# icpi.tasks did; the call says so and keeps the choice)
icpi.tasks.render.configure_gl()
import mujoco  # noqa: E402


class _Recorder:
    """Wraps `sim.native_rollout`, keeping what each call stepped."""

    def __init__(self) -> None:
        self.calls: list[tuple] = []
        self._native = sim.native_rollout

    def __call__(self, model, data, initial_state, control, *, initial_warmstart=None, **kw):
        warm = data.qacc_warmstart.copy() if initial_warmstart is None else initial_warmstart
        result = self._native(
            model, data, initial_state, control, initial_warmstart=initial_warmstart, **kw
        )
        self.calls.append((model, np.array(initial_state), warm.copy(), np.array(control)))
        self.final = result.states[-1].copy()
        return result


def _replay(calls: list[tuple], final: np.ndarray) -> float:
    """CPU seconds of stepping `calls` with mj_step; checks the final state is reproduced."""
    elapsed = 0.0
    state = None
    for model, initial, warm, control in calls:
        data = mujoco.MjData(model)
        mujoco.mj_setState(model, data, initial, sim.STATE_SPEC)
        data.qacc_warmstart[:] = warm
        ctrl = data.ctrl
        start = time.process_time()
        for row in control:
            ctrl[:] = row
            mujoco.mj_step(model, data)
        elapsed += time.process_time() - start
        state = sim.get_state(model, data)
    if not np.array_equal(state, final):
        raise AssertionError("the mj_step replay did not reproduce the rollout")
    return elapsed


def _held(model: mujoco.MjModel, final: np.ndarray, control: np.ndarray, steps: int) -> float:
    """CPU seconds of `steps` calls of mj_step with the model held still at the positions of
    the full-physics state `final`, the controls at `control`."""
    scratch = mujoco.MjData(model)
    mujoco.mj_setState(model, scratch, final, sim.STATE_SPEC)
    scratch.qvel[:] = 0.0
    scratch.ctrl[:] = control
    mujoco.mj_forward(model, scratch)
    start = time.process_time()
    for _ in range(steps):
        mujoco.mj_step(model, scratch)
    return time.process_time() - start


def simulated_tasks() -> list[str]:
    """The registered tasks whose instances run in MuJoCo (a real system has no steps)."""
    return [
        n for n in icpi.tasks.names() if isinstance(icpi.tasks.make(n).sample(0), SimulatedInstance)
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rollouts", type=int, default=20)
    parser.add_argument("--repeats", type=int, default=3, help="timings of each ceiling")
    parser.add_argument(
        "--tasks", default=None, help="comma-separated (default: every simulated task)"
    )
    args = parser.parse_args()
    names = args.tasks.split(",") if args.tasks else simulated_tasks()
    print(
        f"{'task':<14} {'rollout ms':>10} {'steps':>6} {'mj_step ms':>10} {'ratio':>6}"
        f" {'held ms':>8} {'ratio':>6}"
    )
    recorder = _Recorder()
    sim.native_rollout = recorder
    try:
        for name in names:
            task = icpi.tasks.make(name)
            instance = task.sample(0)
            if not isinstance(instance, SimulatedInstance):
                raise SystemExit(f"task {name!r} is not simulated: it has no mj_step to time")
            instance.rollout(task.theta_0)  # compile and warm up
            rng = np.random.default_rng(0)
            times, steps, replays, helds = [], [], [], []
            for _ in range(args.rollouts):
                theta = rng.uniform(task.theta_min, task.theta_max)
                recorder.calls = []
                start = time.process_time()
                instance.rollout(theta)
                times.append(time.process_time() - start)
                calls, final = recorder.calls, recorder.final
                steps.append(sum(len(c[3]) for c in calls))
                replays.append(min(_replay(calls, final) for _ in range(args.repeats)))
                model, last_control = calls[-1][0], calls[-1][3][-1]
                helds.append(
                    min(_held(model, final, last_control, steps[-1]) for _ in range(args.repeats))
                )
            total = np.sum(times)
            print(
                f"{name:<14} {1e3 * np.median(times):>10.1f} {int(np.median(steps)):>6d} "
                f"{1e3 * np.median(replays):>10.1f} {total / np.sum(replays):>6.2f}"
                f" {1e3 * np.median(helds):>8.1f} {total / np.sum(helds):>6.2f}"
            )
    finally:
        sim.native_rollout = recorder._native


if __name__ == "__main__":
    main()
