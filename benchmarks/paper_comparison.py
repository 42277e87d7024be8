"""Our Table 1 cells beside the paper's (docs/paper-comparison.md).

    .venv/bin/python benchmarks/paper_comparison.py runs/paper100/slide runs/paper100/slide-gc ...

Reads one or more run folders (any tasks, any methods), and prints for every (method, task)
cell that the paper's Table 1 also has: the paper's mean (std), ours, our N, and the ratio of
the means (ours / paper). The paper is "In-Context Iterative Policy Improvement for Dynamic
Manipulation" (CoRL 2025), Table 1 (Sec. 5.1.2): final best-policy cost, mean (std) over
N = 100 held-out instances after K = 20 iterations, gpt-4o for the LLM methods. A second table
gives the mean cost of theta_0 (iteration 0) and of the best policy after 5 and 10 iterations,
which is where the differences between the paper's tasks and ours show first.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from icpi.report.summary import load_run, method_label, summarise_run

#: paper Table 1: method -> task -> (mean, std); "-" cells left out
PAPER_TABLE_1: dict[str, dict[str, tuple[float, float]]] = {
    "random-shooting": {
        "slide": (0.037, 0.050),
        "slide-gc": (0.077, 0.055),
        "rope-swing": (0.007, 0.022),
        "rope-swing-gc": (0.004, 0.009),
    },
    "bayes-opt": {
        "slide": (0.054, 0.065),
        "slide-gc": (0.087, 0.052),
        "rope-swing": (0.019, 0.018),
        "rope-swing-gc": (0.014, 0.012),
    },
    "knn-5": {
        "slide": (0.106, 0.085),
        "slide-gc": (0.071, 0.043),
        "rope-swing": (0.020, 0.023),
        "rope-swing-gc": (0.010, 0.015),
    },
    "lin-knn-20": {
        "slide": (0.053, 0.060),
        "slide-gc": (0.022, 0.017),
        "rope-swing": (0.042, 0.076),
        "rope-swing-gc": (0.006, 0.017),
        "roll-gc-real": (33.824, 28.031),
    },
    "icsi": {
        "slide": (0.030, 0.055),
        "slide-gc": (0.107, 0.058),
        "rope-swing": (0.042, 0.067),
        "rope-swing-gc": (0.021, 0.035),
    },
    "in-weights": {
        "slide": (0.029, 0.055),
        "slide-gc": (0.102, 0.060),
        "rope-swing": (0.027, 0.062),
        "rope-swing-gc": (0.022, 0.037),
    },
    "icpi": {
        "slide": (0.013, 0.014),
        "slide-gc": (0.025, 0.026),
        "rope-swing": (0.007, 0.012),
        "rope-swing-gc": (0.002, 0.006),
        "roll-gc-real": (17.107, 9.796),
    },
}


#: the iterations of the second table
PROGRESS = (0, 5, 10)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path, help="run folders")
    args = parser.parse_args()
    cells: dict[tuple[str, str], tuple[float, float, int]] = {}
    progress: dict[tuple[str, str], list[float | None]] = {}
    for folder in args.runs:
        summary = summarise_run(load_run(folder))
        for (row, task), cell in summary.cells.items():
            if cell.mean is not None:
                cells[(row[0], task)] = (cell.mean, cell.std, cell.n)
        curves: dict[tuple[str, str], list[np.ndarray]] = {}
        for episode in summary.episodes:
            curve = episode.curve(summary.iterations)
            if curve is not None:
                curves.setdefault((episode.method, episode.task), []).append(curve)
        for key, rows in curves.items():
            mean = np.nanmean(np.vstack(rows), axis=0)
            # a run with K < 10 has no iteration 10 (or 5): "-" there
            progress[key] = [float(mean[k]) if k < len(mean) else None for k in PROGRESS]
    tasks = [t for t in ("slide", "slide-gc", "rope-swing", "rope-swing-gc") if any(
        k[1] == t for k in cells
    )]  # fmt: skip
    methods = [m for m in PAPER_TABLE_1 if any(k[0] == m for k in cells)]
    print("| method | " + " | ".join(f"{t}: paper / ours (N), ours / paper" for t in tasks) + " |")
    print("|---|" + "---|" * len(tasks))
    for method in methods:
        row = []
        for task in tasks:
            paper = PAPER_TABLE_1[method].get(task)
            ours = cells.get((method, task))
            if paper is None or ours is None:
                row.append("-")
                continue
            row.append(
                f"{paper[0]:.3f} ({paper[1]:.3f}) / {ours[0]:.3f} ({ours[1]:.3f}) "
                f"(N={ours[2]}), x{ours[0] / paper[0]:.2f}"
            )
        print(f"| {method_label(method)} | " + " | ".join(row) + " |")
    print()
    print("mean best cost after iterations 0 (theta_0), 5 and 10:")
    print()
    print("| method | " + " | ".join(tasks) + " |")
    print("|---|" + "---|" * len(tasks))
    for method in methods:
        row = []
        for task in tasks:
            values = progress.get((method, task))
            row.append(
                "-"
                if values is None
                else " / ".join("-" if v is None else f"{v:.3f}" for v in values)
            )
        print(f"| {method_label(method)} | " + " | ".join(row) + " |")


if __name__ == "__main__":
    main()
