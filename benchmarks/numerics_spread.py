"""How far rollout outcomes move across numerics: the measurements behind each task's tolerance.

    .venv/bin/python benchmarks/numerics_spread.py record runs/spread/default.json
    OPENBLAS_CORETYPE=Sandybridge .venv/bin/python benchmarks/numerics_spread.py record \\
        runs/spread/sandybridge.json
    .venv/bin/python benchmarks/numerics_spread.py record runs/spread/theta.json \\
        --perturb-theta 1e-12
    .venv/bin/python benchmarks/numerics_spread.py compare runs/spread/default.json \\
        runs/spread/sandybridge.json shipped

`record` rolls out, for every task, every `--stride`-th example of its shipped dataset (that
example's instance and theta) and the fixed policies of `scripts/outcome_fingerprint.py` on
held-out instances 0 and 1, and stores each outcome (cost, error, tracked states) as exact
hexadecimal floats with the numerics fingerprint of the process (`icpi.tasks.numerics`).
`--perturb-theta REL` scales every theta component by 1 +- REL (a fixed random sign);
`--perturb-state REL` scales the starting state (all but time) of every native MuJoCo call by
1 +- REL: rounding-sized changes, to see whether a task amplifies them; `--keep-joints NAMES`
leaves the positions of those joints as the task set them (the slide puck's height, set
exactly onto the table: 1e-14 m lower starts its table contact a step earlier, see
docs/reproducibility.md).

`compare A B...` prints, per task, how far each record B (or ``shipped``: the dataset files'
own cost, error and states, recorded on the machine that built them) is from A: the largest
absolute difference of the cost, of any error component and of any state coordinate (task
units: m, px), the largest relative cost difference, and how many rollouts differ at all or in
their number of states. `docs/reproducibility.md` holds the measured table.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

import icpi.tasks
from icpi.data import dataset as datasets
from icpi.tasks import numerics, sim

TASKS = ("slide", "slide-gc", "rope-swing", "rope-swing-gc", "roll-gc")
HELD_OUT = (0, 1)


def fixed_thetas(task: icpi.tasks.Task) -> list[np.ndarray]:
    """The policies of scripts/outcome_fingerprint.py: theta_0, corners, two inner points and
    four seeded draws."""
    low, high = task.theta_min, task.theta_max
    fixed = [task.theta_0, low, high, low + 0.25 * (high - low), low + 0.8 * (high - low)]
    rng = np.random.default_rng(12345)
    return fixed + [rng.uniform(low, high) for _ in range(4)]


def _hex(values) -> list[str]:
    return [float(v).hex() for v in np.asarray(values, dtype=float).ravel()]


def _unhex(values) -> np.ndarray:
    return np.array([float.fromhex(v) for v in values])


def cases(name: str, stride: int) -> list[tuple[str, int, np.ndarray | None, np.ndarray]]:
    """(label, instance seed, goal or None, theta) of every rollout recorded for task `name`:
    a dataset example's goal when its instance has another one (a hindsight example's goal is
    an outcome, not `sample(seed)`'s goal)."""
    task = icpi.tasks.make(name)
    data = datasets.load(datasets.shipped_path(name))
    out = []
    for row in range(0, len(data), stride):
        seed = int(data.instance_seed[row])
        goal = None if np.array_equal(task.sample(seed).goal, data.goal[row]) else data.goal[row]
        out.append((f"row {row}", seed, goal, data.theta[row]))
    out += [
        (f"seed {seed} theta#{i}", seed, None, theta)
        for seed in HELD_OUT
        for i, theta in enumerate(fixed_thetas(task))
    ]
    return out


def perturb_states(rel: float, keep: tuple[str, ...] = ()) -> None:
    """Make every `sim.native_rollout` start from its state scaled by 1 +- rel (time kept, and
    the positions of the joints named in `keep`)."""
    original = sim.native_rollout
    rng = np.random.default_rng(99)

    def perturbed(model, data, initial_state, control, **kwargs):
        state = np.array(initial_state, dtype=float)
        sign = rng.choice([-1.0, 1.0], size=state.size - 1)
        scaled = state[1:] * (1.0 + rel * sign)
        for name in keep:
            column = int(model.joint(name).qposadr[0])
            scaled[column] = state[1 + column]
        state[1:] = scaled
        return original(model, data, state, control, **kwargs)

    sim.native_rollout = perturbed


