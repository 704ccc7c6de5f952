"""The server answers its routes only, refuses every path outside them, binds 127.0.0.1."""

from __future__ import annotations

import http.client
import json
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
