"""Record, or compare against a record, the exact outcomes of fixed rollouts of every task.

    .venv/bin/python scripts/outcome_fingerprint.py record FILE.json [--tasks slide,...]
    .venv/bin/python scripts/outcome_fingerprint.py compare FILE.json [--tolerance]

A refactoring of a task must not change any outcome bit for bit on the machine that made the
record: resume on one machine relies on it. This script rolls out a fixed set of policies (the
bounds' corners and centre, and seeded random ones) on several instances of each task and
stores every cost, error, final state and number of states as exact hexadecimal floats, with
the numerics fingerprint of the process; `compare` repeats the rollouts and lists every
difference (exit status 1 if there is one). It says when the record came from other numerics;
with `--tolerance` (a record made on another machine) only differences beyond the task's
`outcome_tolerance` count (docs/reproducibility.md).
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

import icpi.tasks
from icpi.tasks import numerics

SEEDS = (0, 1, 7, 23)
N_RANDOM = 4


def thetas(task: icpi.tasks.Task) -> list[np.ndarray]:
    low, high = task.theta_min, task.theta_max
    fixed = [task.theta_0, low, high, low + 0.25 * (high - low), low + 0.8 * (high - low)]
    rng = np.random.default_rng(12345)
    return fixed + [rng.uniform(low, high) for _ in range(N_RANDOM)]


def _hex(values: np.ndarray | float) -> list[str] | str:
    if np.ndim(values) == 0:
        return float(values).hex()
    return [float(v).hex() for v in np.asarray(values, dtype=float).ravel()]


def fingerprint(name: str) -> dict[str, dict]:
    task = icpi.tasks.make(name)
    out: dict[str, dict] = {}
    for seed in SEEDS:
        instance = task.sample(seed)
        for i, theta in enumerate(thetas(task)):
            key = f"seed={seed} theta#{i}"
            try:
                r = instance.rollout(theta)
            except icpi.tasks.SimulationError as exc:
                out[key] = {"failed": str(exc)}
                continue
            out[key] = {
                "theta": _hex(r.theta),
                "cost": _hex(r.cost),
                "error": _hex(r.error),
                "final_state": _hex(r.states[-1]),
                "n_states": int(len(r.states)),
                "states_sum": _hex(float(np.sum(r.states))),
                "last_time": _hex(r.times[-1]),
            }
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("mode", choices=("record", "compare"))
    parser.add_argument("file")
    parser.add_argument("--tasks", default=None, help="comma-separated (default: every task)")
    parser.add_argument(
        "--tolerance",
        action="store_true",
        help="compare: count only differences beyond each task's outcome_tolerance",
    )
    args = parser.parse_args()
    simulated = [n for n in icpi.tasks.names() if icpi.tasks.make(n).deterministic]
    names = [n for n in (args.tasks or ",".join(simulated)).split(",") if n]
    if args.mode == "record":
        record = {name: fingerprint(name) for name in names}
        record["numerics"] = numerics.fingerprint()
        with open(args.file, "w") as fh:
            json.dump(record, fh, indent=1, sort_keys=True)
        print(f"recorded {sum(len(record[n]) for n in names)} rollouts of {names}")
        return 0
    with open(args.file) as fh:
        record = json.load(fh)
    then, now_numerics = record.get("numerics"), numerics.fingerprint()
    if not then or then.get("id") != now_numerics["id"]:
        changes = numerics.fingerprint_changes(then, now_numerics)
        print(f"the record came from other numerics ({'; '.join(changes)})")
    differences = 0
    for name in names:
        if name not in record:
            print(f"{name}: not in the record")
            differences += 1
            continue
        atol = icpi.tasks.make(name).outcome_tolerance.atol if args.tolerance else 0.0
        now = fingerprint(name)
        largest = 0.0
        for key, expected in record[name].items():
            got = now.get(key)
            if got == expected:
                continue
            gap = _gap(expected, got)
            largest = max(largest, gap)
            if gap > atol:
                differences += 1
                print(f"{name} {key}: was {expected}, now {got}")
        print(f"{name}: {len(record[name])} rollouts compared, largest difference {largest:.3g}")
    print("identical" if differences == 0 else f"{differences} differences")
    return 0 if differences == 0 else 1


def _gap(expected: dict, got: dict | None) -> float:
    """The largest difference of two outcomes' coordinates (inf: different structure); the sum
    of every state counts per state."""
    if got is None or set(expected) != set(got) or "failed" in expected:
        return float("inf")
    if expected["n_states"] != got["n_states"]:
        return float("inf")
    gap = 0.0
    for key in ("theta", "cost", "error", "final_state", "states_sum", "last_time"):
        a = np.array([float.fromhex(v) for v in np.atleast_1d(expected[key])])
        b = np.array([float.fromhex(v) for v in np.atleast_1d(got[key])])
        scale = expected["n_states"] if key == "states_sum" else 1
        gap = max(gap, numerics.max_difference(a, b) / scale)
    return gap


if __name__ == "__main__":
    sys.exit(main())
