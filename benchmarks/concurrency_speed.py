"""LLM proposals per second with 1, 2, 4, 8 episodes in flight against one local server.

    python benchmarks/concurrency_speed.py                   # ICPI on slide, 8 server slots
    python benchmarks/concurrency_speed.py --levels 1 2 4 --instances 6 --iterations 2
    python benchmarks/concurrency_speed.py --latency 5      # as if the server were far away

Starts the embedded model as a local OpenAI-compatible server with several slots
(`icpi.llm.local_server.LocalServer`), then runs the same kind of benchmark (one LLM method on
one task, the response cache off) with ``--concurrency`` N for each N: N episodes in threads,
each sequential inside. Every level gets its own held-out instances (the server keeps each
slot's last prompt, so repeating the same prompts would flatter the later levels). Prints
LLM proposals per second of wall time and the ratio to N = 1.

`--latency S` puts a proxy on 127.0.0.1 in front of the server that holds every completion
request S seconds before forwarding it: the round trip of a remote endpoint, where the time of
a request is mostly waiting and episodes in flight overlap their waits. Without it the local
server's CPU threads are the limit, and several slots share them.
"""

from __future__ import annotations

import argparse
import contextlib
import http.client
import tempfile
import threading
import time
from collections.abc import Iterator
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from urllib.parse import urlparse


def _queries(info: dict | None) -> int:
    """Model queries behind one proposal (its recorded attempts; 1 when it says nothing)."""
    attempts = (info or {}).get("attempts", 1)
    return len(attempts) if isinstance(attempts, list) else int(attempts)


@contextlib.contextmanager
def delaying_proxy(upstream: str, seconds: float) -> Iterator[str]:
    """A proxy URL that forwards to `upstream` (an OpenAI-style base URL), holding each POST
    `seconds` first; GETs (the server-kind probe) pass at once."""
    target = urlparse(upstream)

    class Handler(BaseHTTPRequestHandler):
        def _forward(self, method: str) -> None:
            body = self.rfile.read(int(self.headers.get("Content-Length") or 0))
            if method == "POST":
                time.sleep(seconds)
            conn = http.client.HTTPConnection(target.hostname, target.port, timeout=3600)
            headers = {k: v for k, v in self.headers.items() if k.lower() != "host"}
            conn.request(method, self.path, body=body or None, headers=headers)
            answer = conn.getresponse()
            data = answer.read()
            self.send_response(answer.status)
            for key, value in answer.getheaders():
                if key.lower() not in ("transfer-encoding", "connection", "content-length"):
                    self.send_header(key, value)
            self.send_header("Content-Length", str(len(data)))
            self.end_headers()
            self.wfile.write(data)
            conn.close()

        def do_POST(self) -> None:  # noqa: N802 - http.server's name
            self._forward("POST")

        def do_GET(self) -> None:  # noqa: N802
            self._forward("GET")

        def log_message(self, *args: object) -> None:
            pass

    server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
    server.daemon_threads = True
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}{target.path}"
    finally:
        server.shutdown()
        server.server_close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--task", default="slide")
    parser.add_argument("--method", default="icpi")
    parser.add_argument("--levels", type=int, nargs="+", default=[1, 2, 4, 8])
    parser.add_argument("--instances", type=int, default=8, help="episodes per level")
    parser.add_argument("--iterations", type=int, default=1)
    parser.add_argument("--slots", type=int, default=8, help="server slots (n_parallel)")
    parser.add_argument("--threads", type=int, default=None, help="server CPU threads")
    parser.add_argument("--latency", type=float, default=0.0,
                        help="seconds a proxy holds each request (a remote wait)")  # fmt: skip
    parser.add_argument("--timeout", type=float, default=900.0,
                        help="seconds a request may take (a busy machine is slow)")  # fmt: skip
    args = parser.parse_args()

    from icpi.experiments import (
        PlanRequest,
        SerialPool,
        ThreadPool,
        read_results,
        run_benchmark,
    )
    from icpi.llm.local_server import LocalServer

    rows = []
    with contextlib.ExitStack() as stack:
        server = stack.enter_context(LocalServer(n_parallel=args.slots, threads=args.threads))
        tmp = stack.enter_context(tempfile.TemporaryDirectory())
        url = server.url
        if args.latency > 0:
            url = stack.enter_context(delaying_proxy(server.url, args.latency))
        spec = f"openai-text:gemma@{url}"
        held = f", each request held {args.latency:g} s by a proxy" if args.latency else ""
        print(f"server {server.url}: {args.slots} slots, {server.threads} threads{held}; "
              f"{args.method} on {args.task}, {args.instances} episodes x K={args.iterations} "
              "per level")  # fmt: skip
        for i, level in enumerate(args.levels):
            request = PlanRequest(
                tasks=(args.task,),
                methods=(args.method,),
                models=(spec,),
                model_options={"cache": False, "timeout": args.timeout},
            )
            seeds = range(i * args.instances, (i + 1) * args.instances)
            pool = ThreadPool(level) if level > 1 else SerialPool()
            start = time.perf_counter()
            path = run_benchmark(request, instances=seeds, iterations=args.iterations,
                                 out=Path(tmp) / f"n{level}", pool=pool)  # fmt: skip
            wall = time.perf_counter() - start
            records = read_results(path)
            proposals = [r for r in records if r["iteration"] > 0]
            queries = sum(_queries(r["proposal"]) for r in proposals)
            rows.append((level, len(proposals), queries, wall))
            rate = len(proposals) / wall
            print(f"  concurrency {level}: {len(proposals)} proposals ({queries} queries) in "
                  f"{wall:.1f} s = {rate:.3f} proposals/s", flush=True)  # fmt: skip
    base = rows[0][1] / rows[0][3]
    print("| concurrency | proposals | queries | wall (s) | proposals/s | ratio to 1 |")
    print("|---:|---:|---:|---:|---:|---:|")
    for level, proposals, queries, wall in rows:
        rate = proposals / wall
        cells = [str(level), str(proposals), str(queries), f"{wall:.1f}", f"{rate:.3f}"]
        print("| " + " | ".join([*cells, f"{rate / base:.2f}"]) + " |")


if __name__ == "__main__":
    main()
