"""The live page's server (shaketest/live/server.py) and `shaketest watch`: loopback only, every
update delivered in order as a server-sent event, a bad path refused in one line."""

from __future__ import annotations

import http.client
import json

import pytest
from cli_helpers import run_cli

from shaketest.errors import InputError
from shaketest.live.server import Feed, listening_socket, require_loopback, serve


@pytest.fixture
def server():
    feed = Feed()
    srv = serve(feed, listening_socket(0))
    yield feed, srv
    feed.close()
    srv.shutdown()


def _get(srv, path, host=None):
    conn = http.client.HTTPConnection(*srv.server_address, timeout=30)
    conn.request("GET", path, headers={"Host": host} if host else {})
    return conn, conn.getresponse()


def test_only_the_loopback_interface_is_served():
    for host in ("0.0.0.0", "192.168.1.10", "example.org", "::"):
        with pytest.raises(InputError, match=r"loopback interface only"):
            require_loopback(host)
    for host in ("127.0.0.1", "::1", "localhost"):
        require_loopback(host)
    with pytest.raises(InputError, match=r"^live view host 0\.0\.0\.0: "):
        listening_socket(0, "0.0.0.0")


def test_the_listening_socket_is_on_127_0_0_1(server):
    _, srv = server
    assert srv.server_address[0] == "127.0.0.1" and srv.url.startswith("http://127.0.0.1:")


def test_a_port_in_use_is_refused_in_one_line(server):
    _, srv = server
    with pytest.raises(InputError, match=rf"^--live-port {srv.server_address[1]}: cannot "
                                         r"listen .*choose another port, or 0"):
        listening_socket(srv.server_address[1])


def test_a_foreign_host_header_is_refused(server):
    _, srv = server
    _, r = _get(srv, "/", host="attacker.example:80")  # DNS rebinding: refused
    assert r.status == 403
    _, r = _get(srv, "/", host=f"localhost:{srv.server_address[1]}")
    assert r.status == 200 and b"<canvas" in r.read()


def test_the_page_loads_nothing_from_elsewhere(server):
    _, srv = server
    _, r = _get(srv, "/")
    page = r.read().decode()
    for external in ("http://", "https://", "//cdn", "src=\"http", "@import"):
        assert external not in page
    assert 'href="data:,"' in page  # no favicon request either


def test_every_update_is_sent_in_order(server):
    feed, srv = server
    feed.publish({"seq": 0, "x": float("nan")})
    conn, r = _get(srv, "/events")
    assert r.status == 200 and r.getheader("Content-Type") == "text/event-stream"
    for k in range(1, 6):
        feed.publish({"seq": k})
    feed.close()
    body = r.read().decode()  # the stream ends when the feed closes
    data = [json.loads(line[6:]) for line in body.splitlines() if line.startswith("data: {\"")]
    assert data == [{"seq": 0, "x": None}] + [{"seq": k} for k in range(1, 6)]  # NaN: null
    assert body.rstrip().endswith("event: closed\ndata: {}")
    _, r = _get(srv, "/state")
    assert json.loads(r.read()) == {"seq": 5}
    _, r = _get(srv, "/nothing")
    assert r.status == 404


def test_watch_refuses_a_bad_path_in_one_line(tmp_path, capsys):
    code, _, err = run_cli(["watch", tmp_path / "no-such-folder" / "run.h5"], capsys)
    assert code != 0
    line = [ln for ln in err.splitlines() if ln.strip()]
    assert len(line) == 1 and "does not exist" in line[0] and "--live" in line[0], err
    (tmp_path / "run.h5").write_bytes(b"not live")
    code, _, err = run_cli(["watch", tmp_path / "run.h5"], capsys)
    assert code != 0 and "has no live channel (run.h5.live beside it)" in err


def test_a_viewer_that_dies_never_stops_the_test(tmp_path):
    import numpy as np

    from shaketest.backends import make_backend
    from shaketest.backends.interface import play_drive
    from shaketest.live.channel import ChannelReader
    from shaketest.live.run import live_view
    from shaketest.signals.trace import Trace

    out = tmp_path / "play.h5"
    said = []
    backend = make_backend("sim", plant="lab")
    with live_view(out, "play", page=True, port=0, say=said.append) as view, backend:
        view.viewer.kill()  # the viewer this test started: gone before the table moves
        view.viewer.wait(timeout=60)
        drive = Trace(np.zeros(3000), backend.info.fs, "m", "drive")
        response = play_drive(backend, drive, frame_samples=1000)
    assert response.npts == 3000
    assert said and said[0].startswith("live view: http://127.0.0.1:")
    kinds = [r["t"] for r in ChannelReader(tmp_path / "play.h5.live").read()]
    assert kinds == ["run", "play", "frame", "frame", "frame", "end"]
