"""The supervision web server: the page, its assets, and the scene and replay as JSON.

A `ThreadingHTTPServer` that serves a fixed table of routes and nothing else: the page and its
three assets, read from the package (`importlib.resources`) at start, the JSON documents of
`uavmrta.supervise.replay` (fixed) or of `uavmrta.supervise.live` (computed per request), and
server-sent event streams (``text/event-stream``: ``event: NAME`` and ``data: JSON`` per
event, for the page's ``EventSource``). A request is looked up in that table by its exact path after
percent-decoding, so no path reaches the file system: ``/static/../x``, ``%2e%2e%2f`` and the
like are simply not in the table (404), and a path that decodes to a ``..`` segment, a
backslash or a NUL is refused outright (400). It binds 127.0.0.1 unless told otherwise.
"""

from __future__ import annotations

import importlib.resources
import ipaddress
import logging
import sys
import threading
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any
from urllib.parse import unquote, urlsplit

from uavmrta.files import json_text

logger = logging.getLogger(__name__)

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8765
CONTENT_SECURITY_POLICY = "default-src 'self'"
MAX_CONNECTIONS = 64
"""Connections served at once; more are closed at once (each holds a thread)."""
REQUEST_TIMEOUT_S = 10.0
"""A connection that sends no complete request in this time is closed."""

#: The page's assets shipped in the package, by the name they are served under.
ASSETS = {
    "index.html": "text/html; charset=utf-8",
    "app.js": "text/javascript; charset=utf-8",
    "style.css": "text/css; charset=utf-8",
}


@dataclass(frozen=True)
class Resource:
    """One response body and its media type."""

    body: bytes
    content_type: str


#: A JSON document computed on each request.
Dynamic = Callable[[], Any]
#: An event stream: given the server's stop event, yields (event name, JSON document) pairs.
Stream = Callable[[threading.Event], Iterator[tuple[str, Any]]]


def page_routes(documents: Mapping[str, Any]) -> dict[str, Resource]:
    """Return the fixed routes: ``/`` and ``/static/<asset>`` and ``/api/<name>`` per document."""
    static = importlib.resources.files("uavmrta.supervise") / "static"
    routes = {
        f"/static/{name}": Resource((static / name).read_bytes(), kind)
        for name, kind in ASSETS.items()
    }
    routes["/"] = routes["/index.html"] = routes["/static/index.html"]
    for name, document in documents.items():
        routes[f"/api/{name}"] = Resource(
            json_text(document, indent=None).encode(), "application/json"
        )
    return routes


def host_allowed(header: str | None, bound_host: str) -> bool:
    """Return whether a request's Host header may be answered: an IP literal, ``localhost``
    or the name the server was bound to, with any port.

    DNS rebinding points an attacker's domain name at 127.0.0.1, so a page of that domain could
    read the mission; it always sends its own name, which is refused here.
    """
    if header is None:
        return True  # HTTP/1.0 sends none, and a rebinding browser always does
    host = header.strip().lower()
    if host.startswith("["):  # [IPv6]:port
        host = host[1 : host.find("]")] if "]" in host else host
    elif host.count(":") == 1:
        host = host.rsplit(":", 1)[0]
    if host in ("localhost", bound_host.lower()):
        return True
    try:
        ipaddress.ip_address(host)
    except ValueError:
        return False
    return True


def _handler(
    routes: Mapping[str, Resource | Dynamic],
    streams: Mapping[str, Stream],
    stop: threading.Event,
    bound_host: str,
    timeout_s: float,
) -> type[BaseHTTPRequestHandler]:
    class Handler(BaseHTTPRequestHandler):
        server_version = "uavmrta-supervise"
        timeout = timeout_s

        def do_GET(self) -> None:
            self._respond(head_only=False)

        def do_HEAD(self) -> None:
            self._respond(head_only=True)

        def _respond(self, head_only: bool) -> None:
            if not host_allowed(self.headers.get("Host"), bound_host):
                self.send_error(HTTPStatus.MISDIRECTED_REQUEST, "unknown Host")
                return
            try:
                path = unquote(urlsplit(self.path).path, errors="strict")
            except UnicodeDecodeError:
                self.send_error(HTTPStatus.BAD_REQUEST, "path is not UTF-8")
                return
            if any(bad in path for bad in ("\\", "\x00")) or ".." in path.split("/"):
                self.send_error(HTTPStatus.BAD_REQUEST, "path outside what is served")
                return
            stream = streams.get(path)
            if stream is not None:
                self._stream(stream, head_only)
                return
            route = routes.get(path)
            if route is None:
                self.send_error(HTTPStatus.NOT_FOUND)
                return
            if isinstance(route, Resource):
                resource = route
            else:
                body = json_text(route(), indent=None).encode()
                resource = Resource(body, "application/json")
            self.send_response(HTTPStatus.OK)
            self.send_header("Content-Type", resource.content_type)
            self.send_header("Content-Length", str(len(resource.body)))
            self.send_header("Cache-Control", "no-store")
            self.send_header("X-Content-Type-Options", "nosniff")
            # Nothing but this server's own files runs or styles the page: no inline script,
            # no style attribute, no other origin (the page renders every name as text).
            self.send_header("Content-Security-Policy", CONTENT_SECURITY_POLICY)
            self.end_headers()
            if not head_only:
                self.wfile.write(resource.body)

        def _stream(self, events: Stream, head_only: bool) -> None:
            self.send_response(HTTPStatus.OK)
            self.send_header("Content-Type", "text/event-stream; charset=utf-8")
            self.send_header("Cache-Control", "no-store")
            self.send_header("X-Content-Type-Options", "nosniff")
            self.end_headers()
            if head_only:
                return
            try:
                self.wfile.write(b"retry: 1000\n\n")  # reconnect after 1 s, not the default 3
                for name, document in events(stop):
                    data = json_text(document, indent=None)
                    self.wfile.write(f"event: {name}\ndata: {data}\n\n".encode())
                    self.wfile.flush()
            except (BrokenPipeError, ConnectionResetError, ConnectionAbortedError):
                pass  # the page went away

        def log_message(self, format: str, *args: Any) -> None:
            logger.debug("%s " + format, self.address_string(), *args)

    return Handler


