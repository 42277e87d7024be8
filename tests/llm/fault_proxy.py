"""A fault-injecting HTTP proxy on 127.0.0.1 in front of a real model server (tests only).

Each POST (a completion request) takes the next fault from `faults`, then `always` (when set,
once `after` POSTs have been forwarded); with none it is forwarded to the upstream server.
GETs (the server-kind probe) are always forwarded. Faults:

* ``"reset"``: read the request, close the connection without an answer;
* ``"hang"``: read the request and never answer (until the proxy closes);
* ``"500"`` / ``"503"`` / ``"400"`` ...: that HTTP status with an OpenAI-style error body;
* ``"429:S"``: HTTP 429 with ``Retry-After: S`` (seconds);
* ``"malformed"``: HTTP 200 whose body is not JSON;
* ``"cut"``: HTTP 200 announcing the upstream's body length, sending half of it, closing.

"Refused" (nothing listening) is a proxy that is not started yet: `reserve()` picks a free
port, `start()` listens on it later.
"""

from __future__ import annotations

import http.client
import json
import socket
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from urllib.parse import urlparse


class _Server(ThreadingHTTPServer):
    allow_reuse_address = True
    daemon_threads = True


class FaultProxy:
    def __init__(self, upstream_url: str) -> None:
        parsed = urlparse(upstream_url)
        self.upstream = (parsed.hostname, parsed.port)
        self.faults: list[str] = []
        #: the fault of every POST once `faults` is used up and `after` POSTs were forwarded
        self.always: str | None = None
        self.after = 0
        #: (method, path, fault or "forward") of every request seen
        self.seen: list[tuple[str, str, str]] = []
        #: POSTs that reached the upstream server
        self.forwarded = 0
        self._lock = threading.Lock()
        self._release = threading.Event()
        self._httpd: ThreadingHTTPServer | None = None
        with socket.socket() as sock:
            sock.bind(("127.0.0.1", 0))
            self.port = sock.getsockname()[1]

    @property
    def url(self) -> str:
        """The OpenAI base URL through the proxy."""
        return f"http://127.0.0.1:{self.port}/v1"

    def _next_fault(self, method: str, path: str) -> str:
        with self._lock:
            if method != "POST":
                fault = "forward"
            elif self.faults:
                fault = self.faults.pop(0)
            elif self.always and self.forwarded >= self.after:
                fault = self.always
            else:
                fault = "forward"
            self.seen.append((method, path, fault))
            if fault == "forward" and method == "POST":
                self.forwarded += 1
            return fault

    def _forward(self, method: str, path: str, headers: dict, body: bytes) -> tuple:
        conn = http.client.HTTPConnection(*self.upstream, timeout=600)
        try:
            conn.request(method, path, body=body or None, headers=headers)
            response = conn.getresponse()
            return response.status, response.getheader("Content-Type"), response.read()
        finally:
            conn.close()

    def start(self) -> FaultProxy:
        outer = self

        class Handler(BaseHTTPRequestHandler):
            protocol_version = "HTTP/1.1"

            def _handle(self, method: str) -> None:
                length = int(self.headers.get("Content-Length") or 0)
                body = self.rfile.read(length) if length else b""
                fault = outer._next_fault(method, self.path)
                if fault == "reset":
                    self.close_connection = True
                    self.connection.shutdown(socket.SHUT_RDWR)
                    return
                if fault == "hang":
                    outer._release.wait(120)
                    self.close_connection = True
                    return
                if fault == "malformed":
                    self._send(200, "application/json", b'{"choices": [{"text": "0.1 0.2')
                    return
                if fault.split(":")[0].isdigit():
                    status, _, retry_after = fault.partition(":")
                    error = {"error": {"message": f"injected {status}", "type": "server_error"}}
                    extra = {"Retry-After": retry_after} if retry_after else {}
                    self._send(int(status), "application/json", json.dumps(error).encode(), extra)
                    return
                headers = {
                    k: v
                    for k, v in self.headers.items()
                    if k.lower() in ("content-type", "authorization", "accept")
                }
                status, ctype, data = outer._forward(method, self.path, headers, body)
                if fault == "cut":
                    self.send_response(status)
                    self.send_header("Content-Type", ctype or "application/json")
                    self.send_header("Content-Length", str(len(data)))
                    self.end_headers()
                    self.wfile.write(data[: len(data) // 2])
                    self.wfile.flush()
                    self.close_connection = True
                    self.connection.shutdown(socket.SHUT_RDWR)
                    return
                self._send(status, ctype or "application/json", data)

            def _send(self, status: int, ctype: str, data: bytes, extra: dict | None = None):
                self.send_response(status)
                self.send_header("Content-Type", ctype)
                self.send_header("Content-Length", str(len(data)))
                for key, value in (extra or {}).items():
                    self.send_header(key, value)
                self.end_headers()
                self.wfile.write(data)

            def do_POST(self):  # noqa: N802 - http.server's name
                self._handle("POST")

            def do_GET(self):  # noqa: N802
                self._handle("GET")

            def log_message(self, *args):
                pass

        self._httpd = _Server(("127.0.0.1", self.port), Handler)
        threading.Thread(target=self._httpd.serve_forever, args=(0.05,), daemon=True).start()
        return self

    def start_after(self, seconds: float) -> threading.Timer:
        """Start listening `seconds` from now (until then connections are refused)."""
        timer = threading.Timer(seconds, self.start)
        timer.daemon = True
        timer.start()
        return timer

    def close(self) -> None:
        self._release.set()
        if self._httpd is not None:
            self._httpd.shutdown()
            self._httpd.server_close()
            self._httpd = None
