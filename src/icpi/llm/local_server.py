"""The embedded model as a local OpenAI-compatible HTTP server (xllamacpp's llama.cpp server).

For trying an endpoint without one, for running many episodes at once against several server
slots (``n_parallel``), and for tests::

    python -m icpi.llm.local_server --parallel 4 --port 8080
    icpi benchmark --preset quickstart --model openai-text:gemma@http://127.0.0.1:8080/v1

or from Python, as a child process that stops with the context::

    with LocalServer(n_parallel=4) as server:
        model = make_model(f"openai-text:gemma@{server.url}")

Each of the `n_parallel` slots has a context of `n_ctx` tokens (the server's total context is
``n_parallel * n_ctx``); requests beyond the free slots wait in the server's queue. The server
uses `threads` CPU threads for all slots together (default: as the embedded model).

Both APIs are served: ``/v1/completions`` (raw, spec ``openai-text:gemma@URL``: what the base
model is good at) and ``/v1/chat/completions`` (spec ``openai:gemma@URL``), each answering
with ``usage`` (llama.cpp's token counts) and ``system_fingerprint`` (its build). Chat
messages are laid out with `chat_template`, one of llama.cpp's built-in template names
(default `DEFAULT_CHAT_TEMPLATE`, "gemma": the Gemma turn format ``<start_of_turn>user ...
<end_of_turn>``). The shipped GGUF of the base model holds no template of its own, and
llama.cpp would then fall back to chatml, whose ``<|im_start|>`` markers Gemma's tokenizer
reads as plain text (its greedy reply to an ICPI prompt was ``<|im_end|>``). A base model
answers chat poorly either way: with the Gemma template and no grammar its greedy reply to an
ICPI prompt repeated the prompt's first sentence; constrained by the method's grammar it
answered three numbers. The name is given to llama.cpp as a built-in name, not as a Jinja
template (with Jinja on, llama.cpp reads the bare word "gemma" as a template whose text is
the word itself, and the prompt disappears).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import threading
import time
import urllib.request
from collections import deque

from icpi.llm.base import LLMError
from icpi.llm.embedded import CACHE_RAM_MIB, DEFAULT_CONTEXT, DEFAULT_THREADS, THREADS_ENV

#: seconds to wait for the child process to load the model and answer /health
DEFAULT_STARTUP_TIMEOUT = 300.0
#: llama.cpp's built-in chat template used for /v1/chat/completions (module docstring)
DEFAULT_CHAT_TEMPLATE = "gemma"
_READY = "icpi-local-server listening "


def server_params(
    n_parallel: int,
    threads: int,
    n_ctx: int,
    port: int = 0,
    chat_template: str = DEFAULT_CHAT_TEMPLATE,
) -> object:
    """xllamacpp `CommonParams` for the embedded GGUF with `n_parallel` slots on 127.0.0.1,
    chat laid out with llama.cpp's built-in template `chat_template`."""
    import xllamacpp

    from icpi.llm.embedded import gguf_path

    params = xllamacpp.CommonParams()
    params.model.path = str(gguf_path())
    params.n_parallel = int(n_parallel)
    params.n_ctx = int(n_ctx) * int(n_parallel)
    params.cpuparams.n_threads = int(threads)
    params.cpuparams_batch.n_threads = int(threads)
    params.cache_prompt = True
    params.cache_ram_mib = CACHE_RAM_MIB
    params.warmup = False
    params.verbosity = -1
    params.port = int(port)
    params.n_threads_http = max(4, 2 * int(n_parallel))
    params.chat_template = str(chat_template)
    params.use_jinja = False  # a built-in template name, not Jinja source (module docstring)
    return params


