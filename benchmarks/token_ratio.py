"""Prompt tokens of the embedded Gemma-3-270M per o200k_base token, by LLM method.

The dry run counts OpenAI's models exactly offline, but has no offline tokenizer for the
embedded model: it scales the o200k_base count by this ratio (`icpi.llm.tokens.GEMMA_PER_O200K`).
This script measures it on the real prompts of every shipped task (built as the dry run builds
them, `icpi.experiments.prompt_sizes`, proposals 1..K of 3 sample episodes), tokenized by
llama.cpp itself (`/tokenize` of the embedded model served by `icpi.llm.local_server`, plus the
BOS token that a completion's ``usage.prompt_tokens`` counts)::

    python benchmarks/token_ratio.py            # K = 20
"""

from __future__ import annotations

import argparse
import json
import urllib.request

from icpi.experiments import build_plans
from icpi.experiments.prompt_sizes import method_prompts
from icpi.llm import tokens
from icpi.llm.local_server import LocalServer

TASKS = ["slide", "slide-gc", "rope-swing", "rope-swing-gc", "roll-gc"]
METHODS = ["icpi", "icpi-state-goal", "icsi", "in-weights"]


def gemma_tokens(root: str, text: str) -> int:
    body = json.dumps({"content": text, "add_special": False}).encode()
    request = urllib.request.Request(
        f"{root}/tokenize", data=body, headers={"Content-Type": "application/json"}
    )
    with urllib.request.urlopen(request, timeout=60) as response:
        return len(json.load(response)["tokens"]) + 1  # + BOS, as usage.prompt_tokens counts


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--iterations", type=int, default=20)
    args = parser.parse_args()
    plans = build_plans(TASKS, METHODS, models=["embedded"])
    totals: dict[str, list[int]] = {m: [0, 0] for m in METHODS}
    with LocalServer(1) as server:
        root = server.url.removesuffix("/v1")
        for plan in plans:
            for method in METHODS:
                sample = method_prompts(plan, method, args.iterations)
                gemma = o200k = 0
                for prompts in sample.prompts:
                    for prompt in prompts:
                        gemma += gemma_tokens(root, prompt)
                        o200k += tokens.count(prompt)
                totals[method][0] += gemma
                totals[method][1] += o200k
                print(f"{plan.task.name:14s} {method:16s} gemma {gemma:7d}  o200k {o200k:7d}  "
                      f"ratio {gemma / o200k:.3f}")  # fmt: skip
    print("all tasks:")
    for method, (gemma, o200k) in totals.items():
        print(f"  {method:16s} ratio {gemma / o200k:.3f}")


if __name__ == "__main__":
    main()
