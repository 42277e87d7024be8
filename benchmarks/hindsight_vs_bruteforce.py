"""Hindsight-relabelled vs brute-force datasets on `slide-gc` (paper Sec. 4.4).

    nice -n 10 .venv/bin/python benchmarks/hindsight_vs_bruteforce.py --out runs/hindsight

Builds two hindsight datasets of `slide-gc` the size of the shipped brute-force one (its
guides x alternatives): guides uniform over the bounds, and guides kept to the task's goal
rectangle (`--guides` picks one); then runs ICPI (embedded model) and Lin. KNN-20 on the same
held-out instances (seeds 0..N-1, K iterations) with the shipped one and each hindsight one,
and prints the final best cost of every (dataset, method) as mean (std) over the instances.
Each run folder resumes.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

import icpi.tasks
from icpi.data import load, shipped_path
from icpi.data.hindsight import HindsightSettings, build_hindsight
from icpi.experiments import build_plans, run_benchmark
from icpi.experiments.store import read_results
from icpi.tasks import slide


def final_best(folder: Path, method: str) -> list[float]:
    best: dict[int, float] = {}
    for record in read_results(folder):
        if record["method"] == method and record["cost"] is not None:
            seed = int(record["instance"])
            best[seed] = min(best.get(seed, np.inf), float(record["cost"]))
    return [best[s] for s in sorted(best)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("runs/hindsight-vs-brute-force"))
    parser.add_argument("--instances", type=int, default=10)
    parser.add_argument("--iterations", type=int, default=10)
    parser.add_argument("--methods", default="icpi,lin-knn-20")
    parser.add_argument(
        "--guides",
        choices=("both", "region", "uniform"),
        default="both",
        help="which hindsight datasets: guides in the goal region, uniform guides, or both",
    )
    parser.add_argument(
        "--cache", type=Path, default=None, help="response cache directory (default: none)"
    )
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    task = icpi.tasks.make("slide-gc")
    shipped = load(shipped_path("slide-gc"))
    guides = len(shipped.training_seeds)
    alternatives = len(shipped) // guides
    datasets = {"brute force (shipped)": shipped_path("slide-gc")}
    regions = {
        "hindsight, uniform guides": None,
        "hindsight, guides in the goal region": (slide.GC_GOAL_LOW, slide.GC_GOAL_HIGH),
    }
    if args.guides != "both":
        regions = {k: v for k, v in regions.items() if (v is None) == (args.guides == "uniform")}
    for label, region in regions.items():
        path = args.out / ("slide-gc-" + ("uniform" if region is None else "region") + ".npz")
        if not path.is_file():
            started = time.perf_counter()
            settings = HindsightSettings(
                guides=guides, alternatives=alternatives, goal_region=region
            )
            built = build_hindsight(task, settings, journal=path.with_suffix(".jsonl"))
            built.save(path)
            print(
                f"built {path}: {len(built)} examples in {time.perf_counter() - started:.0f} s,"
                f" stats {built.meta['stats']}",
                flush=True,
            )
        datasets[label] = path
    methods = [m.strip() for m in args.methods.split(",")]
    rows = []
    for label, path in datasets.items():
        folder = (
            args.out
            / label.split()[0].replace(",", "")
            / ("region" if "region" in label else "uniform" if "uniform" in label else "shipped")
        )
        plans = build_plans(
            ["slide-gc"],
            methods,
            models=["embedded"],
            dataset_files=[path],
            model_options={"cache": args.cache} if args.cache else None,
        )
        started = time.perf_counter()
        run_benchmark(
            plans, instances=list(range(args.instances)), iterations=args.iterations, out=folder
        )
        print(f"{label}: ran in {time.perf_counter() - started:.0f} s -> {folder}", flush=True)
        for method in methods:
            costs = final_best(folder, method)
            rows.append((label, len(load(path)), method, np.mean(costs), np.std(costs), len(costs)))
    print(f"\nslide-gc, N={args.instances}, K={args.iterations}: final best cost (m), mean (std)")
    print("| dataset | examples | method | final best cost | N |\n|---|---|---|---|---|")
    for label, n, method, mean, std, count in rows:
        print(f"| {label} | {n} | {method} | {mean:.3f} ({std:.3f}) | {count} |")


if __name__ == "__main__":
    main()