def record(args: argparse.Namespace) -> int:
    if args.perturb_state:
        perturb_states(args.perturb_state, tuple(filter(None, args.keep_joints.split(","))))
    rng = np.random.default_rng(7)
    out: dict = {
        "fingerprint": numerics.fingerprint(),
        "perturb_theta": args.perturb_theta,
        "perturb_state": args.perturb_state,
        "stride": args.stride,
        "tasks": {},
    }
    for name in args.tasks.split(","):
        task = icpi.tasks.make(name)
        started = time.perf_counter()
        rows = {}
        instances: dict[int, icpi.tasks.TaskInstance] = {}
        for label, seed, goal, theta in cases(name, args.stride):
            theta = np.array(theta, dtype=float)
            if args.perturb_theta:
                theta = theta * (1.0 + args.perturb_theta * rng.choice([-1.0, 1.0], theta.size))
            if goal is None:
                instance = instances.setdefault(seed, task.sample(seed))
            else:
                instance = task.instance(goal, seed=seed)
            try:
                r = instance.rollout(theta)
            except icpi.tasks.SimulationError as exc:
                rows[label] = {"failed": str(exc)}
                continue
            rows[label] = {
                "cost": _hex([r.cost]),
                "error": _hex(r.error),
                "states": _hex(r.states),
                "n_states": len(r.states),
            }
        out["tasks"][name] = rows
        print(f"{name}: {len(rows)} rollouts in {time.perf_counter() - started:.0f} s", flush=True)
    Path(args.file).parent.mkdir(parents=True, exist_ok=True)
    Path(args.file).write_text(json.dumps(out))
    print(f"recorded with numerics {numerics.describe(out['fingerprint'])}")
    return 0


def shipped(names: list[str], stride: int) -> dict:
    """The dataset files' own outcomes, in `record`'s layout (rows only)."""
    tasks = {}
    for name in names:
        data = datasets.load(datasets.shipped_path(name))
        tasks[name] = {
            f"row {row}": {
                "cost": _hex([data.cost[row]]),
                "error": _hex(data.error[row]),
                "states": _hex(data.states[row]),
                "n_states": len(data.states[row]),
            }
            for row in range(0, len(data), stride)
        }
    return {"fingerprint": {"id": "shipped"}, "tasks": tasks}


def difference(a: dict, b: dict) -> dict:
    """The largest differences between the common rollouts of two records of one task."""
    worst = {"cost": 0.0, "error": 0.0, "states": 0.0, "rel_cost": 0.0}
    differ = lengths = failed = n = 0
    for label in sorted(set(a) & set(b)):
        x, y = a[label], b[label]
        n += 1
        if "failed" in x or "failed" in y:
            failed += ("failed" in x) != ("failed" in y)
            continue
        if x != y:
            differ += 1
        cost_x, cost_y = _unhex(x["cost"])[0], _unhex(y["cost"])[0]
        worst["cost"] = max(worst["cost"], abs(cost_x - cost_y))
        worst["rel_cost"] = max(worst["rel_cost"], abs(cost_x - cost_y) / max(abs(cost_y), 1e-300))
        worst["error"] = max(worst["error"], numerics.max_difference(
            _unhex(x["error"]), _unhex(y["error"])))  # fmt: skip
        if x["n_states"] != y["n_states"]:
            lengths += 1
        else:
            worst["states"] = max(worst["states"], numerics.max_difference(
                _unhex(x["states"]), _unhex(y["states"])))  # fmt: skip
    return {**worst, "differ": differ, "lengths": lengths, "failed": failed, "n": n}


def compare(args: argparse.Namespace) -> int:
    base = json.loads(Path(args.base).read_text())
    names = list(base["tasks"])
    print(f"A = {args.base}: {numerics.describe(base['fingerprint'])}")
    print()
    print("| task | B | rollouts differing | states count differs | max abs cost | max rel cost "
          "| max abs error | max abs state |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|")
    for name in names:
        for other in args.others:
            if other == "shipped":
                b = shipped([name], int(base.get("stride", 10)))
            else:
                b = json.loads(Path(other).read_text())
            if name not in b["tasks"]:
                continue
            d = difference(base["tasks"][name], b["tasks"][name])
            unit = icpi.tasks.make(name).cost_unit
            print(
                f"| {name} | {Path(other).stem} | {d['differ']} of {d['n']} | {d['lengths']} "
                f"| {d['cost']:.2g} {unit} | {d['rel_cost']:.2g} | {d['error']:.2g} {unit} "
                f"| {d['states']:.2g} {unit} |"
            )
    return 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="mode", required=True)
    rec = sub.add_parser("record", help="roll out and store exact outcomes")
    rec.add_argument("file")
    rec.add_argument("--tasks", default=",".join(TASKS))
    rec.add_argument("--stride", type=int, default=10, help="every N-th dataset example")
    rec.add_argument("--perturb-theta", type=float, default=0.0, metavar="REL")
    rec.add_argument("--perturb-state", type=float, default=0.0, metavar="REL")
    rec.add_argument(
        "--keep-joints", default="", metavar="NAMES", help="joints whose start position is kept"
    )
    cmp_ = sub.add_parser("compare", help="differences of records B... from record A")
    cmp_.add_argument("base", metavar="A")
    cmp_.add_argument("others", nargs="+", metavar="B", help="record files, or 'shipped'")
    args = parser.parse_args()
    return record(args) if args.mode == "record" else compare(args)


if __name__ == "__main__":
    sys.exit(main())
