"""How LLM methods asked their model in one or more runs: cost, queries, repeats and time.

    .venv/bin/python benchmarks/llm_queries.py runs/resample/off runs/resample/on

For every run folder and (task, method, model) of an LLM method: the instances N, the final
best cost mean (std) and median, the proposals, the model queries per proposal (every request,
``proposal.attempts``) and the model calls per proposal (those not served from the response
cache), the proposals whose executed policy had already been executed in the episode (a
repeat: with greedy decoding, a repeated reply repeats the prompt of the next iteration too),
the distinct policies per episode (theta_0 included), fallbacks, and the seconds spent
proposing (sum over the proposals, and the median per proposal). The last line of a run gives
its wall time, from config.json's ``created`` to the last record's ``time``, and the
``resample_repeats`` option each method ran with (docs/methods.md, "Repeated replies").
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict
from datetime import datetime
from pathlib import Path

import numpy as np

from icpi.experiments.store import read_config, read_results


def _time(text: str) -> datetime:
    return datetime.fromisoformat(text.replace("Z", "+00:00"))


def summarise(folder: Path) -> tuple[list[dict], dict]:
    """One row per (task, method, model) of the LLM methods of a run, and the run's facts."""
    config = read_config(folder)
    records = read_results(folder / "results.jsonl")
    episodes: dict[tuple, list[dict]] = defaultdict(list)
    for record in records:
        if record["model"] is not None:
            key = (record["task"], record["method"], record["model"], record["instance"])
            episodes[key].append(record)
    cells: dict[tuple, list[list[dict]]] = defaultdict(list)
    for (task, method, model, _), episode in episodes.items():
        episode.sort(key=lambda r: r["iteration"])
        cells[(task, method, model)].append(episode)
    rows = []
    for (task, method, model), group in sorted(cells.items()):
        finals = np.array([e[-1]["best_cost"] for e in group], dtype=float)
        proposals = [r for e in group for r in e if r["iteration"] > 0]
        attempts = [a for r in proposals for a in (r["proposal"] or {}).get("attempts", [])]
        repeats = distinct = 0
        for episode in group:
            seen: list[list[float]] = []
            for r in episode:
                if r["theta"] is None:
                    continue
                if r["iteration"] > 0 and r["theta"] in seen:
                    repeats += 1
                if r["theta"] not in seen:
                    seen.append(r["theta"])
            distinct += len(seen)
        seconds = np.array([r["propose_s"] for r in proposals], dtype=float)
        rows.append(
            {
                "task": task,
                "method": method,
                "model": model,
                "n": len(group),
                "mean": float(np.mean(finals)),
                "std": float(np.std(finals)),
                "median": float(np.median(finals)),
                "proposals": len(proposals),
                "queries": len(attempts) / max(1, len(proposals)),
                "calls": sum(not a.get("cached") for a in attempts) / max(1, len(proposals)),
                "repeats": repeats,
                "distinct": distinct / len(group),
                "fallbacks": sum(bool((r["proposal"] or {}).get("fallback")) for r in proposals),
                "propose_s": float(seconds.sum()),
                "median_s": float(np.median(seconds)) if len(seconds) else 0.0,
            }
        )
    last = max((_time(r["time"]) for r in records), default=_time(config["created"]))
    facts = {
        "wall_s": (last - _time(config["created"])).total_seconds(),
        "resample": {m: o.get("resample_repeats") for m, o in config["options"].items()},
        "iterations": config["iterations"],
    }
    return rows, facts


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path, help="run folders")
    parser.add_argument("--json", action="store_true", help="print the rows as JSON lines")
    args = parser.parse_args()
    print(
        "| run | task | method | N | final best cost mean (std), median | proposals | queries "
        "/ proposal | model calls / proposal | repeats executed | distinct policies / episode "
        "| fallbacks | proposing s (median per proposal) |"
    )
    print("|" + "---|" * 12)
    for folder in args.runs:
        rows, facts = summarise(folder)
        for row in rows:
            if args.json:
                print(json.dumps({"run": str(folder), **row}))
                continue
            print(
                f"| {folder} | {row['task']} | {row['method']} | {row['n']} | {row['mean']:.3f} "
                f"({row['std']:.3f}), {row['median']:.3f} | {row['proposals']} | "
                f"{row['queries']:.2f} | {row['calls']:.2f} | {row['repeats']} | "
                f"{row['distinct']:.1f} | {row['fallbacks']} | {row['propose_s']:.0f} "
                f"({row['median_s']:.1f}) |"
            )
        print(
            f"\n{folder}: wall {facts['wall_s']:.0f} s, K = {facts['iterations']}, "
            f"resample_repeats {facts['resample']}\n"
        )


if __name__ == "__main__":
    main()
