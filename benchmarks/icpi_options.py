"""ICPI's small-model options on the embedded model: tokens per prompt, seconds per proposal
and final cost, one row per option setting.

    nice -n 10 .venv/bin/python benchmarks/icpi_options.py --out runs/icpi-options \
        [--task slide ...] [--instances 5] [--iterations 10] [--model embedded]
        [--setting NAME=OPTION=VALUE,OPTION=VALUE ...]

Runs `icpi` once per setting (default: the paper's prompt, ``numbers=scaled-int``,
``samples=5``) on the same held-out instances of every task, each into its own run folder
under --out (resumable: rerun the same command after an interruption), then prints one
markdown table: tokens per prompt (the embedded model's tokenizer, counted on the prompt of
every first proposal), median seconds per proposal (wall time; the machine's load shows in
it, so compare settings of one run of this script), the share of requests whose reply parsed,
fallbacks, and the final best cost per task as mean (std).
"""

from __future__ import annotations

import argparse
import statistics
from pathlib import Path

from icpi.experiments import build_plans, run_benchmark
from icpi.llm.base import CompletionRequest
from icpi.report import load_run, summarise_run

DEFAULT_TASKS = ("slide", "slide-gc", "rope-swing", "rope-swing-gc")
DEFAULT_SETTINGS = ("paper=", "scaled-int=numbers=scaled-int", "self-consistency=samples=5")


def parse_setting(text: str) -> tuple[str, list[str]]:
    """``NAME=OPT=VALUE,OPT=VALUE`` -> (NAME, ["OPT=VALUE", ...])."""
    name, _, rest = text.partition("=")
    if not name:
        raise SystemExit(f"--setting {text!r}: expected NAME=OPTION=VALUE,...")
    return name, [t for t in rest.split(",") if t]


def prompt_tokens(model, prompt: str) -> int:
    """Tokens of `prompt` for `model` (a one-token greedy completion; llama.cpp's timings)."""
    completion = model.generate(CompletionRequest(prompt=prompt, max_tokens=1))
    timings = completion.timings or {}
    return int(timings.get("prompt_n", 0)) + int(timings.get("cache_n", 0))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True, help="folder of the run folders")
    parser.add_argument("--task", action="append", help=f"task (default {DEFAULT_TASKS})")
    parser.add_argument("--instances", type=int, default=5)
    parser.add_argument("--iterations", type=int, default=10)
    parser.add_argument("--model", default="embedded")
    parser.add_argument("--setting", action="append", help="NAME=OPTION=VALUE,... (repeatable)")
    args = parser.parse_args()

    import icpi.llm
    import icpi.methods

    tasks = args.task or list(DEFAULT_TASKS)
    settings = [parse_setting(s) for s in (args.setting or DEFAULT_SETTINGS)]
    rows = []
    for name, texts in settings:
        options = icpi.methods.parse_options(texts, ["icpi"])
        folder = args.out / name
        print(f"{name}: icpi {options['icpi'] or '(paper prompt)'} -> {folder}", flush=True)
        plans = build_plans(tasks, ["icpi"], models=[args.model], options=options)
        run_benchmark(plans, instances=range(args.instances), iterations=args.iterations,
                      out=folder)  # fmt: skip
        rows.append((name, options["icpi"], folder))

    counter = icpi.llm.make_model(args.model, cache=None)
    header = ["setting", "tokens/prompt", "s/proposal (median)", "replies parsed", "fallbacks",
              *[f"{t} final cost [m]" for t in tasks]]  # fmt: skip
    print("\n| " + " | ".join(header) + " |\n|" + "---|" * len(header))
    for name, options, folder in rows:
        run = load_run(folder)
        proposals = [r for r in run.records if r.get("proposal")]
        firsts = [r["proposal"]["prompt"] for r in proposals if r["iteration"] == 1]
        tokens = statistics.mean(prompt_tokens(counter, p) for p in firsts)
        seconds = statistics.median(float(r["propose_s"]) for r in proposals)
        attempts = [a for r in proposals for a in r["proposal"]["attempts"]]
        parsed = sum(a["parse_error"] is None for a in attempts) / max(1, len(attempts))
        fallbacks = sum(bool(r["proposal"]["fallback"]) for r in proposals)
        summary = summarise_run(run)
        (row,) = summary.rows
        cells = [c.text() if (c := summary.cell(row, t)) is not None else "-" for t in tasks]
        given = ", ".join(f"{k}={v}" for k, v in options.items()) or "defaults"
        print(f"| {name} ({given}) | {tokens:.0f} | {seconds:.2f} | {parsed:.0%} | "
              f"{fallbacks}/{len(proposals)} | " + " | ".join(cells) + " |")  # fmt: skip


if __name__ == "__main__":
    main()
