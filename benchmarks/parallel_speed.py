"""Wall time of one benchmark run serially, in worker processes and as Ray tasks.

    python benchmarks/parallel_speed.py                       # rope-swing, rollout-only methods
    python benchmarks/parallel_speed.py --task slide --instances 6 --iterations 5

Runs the same benchmark (the methods that query no language model, on one task) into fresh
folders with each pool, checks that every run wrote the same records (apart from timing
fields), and prints the wall times and their ratios to the serial run. Times include each
pool's start-up (spawning worker processes, starting a local Ray instance), as a user
sees them. Measure on an otherwise idle machine; a shared one makes the ratios noisy.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

TIMING = ("propose_s", "rollout_s", "time", "rollout_info")


def outcome(path: Path) -> list[dict]:
    from icpi.experiments import read_results

    records = [{k: v for k, v in r.items() if k not in TIMING} for r in read_results(path)]
    return sorted(records, key=lambda r: (r["method"], r["instance"], r["iteration"]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--task", default="rope-swing")
    parser.add_argument("--instances", type=int, default=4)
    parser.add_argument("--iterations", type=int, default=5)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--no-ray", action="store_true", help="skip the Ray run")
    args = parser.parse_args()

    import icpi.methods
    from icpi.experiments import (
        PlanRequest,
        ProcessPool,
        RayPool,
        SerialPool,
        run_benchmark,
    )

    methods = tuple(m for m in icpi.methods.names("paper") if not icpi.methods.uses_llm(m))
    request = PlanRequest(tasks=(args.task,), methods=methods)
    runs = [
        ("serial", SerialPool),
        ("1 worker process", lambda: ProcessPool(1)),
        (f"{args.workers} worker processes", lambda: ProcessPool(args.workers)),
    ]
    if not args.no_ray:
        runs.append((f"local Ray, {args.workers} CPUs", lambda: RayPool(cpus=args.workers)))
    rollouts = len(methods) * args.instances * (args.iterations + 1)
    print(f"task {args.task}; methods {', '.join(methods)}; N={args.instances}, "
          f"K={args.iterations}: {rollouts} rollouts per run")  # fmt: skip
    times: dict[str, float] = {}
    outcomes = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, make in runs:
            start = time.perf_counter()
            path = run_benchmark(
                request,
                instances=range(args.instances),
                iterations=args.iterations,
                out=Path(tmp) / name.replace(" ", "-").replace(",", ""),
                pool=make(),
            )
            times[name] = time.perf_counter() - start
            outcomes[name] = outcome(path)
            print(f"  {name:<28} {times[name]:7.1f} s", flush=True)
    reference = outcomes["serial"]
    same = all(o == reference for o in outcomes.values())
    print(f"records identical to the serial run (apart from timing fields): {same}")
    print("| run | wall time (s) | serial / run |")
    print("|---|---:|---:|")
    for name, seconds in times.items():
        print(f"| {name} | {seconds:.1f} | {times['serial'] / seconds:.2f} |")
    if not same:
        raise SystemExit("the pools disagree: see the records")


if __name__ == "__main__":
    main()
