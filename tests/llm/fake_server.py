"""A tiny OpenAI-style /v1/completions server on 127.0.0.1 for the backend tests."""

from __future__ import annotations

import json
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer


class FakeServer:
    """Serves /v1/completions on 127.0.0.1; records request bodies; answer set per test."""

    def __init__(self):
        self.requests: list[dict] = []
        self.status = 200
        self.body: object = None
        self.text = " 0.004 -0.011 -0.060"
        outer = self

        class Handler(BaseHTTPRequestHandler):
            def do_POST(self):  # noqa: N802 - http.server's name
                length = int(self.headers.get("Content-Length", 0))
                request = json.loads(self.rfile.read(length))
                outer.requests.append(
                    {"path": self.path, "auth": self.headers.get("Authorization"), **request}
                )
                body = (
                    outer.body
                    if outer.body is not None
                    else {
                        "id": "cmpl-1",
                        "object": "text_completion",
                        "created": 0,
                        "model": request.get("model"),
                        "choices": [
                            {
                                "text": outer.text,
                                "index": 0,
                                "logprobs": None,
                                "finish_reason": "stop",
                            }
                        ],
                    }
                )
                data = body.encode() if isinstance(body, str) else json.dumps(body).encode()
                self.send_response(outer.status)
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
