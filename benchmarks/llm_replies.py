"""How the LLM methods of a run asked their model: query times and the share of replies that
parsed, one row per (method, model).

    .venv/bin/python benchmarks/llm_replies.py RUN_FOLDER

Reads the run's results.jsonl (any run of `icpi benchmark`). Per LLM method and model:
proposals, requests (attempts), the median wall time of a proposal and of one request
(a proposal's time divided by its requests), the share of requests whose reply parsed, of
requests sent with the reply grammar and of those served from the response cache, repeats
resampled, and fallbacks.
"""

from __future__ import annotations

import argparse
import statistics
from collections import defaultdict
from pathlib import Path

from icpi.report import load_run


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path, help="a run folder or its results.jsonl")
    args = parser.parse_args()

    run = load_run(args.run)
    groups: dict[tuple[str, str], list[dict]] = defaultdict(list)
    for record in run.records:
        info = record.get("proposal")
        if isinstance(info, dict) and isinstance(info.get("attempts"), list):
            groups[(record["method"], str(record.get("model")))].append(record)
    header = ["method", "model", "proposals", "requests", "s/proposal (median)",
              "s/request (median)", "replies parsed", "constrained", "cached", "repeats",
              "fallbacks"]  # fmt: skip
    print("| " + " | ".join(header) + " |\n|" + "---|" * len(header))
    for (method, model), records in groups.items():
        attempts = [a for r in records for a in r["proposal"]["attempts"]]
        per_request = [float(r["propose_s"]) / max(1, len(r["proposal"]["attempts"]))
                       for r in records]  # fmt: skip
        n = max(1, len(attempts))
        cells = [
            method,
            model,
            str(len(records)),
            str(len(attempts)),
            f"{statistics.median(float(r['propose_s']) for r in records):.2f}",
            f"{statistics.median(per_request):.2f}",
            f"{sum(a['parse_error'] is None for a in attempts) / n:.1%}",
            f"{sum(bool(a.get('constrained')) for a in attempts) / n:.0%}",
            f"{sum(bool(a.get('cached')) for a in attempts) / n:.0%}",
            str(sum(len(r["proposal"].get("repeats", [])) for r in records)),
            f"{sum(bool(r['proposal']['fallback']) for r in records)}/{len(records)}",
        ]
        print("| " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
