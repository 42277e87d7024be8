"""Speed of the embedded model inside ICPI, against a bare xllamacpp completion, and ICPI's
own overhead per proposal.

    .venv/bin/python benchmarks/llm_speed.py [--task slide] [--instance 1000] [--iterations 5]
        [--threads N]

1. Runs one ICPI episode (K proposals, the embedded model, constrained decoding, no response
   cache) through the benchmark runner and times every model call. After each call, the same
   prompt is completed again by a bare ``handle_completions`` call on the same xllamacpp
   server (no icpi code between): the limit on this machine. Prints both prompt-processing
   rates (tokens/s, llama.cpp's own timings) and their ratio, call by call interleaved so that
   the machine's load hits both alike.
2. Replays the same episode with a model that answers each request instantly with the reply
   recorded in step 1: the runner's wall time minus the rollouts is then ICPI's own work per
   proposal (neighbour search, prompt building, parsing, the attempt loop) plus the runner's
   recording of the iteration. Prints it and its share of the model's time per proposal.

Timings on a shared machine are noisy: read the ratios, which are taken within one run.
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path

import icpi.methods
import icpi.tasks
from icpi.experiments import TaskPlan, run_benchmark
from icpi.llm.base import Completion, CompletionRequest, LanguageModel
from icpi.llm.embedded import EmbeddedGemma, decoding_settings


class Timed(LanguageModel):
    """The embedded model; times each call and repeats it as a bare xllamacpp completion."""

    def __init__(self, model: EmbeddedGemma) -> None:
        self.model = model
        self.name = model.name
        self.calls: list[dict] = []

    @property
    def accepts_grammar(self) -> bool:  # type: ignore[override]
        return self.model.accepts_grammar

    def generate(self, request: CompletionRequest) -> Completion:
        started = time.perf_counter()
        completion = self.model.generate(request)
        icpi_s = time.perf_counter() - started
        body = {
            "prompt": request.prompt,
            "max_tokens": request.max_tokens,
            "stop": list(request.stop),
            "seed": request.seed % 2**32,
            "cache_prompt": False,
            **decoding_settings(request.temperature),
        }
        if request.grammar is not None:
            body["grammar"] = request.grammar
        started = time.perf_counter()
        bare = self.model._server.handle_completions(body)
        bare_s = time.perf_counter() - started
        self.calls.append(
            {
                "request": request,
                "text": completion.text,
                "icpi_s": icpi_s,
                "icpi": dict(completion.timings or {}),
                "bare_s": bare_s,
                "bare": dict(bare.get("timings") or {}),
                "same_reply": bare["choices"][0]["text"] == completion.text,
            }
        )
        return completion


class Replay(LanguageModel):
    """Answers every request at once with the reply recorded for it."""

    def __init__(self, name: str, replies: dict[CompletionRequest, str], grammar: bool) -> None:
        self.name = name
        self.replies = replies
        self.accepts_grammar = grammar

    def generate(self, request: CompletionRequest) -> Completion:
        return Completion(self.replies[request])


def run(task_name: str, instance: int, iterations: int, model: LanguageModel, out: Path) -> float:
    """One ICPI episode with `model` through the runner; its wall time (s)."""
    task = icpi.tasks.make(task_name)
    method = icpi.methods.make("icpi", task, model=model)
    plan = TaskPlan(task=task, methods={("icpi", "embedded"): method}, models=("embedded",))
    started = time.perf_counter()
    run_benchmark([plan], instances=[instance], iterations=iterations, out=out)
    return time.perf_counter() - started


def without_timings(record: dict) -> dict:
    record = {k: v for k, v in record.items() if k not in ("propose_s", "rollout_s", "time")}
    record["rollout_info"] = {k: v for k, v in record["rollout_info"].items() if k != "wall_time_s"}
    return record


def rate(timings: dict) -> float:
    return 1000.0 * timings["prompt_n"] / timings["prompt_ms"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="slide")
    parser.add_argument("--instance", type=int, default=1000, help="held-out instance seed")
    parser.add_argument("--iterations", type=int, default=5, help="ICPI proposals K")
    parser.add_argument("--threads", type=int, default=None, help="CPU threads of the model")
    args = parser.parse_args()

    timed = Timed(EmbeddedGemma(threads=args.threads))
    with tempfile.TemporaryDirectory() as tmp:
        real_s = run(args.task, args.instance, args.iterations, timed, Path(tmp) / "real")
        real = [json.loads(x) for x in (Path(tmp) / "real" / "results.jsonl").open()]
        replies = {c["request"]: c["text"] for c in timed.calls}
        replay = Replay(timed.name, replies, timed.accepts_grammar)
        replay_s = run(args.task, args.instance, args.iterations, replay, Path(tmp) / "replay")
        replayed = [json.loads(x) for x in (Path(tmp) / "replay" / "results.jsonl").open()]

    calls = timed.calls
    proposals = sum(1 for r in real if r["iteration"] > 0)
    print(f"task {args.task}, instance {args.instance}, K={args.iterations}: {proposals} "
          f"proposals, {len(calls)} model calls, model {timed.name}, "
          f"grammar {'on' if timed.accepts_grammar else 'off'}")  # fmt: skip
    print("\n1. prompt processing, per call (llama.cpp timings; bare = handle_completions)")
    print(" call  prompt tok  icpi tok/s  bare tok/s  ratio  icpi call s  bare call s  same")
    ratios = []
    for i, c in enumerate(calls):
        r_icpi, r_bare = rate(c["icpi"]), rate(c["bare"])
        ratios.append(r_icpi / r_bare)
        print(f" {i:4d}  {c['icpi']['prompt_n']:10d}  {r_icpi:10.1f}  {r_bare:10.1f}  "
              f"{r_icpi / r_bare:5.2f}  {c['icpi_s']:11.2f}  {c['bare_s']:11.2f}  "
              f"{c['same_reply']}")  # fmt: skip
    icpi_rates = [rate(c["icpi"]) for c in calls]
    bare_rates = [rate(c["bare"]) for c in calls]
    print(f" median: icpi {statistics.median(icpi_rates):.1f} tok/s, bare "
          f"{statistics.median(bare_rates):.1f} tok/s, ratio icpi/bare "
          f"{statistics.median(ratios):.3f}; wall per call icpi/bare "
          f"{sum(c['icpi_s'] for c in calls) / sum(c['bare_s'] for c in calls):.3f}")  # fmt: skip

    model_s = sum(c["icpi_s"] for c in calls) / proposals
    propose_s = sum(r["propose_s"] for r in replayed) / proposals
    rollouts_s = sum(r["rollout_s"] for r in replayed)
    overhead_s = (replay_s - rollouts_s) / proposals
    same = [without_timings(a) == without_timings(b) for a, b in zip(real, replayed, strict=True)]
    print("\n2. ICPI's own work per proposal (replay with instant replies)")
    print(f" model time per proposal (real run): {model_s:.3f} s")
    print(f" ICPI's propose() without the model: {1000 * propose_s:.2f} ms per proposal = "
          f"{100 * propose_s / model_s:.3f} % of the model time")  # fmt: skip
    print(
        f" whole replay minus rollouts (propose + recording + run setup): "
        f"{1000 * overhead_s:.2f} ms per proposal = {100 * overhead_s / model_s:.3f} %"
    )
    print(f" (real run {real_s:.1f} s wall, replay {replay_s:.2f} s; replayed records equal "
          f"the real run's but for timings: {all(same)})")  # fmt: skip


if __name__ == "__main__":
    main()
