"""The server answers its routes only, refuses every path outside them, binds 127.0.0.1."""

from __future__ import annotations

import http.client
import json
import select
import socket
import time
from pathlib import Path

import pytest

from uavmrta.supervise import server as server_module
from uavmrta.supervise.server import DEFAULT_HOST, SupervisionServer


@pytest.fixture(scope="module")
def server():
    s = SupervisionServer({"scene": {"name": "x"}}, port=0).start()
    yield s
    s.stop()


def get(server, path, method="GET"):
    connection = http.client.HTTPConnection(*server.address, timeout=5)
    connection.putrequest(method, path, skip_host=False, skip_accept_encoding=True)
    connection.endheaders()
    response = connection.getresponse()
    body = response.read()
    connection.close()
    return response.status, body


def test_binds_loopback_by_default(server):
    assert DEFAULT_HOST == "127.0.0.1" and server.address[0] == "127.0.0.1"


def test_serves_the_page_its_assets_and_documents(server):
    status, body = get(server, "/")
    assert status == 200 and b"<svg" in body and b"/static/app.js" in body
    for asset in ("app.js", "style.css", "index.html"):
        assert get(server, f"/static/{asset}")[0] == 200
    status, body = get(server, "/api/scene")
    assert status == 200 and json.loads(body) == {"name": "x"}
    assert get(server, "/api/scene", method="HEAD") == (200, b"")


@pytest.mark.parametrize(
    "path",
    [
        "/../server.py",
        "/static/../server.py",
        "/static/../../../../etc/passwd",
        "/static/%2e%2e/server.py",
        "/static/%2E%2E/%2E%2E/cli.py",
        "/static/..%2fserver.py",
        "/static/%2e%2e%2fserver.py",
        "/%2e%2e%2f%2e%2e%2fetc%2fpasswd",
        "/static/..%5cserver.py",
        "/static/..\\server.py",
        "/static/%252e%252e/server.py",
        "/static/app.js%00.html",
        "//etc/passwd",
        "/static/",
        "/static",
        "/api/../static/app.js",
        "/server.py",
        "/replay.py",
        "/etc/passwd",
        "/static/./app.js/..",
    ],
)
def test_refuses_paths_outside_what_it_serves(server, path):
    status, body = get(server, path)
    assert status in (400, 404)
    assert b"import" not in body and b"root:" not in body and b"function" not in body


def test_other_methods_are_not_allowed(server):
    assert get(server, "/", method="POST")[0] == 501


def test_every_answer_confines_the_page_to_this_server(server):
    # default-src 'self': no inline script or style attribute, no other origin.
    for path in ("/", "/static/app.js", "/api/scene"):
        connection = http.client.HTTPConnection(*server.address, timeout=5)
        connection.request("GET", path)
        response = connection.getresponse()
        response.read()
        connection.close()
        assert response.getheader("Content-Security-Policy") == "default-src 'self'", path
    page_script = (Path(server_module.__file__).parent / "static" / "app.js").read_text("utf-8")
    assert "innerHTML" not in page_script and "style:" not in page_script


def _raw(address, data: bytes) -> bytes:
    with socket.create_connection(address, timeout=5) as s:
        s.sendall(data)
        chunks = []
        while chunk := s.recv(65536):
            chunks.append(chunk)
    return b"".join(chunks)


@pytest.mark.parametrize("host", ["evil.example", "evil.example:8765", "127.0.0.1.nip.io"])
def test_a_foreign_host_header_is_refused(server, host):
    # DNS rebinding: an attacker's name resolving to 127.0.0.1 must not read the mission.
    answer = _raw(server.address, f"GET /api/scene HTTP/1.1\r\nHost: {host}\r\n\r\n".encode())
    assert answer.startswith(b"HTTP/1.0 421") and b'"name"' not in answer


@pytest.mark.parametrize("host", ["127.0.0.1", "localhost:8765", "[::1]:8765", None])
def test_loopback_host_headers_are_answered(server, host):
    header = "" if host is None else f"Host: {host}\r\n"
    answer = _raw(server.address, f"GET /api/scene HTTP/1.0\r\n{header}\r\n".encode())
    assert answer.startswith(b"HTTP/1.0 200") and answer.endswith(b'{"name":"x"}')


def test_a_path_that_is_not_utf8_is_a_400_without_a_traceback(server, capfd):
    answer = _raw(server.address, b"GET /%ff HTTP/1.0\r\n\r\n")
    assert answer.startswith(b"HTTP/1.0 400")
    assert "Traceback" not in capfd.readouterr().err


def test_connections_past_the_bound_are_closed_and_slots_come_back():
    s = SupervisionServer({"scene": {"name": "x"}}, port=0, max_connections=4, timeout_s=30.0)
    s.start()
    idle = [socket.create_connection(s.address, timeout=5) for _ in range(12)]
    try:
        closed: set[socket.socket] = set()
        deadline = time.monotonic() + 10.0  # generous: a busy machine accepts late
        while len(closed) < 8 and time.monotonic() < deadline:
            readable, _, _ = select.select([c for c in idle if c not in closed], [], [], 0.1)
            closed |= {c for c in readable if c.recv(1) == b""}
        assert len(closed) == 8  # closed without a thread; four held (they wait 30 s)
        assert not select.select([c for c in idle if c not in closed], [], [], 0.2)[0]
    finally:
        for c in idle:
            c.close()
    try:
        deadline = time.monotonic() + 10.0  # the held four end when their clients go
        while time.monotonic() < deadline:
            try:
                assert get(s, "/api/scene")[0] == 200
                break
            except (ConnectionError, AssertionError, TimeoutError):
                time.sleep(0.1)
        else:
            raise AssertionError("no slot came back")
    finally:
        s.stop()


def test_a_silent_connection_is_closed_after_the_request_timeout():
    s = SupervisionServer({"scene": {"name": "x"}}, port=0, timeout_s=0.3)
    s.start()
    try:
        with socket.create_connection(s.address, timeout=10) as c:
            assert c.recv(1) == b""  # closed by the server, long before the client's 10 s
    finally:
        s.stop()