class LocalServer:
    """xllamacpp's HTTP server with the embedded model, in a child process.

    `url` is the OpenAI base URL (``http://127.0.0.1:PORT/v1``) once `start` returned.
    `threads` defaults to ``$ICPI_LLM_THREADS``, then the embedded model's default;
    `chat_template` names llama.cpp's built-in chat template.
    """

    def __init__(
        self,
        n_parallel: int = 1,
        *,
        threads: int | None = None,
        n_ctx: int = DEFAULT_CONTEXT,
        port: int = 0,
        startup_timeout: float = DEFAULT_STARTUP_TIMEOUT,
        chat_template: str = DEFAULT_CHAT_TEMPLATE,
    ) -> None:
        if n_parallel < 1:
            raise LLMError(f"n_parallel must be at least 1, got {n_parallel}")
        if threads is None:
            env = os.environ.get(THREADS_ENV, "").strip()
            threads = int(env) if env.isdigit() and int(env) > 0 else DEFAULT_THREADS
        self.n_parallel = int(n_parallel)
        self.threads = int(threads)
        self.n_ctx = int(n_ctx)
        self.port = int(port)
        self.startup_timeout = float(startup_timeout)
        self.chat_template = str(chat_template)
        self.address: str | None = None
        self._process: subprocess.Popen | None = None
        self._log: deque[str] = deque(maxlen=50)

    @property
    def url(self) -> str:
        if self.address is None:
            raise LLMError("the local server is not started")
        return f"{self.address}/v1"

    def start(self) -> LocalServer:
        if self._process is not None:
            return self
        command = [
            sys.executable, "-m", "icpi.llm.local_server",
            "--parallel", str(self.n_parallel), "--threads", str(self.threads),
            "--ctx", str(self.n_ctx), "--port", str(self.port), "--exit-with-stdin",
            "--chat-template", self.chat_template,
        ]  # fmt: skip
        self._process = subprocess.Popen(
            command,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        found = threading.Event()

        def read() -> None:
            assert self._process is not None and self._process.stdout is not None
            for line in self._process.stdout:
                self._log.append(line.rstrip())
                if line.startswith(_READY):
                    self.address = line[len(_READY) :].strip().rstrip("/")
                    found.set()
            found.set()

        threading.Thread(target=read, daemon=True).start()
        deadline = time.monotonic() + self.startup_timeout
        if not found.wait(self.startup_timeout) or self.address is None:
            self.close()
            raise LLMError(f"the local model server did not start: {self._tail()}")
        while time.monotonic() < deadline:
            try:
                with urllib.request.urlopen(f"{self.address}/health", timeout=5) as response:
                    if response.status == 200:
                        return self
            except OSError:
                pass
            if self._process.poll() is not None:
                break
            time.sleep(0.1)
        self.close()
        raise LLMError(f"the local model server at {self.address} never became healthy: "
                       f"{self._tail()}")  # fmt: skip

    def close(self) -> None:
        process, self._process = self._process, None
        if process is None:
            return
        if process.stdin is not None:
            try:
                process.stdin.close()  # the child exits when its stdin closes
            except OSError:
                pass
        try:
            process.wait(timeout=15)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(timeout=15)

    def _tail(self) -> str:
        return " | ".join(self._log) or "(no output)"

    def __enter__(self) -> LocalServer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"LocalServer(n_parallel={self.n_parallel}, threads={self.threads}, " \
               f"address={self.address!r})"  # fmt: skip


def main(argv: list[str] | None = None) -> None:
    """Serve until Ctrl-C (or, with --exit-with-stdin, until stdin closes)."""
    parser = argparse.ArgumentParser(
        prog="python -m icpi.llm.local_server",
        description="Serve the embedded model over llama.cpp's OpenAI-compatible HTTP API.",
    )
    parser.add_argument("--parallel", type=int, default=1, help="server slots (default 1)")
    parser.add_argument("--threads", type=int, default=DEFAULT_THREADS, help="CPU threads")
    parser.add_argument("--ctx", type=int, default=DEFAULT_CONTEXT, help="tokens per slot")
    parser.add_argument("--port", type=int, default=0, help="port on 127.0.0.1 (0: any free)")
    parser.add_argument(
        "--chat-template",
        default=DEFAULT_CHAT_TEMPLATE,
        help=f"llama.cpp's built-in chat template for /v1/chat/completions "
        f"(default {DEFAULT_CHAT_TEMPLATE}; e.g. chatml)",
    )
    parser.add_argument(
        "--exit-with-stdin", action="store_true", help="stop when stdin closes (a parent's pipe)"
    )
    args = parser.parse_args(argv)
    import xllamacpp

    params = server_params(args.parallel, args.threads, args.ctx, args.port, args.chat_template)
    server = xllamacpp.Server(params)
    address = str(server.listening_address).rstrip("/")
    if not address.startswith("http"):
        address = f"http://{address}"
    print(f"{_READY}{address}", flush=True)
    print(
        f"OpenAI base URL: {address}/v1 ({args.parallel} slots; raw completion: --model "
        f"openai-text:gemma@{address}/v1, chat ({args.chat_template} template): --model "
        f"openai:gemma@{address}/v1); stop with Ctrl-C",
        flush=True,
    )
    try:
        if args.exit_with_stdin:
            sys.stdin.read()
        else:
            threading.Event().wait()
    except KeyboardInterrupt:
        pass


if __name__ == "__main__":  # pragma: no cover
    main()
