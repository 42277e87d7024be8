"""A tiny OpenAI-style server on 127.0.0.1 for the backend tests: /v1/completions (raw) and
/v1/chat/completions (chat) answer the same `text` in their own shapes, with ``usage`` and
``system_fingerprint``. What only OpenAI does (404 for the wrong API, refused parameters) is
`fake_openai.FakeOpenAI`."""

from __future__ import annotations

import json
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer


class FakeServer:
    """Serves /v1/completions on 127.0.0.1; records request bodies; answer set per test."""

    def __init__(self):
        self.requests: list[dict] = []
        self.status = 200
        self.body: object = None
        self.text = " 0.004 -0.011 -0.060"
        #: when set, the reply text is reply(request body) instead of `text`
        self.reply = None
        #: seconds each answer waits (lets concurrent requests overlap)
        self.delay = 0.0
        #: path -> JSON body answered to a GET (e.g. "/v1/models"); others get 404
        self.pages: dict[str, object] = {}
        #: most requests in progress at once
        self.peak = 0
        self._busy = 0
        self._lock = threading.Lock()
        outer = self

        class Handler(BaseHTTPRequestHandler):
            def do_POST(self):  # noqa: N802 - http.server's name
                length = int(self.headers.get("Content-Length", 0))
                request = json.loads(self.rfile.read(length))
                with outer._lock:
                    outer.requests.append(
                        {"path": self.path, "auth": self.headers.get("Authorization"), **request}
                    )
                    outer._busy += 1
                    outer.peak = max(outer.peak, outer._busy)
                if outer.delay:
                    time.sleep(outer.delay)
                with outer._lock:
                    outer._busy -= 1
                text = outer.reply(request) if outer.reply is not None else outer.text
                chat = self.path.endswith("/chat/completions")
                shown = request.get("messages") if chat else request.get("prompt")
                usage = {
                    "prompt_tokens": len(json.dumps(shown)) // 4,
                    "completion_tokens": max(1, len(str(text)) // 4),
                }
                usage["total_tokens"] = usage["prompt_tokens"] + usage["completion_tokens"]
                choice = (
                    {"index": 0, "message": {"role": "assistant", "content": text}}
                    if chat
                    else {"text": text, "index": 0, "logprobs": None}
                )
                body = (
                    outer.body
                    if outer.body is not None
                    else {
                        "id": "cmpl-1",
                        "object": "chat.completion" if chat else "text_completion",
                        "created": 0,
                        "model": request.get("model"),
                        "system_fingerprint": "fp_fake",
                        "choices": [{**choice, "finish_reason": "stop"}],
                        "usage": usage,
                    }
                )
                data = body.encode() if isinstance(body, str) else json.dumps(body).encode()
                self.send_response(outer.status)
                self.send_header("Content-Type", "application/json")
                self.send_header("Content-Length", str(len(data)))
                self.end_headers()
                self.wfile.write(data)

            def do_GET(self):  # noqa: N802
                with outer._lock:
                    outer.requests.append({"path": self.path, "method": "GET"})
                if self.path not in outer.pages:
                    self.send_error(404)
                    return
                data = json.dumps(outer.pages[self.path]).encode()
                self.send_response(200)
                self.send_header("Content-Type", "application/json")
                self.send_header("Content-Length", str(len(data)))
                self.end_headers()
                self.wfile.write(data)

            def log_message(self, *args):
                pass

        self.httpd = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.url = f"http://127.0.0.1:{self.httpd.server_address[1]}/v1"
        self.thread = threading.Thread(target=self.httpd.serve_forever, args=(0.05,), daemon=True)
        self.thread.start()

    def close(self):
        self.httpd.shutdown()
        self.httpd.server_close()