class _BoundedServer(ThreadingHTTPServer):
    """A threading server that serves at most ``max_connections`` at once (a connection past
    that is closed without a thread) and queues more for ``accept`` than the default 5."""

    daemon_threads = True
    request_queue_size = 128

    def __init__(
        self, address: tuple[str, int], handler: type[BaseHTTPRequestHandler], max_connections: int
    ) -> None:
        self._slots = threading.BoundedSemaphore(max_connections)
        super().__init__(address, handler)

    def process_request(self, request: Any, client_address: Any) -> None:
        if not self._slots.acquire(blocking=False):
            self.shutdown_request(request)
            return
        try:
            super().process_request(request, client_address)
        except BaseException:
            self._slots.release()
            raise

    def process_request_thread(self, request: Any, client_address: Any) -> None:
        try:
            super().process_request_thread(request, client_address)
        finally:
            self._slots.release()

    def handle_error(self, request: Any, client_address: Any) -> None:
        # One line, not socketserver's traceback on stderr: a client that vanished is not the
        # server's fault, and a bug still shows (with its traceback at debug level).
        logger.warning("request from %s failed: %s", client_address, sys.exc_info()[1])
        logger.debug("the failure", exc_info=True)


class SupervisionServer:
    """The server of one page; ``start`` serves in a thread, ``serve_forever`` in this one."""

    def __init__(
        self,
        documents: Mapping[str, Any],
        host: str = DEFAULT_HOST,
        port: int = DEFAULT_PORT,
        *,
        dynamic: Mapping[str, Dynamic] | None = None,
        streams: Mapping[str, Stream] | None = None,
        max_connections: int = MAX_CONNECTIONS,
        timeout_s: float = REQUEST_TIMEOUT_S,
        files: Mapping[str, Resource] | None = None,
    ) -> None:
        """Bind ``host:port`` with the routes of ``documents`` (fixed JSON), ``dynamic`` (JSON
        computed per request), ``streams`` (server-sent events) and ``files`` (fixed bodies
        held in memory, such as the background picture), each at ``/api/<name>``."""
        routes: dict[str, Resource | Dynamic] = dict(page_routes(documents))
        for name, resource in (files or {}).items():
            routes[f"/api/{name}"] = resource
        for name, make in (dynamic or {}).items():
            routes[f"/api/{name}"] = make
        paths = {f"/api/{name}": events for name, events in (streams or {}).items()}
        self._stop = threading.Event()
        handler = _handler(routes, paths, self._stop, host, timeout_s)
        self.httpd = _BoundedServer((host, port), handler, max_connections)
        self._thread: threading.Thread | None = None

    @property
    def address(self) -> tuple[str, int]:
        """Return the (host, port) bound; port 0 asked gives the one the system chose."""
        host, port = self.httpd.server_address[:2]
        return str(host), int(port)

    @property
    def url(self) -> str:
        """Return the page's URL."""
        host, port = self.address
        return f"http://{host}:{port}/"

    def start(self) -> SupervisionServer:
        """Serve in a background thread; return self."""
        self._thread = threading.Thread(target=self.httpd.serve_forever, daemon=True)
        self._thread.start()
        return self

    def serve_forever(self) -> None:
        """Serve until interrupted."""
        self.httpd.serve_forever()

    def stop(self) -> None:
        """Stop serving (event streams end within their period) and release the socket."""
        self._stop.set()
        self.httpd.shutdown()
        self.httpd.server_close()
        if self._thread is not None:
            self._thread.join(timeout=5)
