"""The live page's server: the standard library's ``http.server`` in a thread, on the loopback
interface only, sending each update to the page as a server-sent event (docs/live.md).

``/`` is the page (:mod:`.page`, no external assets), ``/events`` the event stream (the latest
update on connecting, then every update in order: one per frame), ``/state`` the latest
update as JSON (for a client without EventSource). Only 127.0.0.1 is bound, a connection
from any other address is refused, and a request whose ``Host`` is not the loopback address
or ``localhost`` gets 403 (a page elsewhere cannot reach the view through DNS rebinding).
"""

from __future__ import annotations

import ipaddress
import json
import math
import socket
import threading
from collections import deque
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

from ..defaults import LIVE_HOST
from ..errors import InputError
from .page import PAGE

#: updates kept for a client that has fallen behind (a few passes of frames)
HISTORY = 4096
#: s between keep-alive comments on an idle event stream
KEEPALIVE_S = 10.0


def clean(value):
    """``value`` with every non-finite float as None (JSON has no NaN; the page's parser
    would refuse it)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [clean(v) for v in value]
    return value


class Feed:
    """The updates a watcher publishes, numbered from 1, for every client to take in order."""

    def __init__(self):
        self.updates: deque = deque(maxlen=HISTORY)
        self.count = 0
        self.closed = False
        self._cond = threading.Condition()

    def publish(self, update: dict) -> None:
        data = json.dumps(clean(update), allow_nan=False, separators=(",", ":"))
        with self._cond:
            self.count += 1
            self.updates.append((self.count, data))
            self._cond.notify_all()

    def close(self) -> None:
        with self._cond:
            self.closed = True
            self._cond.notify_all()

    def latest(self) -> tuple[int, str] | None:
        with self._cond:
            return self.updates[-1] if self.updates else None

    def after(self, number: int, timeout: float) -> list[tuple[int, str]]:
        """The updates numbered above ``number`` (waits up to ``timeout`` s for one)."""
        with self._cond:
            self._cond.wait_for(lambda: self.count > number or self.closed, timeout)
            return [(n, d) for n, d in self.updates if n > number]


def require_loopback(host: str) -> None:
    """Refuse to serve on anything but the loopback interface."""
    try:
        ok = ipaddress.ip_address(host).is_loopback
    except ValueError:
        ok = host == "localhost"
    if not ok:
        raise InputError(f"live view host {host}: the page is served on the loopback "
                         f"interface only ({LIVE_HOST}); open it on this machine, or forward "
                         "the port with ssh -L")


class Handler(BaseHTTPRequestHandler):
    server_version = "shaketest-live"
    feed: Feed  # set on the class made by serve()

    def log_message(self, format, *args):  # noqa: A002  (the base class's name)
        pass  # a page polling must not write to the run's terminal

    def _allowed(self) -> bool:
        if not ipaddress.ip_address(self.client_address[0]).is_loopback:
            return False
        host = (self.headers.get("Host") or "").rsplit(":", 1)[0].strip("[]")
        try:
            return ipaddress.ip_address(host).is_loopback
        except ValueError:
            return host == "localhost"

    def _send(self, code: int, body: bytes, ctype: str) -> None:
        self.send_response(code)
        self.send_header("Content-Type", ctype)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        self.end_headers()
        self.wfile.write(body)

    def do_GET(self):  # noqa: N802  (http.server's name)
        if not self._allowed():
            return self._send(403, b"the live view answers on 127.0.0.1 only\n", "text/plain")
        path = self.path.split("?", 1)[0]
        if path == "/":
            return self._send(200, PAGE.encode(), "text/html; charset=utf-8")
        if path == "/state":
            latest = self.server.feed.latest()
            return self._send(200, (latest[1] if latest else "{}").encode(),
                              "application/json")
        if path == "/events":
            return self._events()
        return self._send(404, b"not found\n", "text/plain")

    def _events(self) -> None:
        feed = self.server.feed
        latest = feed.latest()  # before the client hears back: nothing after it is missed
        self.send_response(200)
        self.send_header("Content-Type", "text/event-stream")
        self.send_header("Cache-Control", "no-store")
        self.end_headers()
        sent = 0
        try:
            if latest is not None:
                self._event(*latest)
                sent = latest[0]
            while not (feed.closed and sent >= feed.count):
                batch = feed.after(sent, KEEPALIVE_S)
                if not batch:
                    self.wfile.write(b": keep-alive\n\n")
                for number, data in batch:
                    self._event(number, data)
                    sent = number
                self.wfile.flush()
            self.wfile.write(b"event: closed\ndata: {}\n\n")
            self.wfile.flush()
        except (BrokenPipeError, ConnectionResetError):
            pass  # the page was closed: nothing to do, the run goes on

    def _event(self, number: int, data: str) -> None:
        self.wfile.write(f"id: {number}\ndata: {data}\n\n".encode())


class LiveServer(ThreadingHTTPServer):
    daemon_threads = True  # an open page never keeps the viewer alive
    allow_reuse_address = True

    def __init__(self, feed: Feed, sock: socket.socket):
        super().__init__(sock.getsockname()[:2], Handler, bind_and_activate=False)
        self.socket.close()
        self.socket = sock
        self.server_address = sock.getsockname()[:2]
        self.feed = feed

    @property
    def url(self) -> str:
        host, port = self.server_address
        return f"http://{host}:{port}/"


def listening_socket(port: int, host: str = LIVE_HOST) -> socket.socket:
    """A socket listening on ``host:port`` (loopback only; port 0: any free one).

    Raises
    ------
    InputError
        If the host is not the loopback interface or the port is taken.
    """
    require_loopback(host)
    try:
        return socket.create_server((host, port))
    except OSError as exc:
        raise InputError(f"--live-port {port}: cannot listen on {host}:{port} ({exc.strerror}); "
                         "choose another port, or 0 for any free one") from exc


def serve(feed: Feed, sock: socket.socket) -> LiveServer:
    """Serve ``feed`` on the listening ``sock`` from a daemon thread; returns the server
    (``shutdown()`` stops it)."""
    server = LiveServer(feed, sock)
    threading.Thread(target=server.serve_forever, name="live-view", daemon=True).start()
    return server
