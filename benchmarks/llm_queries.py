"""How LLM methods asked their model in one or more runs: cost, queries, repeats and time.

    .venv/bin/python benchmarks/llm_queries.py runs/resample/off runs/resample/on

For every run folder and (task, method, model) of an LLM method: the finished episodes N (an
episode still running, in a folder that is being written or was stopped, is counted apart as
``partial`` and left out of every other column), the final best cost mean (std) and median, the
proposals, the model queries per proposal (every request, ``proposal.attempts``) and the model
calls per proposal (those not served from the response cache), the proposals whose executed
policy had already been executed in the episode (a repeat: with greedy decoding, a repeated
reply repeats the prompt of the next iteration too), the distinct policies per episode (theta_0
included), fallbacks, the seconds spent proposing (sum over the proposals, and the median per
proposal) and the episodes' own time (proposing plus rollouts, summed: the wall time the cell
took one episode after another, whatever else the run or the machine did meanwhile). The last
line of a run gives its wall time, from config.json's ``created`` to the last record's
``time``, and the ``resample_repeats`` option each method ran with (docs/methods.md, "Repeated
replies").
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
    partial: dict[tuple, int] = defaultdict(int)
    for (task, method, model, _), episode in episodes.items():
        episode.sort(key=lambda r: r["iteration"])
        finished = episode[-1]["iteration"] >= config["iterations"] or episode[-1]["failed"]
        if finished:
            cells[(task, method, model)].append(episode)
        else:
            partial[(task, method, model)] += 1
            cells.setdefault((task, method, model), [])
    rows = []
    for (task, method, model), group in sorted(cells.items()):
        if not group:
            rows.append({"task": task, "method": method, "model": model, "n": 0,
                         "partial": partial[(task, method, model)]})  # fmt: skip
            continue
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
        own = sum(float(r["propose_s"] or 0.0) + float(r["rollout_s"] or 0.0)
                  for e in group for r in e)  # fmt: skip
        rows.append(
            {
                "task": task,
                "method": method,
                "model": model,
                "n": len(group),
                "partial": partial[(task, method, model)],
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
                "episode_s": own,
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
        "| run | task | method | N (partial) | final best cost mean (std), median | proposals | "
        "queries / proposal | model calls / proposal | repeats executed | distinct policies / "
        "episode | fallbacks | proposing s (median per proposal) | episodes' time s |"
    )
    print("|" + "---|" * 13)
    for folder in args.runs:
        rows, facts = summarise(folder)
        for row in rows:
            if args.json:
                print(json.dumps({"run": str(folder), **row}))
                continue
            if not row["n"]:
                print(f"| {folder} | {row['task']} | {row['method']} | 0 ({row['partial']}) |"
                      + " - |" * 9)  # fmt: skip
                continue
            print(
                f"| {folder} | {row['task']} | {row['method']} | {row['n']} ({row['partial']}) | "
                f"{row['mean']:.3f} "
                f"({row['std']:.3f}), {row['median']:.3f} | {row['proposals']} | "
                f"{row['queries']:.2f} | {row['calls']:.2f} | {row['repeats']} | "
                f"{row['distinct']:.1f} | {row['fallbacks']} | {row['propose_s']:.0f} "
                f"({row['median_s']:.1f}) | {row['episode_s']:.0f} |"
            )
        print(
            f"\n{folder}: wall {facts['wall_s']:.0f} s, K = {facts['iterations']}, "
            f"resample_repeats {facts['resample']}\n"
        )


if __name__ == "__main__":
    main()
