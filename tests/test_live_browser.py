"""The live page in a real browser, during a running `iterate` on the simulator: headless
Chromium, driven over its DevTools protocol (``--remote-debugging-pipe``, standard library
only), loads the page, receives an update for every frame the run measures while the run is
measuring, shows every item (accelerations, error, drive, running criteria, convergence,
interlock margins, the transmissibility panel) and logs no console error.

Skipped, with a message, where Chromium is not installed (Debian: ``apt-get install
chromium``).
"""

from __future__ import annotations

import json
import os
import queue
import re
import subprocess
import sys
import threading
import time

import pytest
from test_report_browser import CHROMIUM

from shaketest.live.channel import ChannelReader

pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="headless Chromium is not installed "
                                "(apt-get install chromium); the live page was not checked "
                                "in a browser")

#: the longest any step may take on a loaded machine, s (a hang fails, a slow machine passes)
PATIENCE = 600
SHAKETEST = [sys.executable, "-c", "from shaketest.cli.entry import main; main()"]


class Browser:
    """Headless Chromium and its DevTools protocol over a pipe (fds 3 and 4, NUL-ended JSON)."""

    def __init__(self, profile):
        to_browser, self._cmd_w = os.pipe()
        self._evt_r, from_browser = os.pipe()

        def fds():  # chromium reads commands on fd 3 and writes answers on fd 4
            high = os.dup(to_browser), os.dup(from_browser)  # the pipes may be fds 3 or 4
            os.dup2(high[0], 3)
            os.dup2(high[1], 4)

        self.proc = subprocess.Popen(
            [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
             "--no-first-run", "--disable-background-networking", "--disable-component-update",
             "--disable-sync", f"--user-data-dir={profile}", "--remote-debugging-pipe",
             "about:blank"], preexec_fn=fds, close_fds=False, stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        os.close(to_browser)
        os.close(from_browser)
        self.answers: dict = {}
        self.events: queue.Queue = queue.Queue()
        self.errors: list = []
        self._id = 0
        self._lock = threading.Condition()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        buf = b""
        while True:
            chunk = os.read(self._evt_r, 1 << 16)
            if not chunk:
                return
            buf += chunk
            *msgs, buf = buf.split(b"\0")
            for raw in msgs:
                msg = json.loads(raw)
                self._console(msg)
                with self._lock:
                    if "id" in msg:
                        self.answers[msg["id"]] = msg
                        self._lock.notify_all()

    def _console(self, msg):
        method, p = msg.get("method"), msg.get("params", {})
        if method == "Runtime.consoleAPICalled" and p.get("type") in ("error", "assert"):
            self.errors.append(("console", p.get("args")))
        elif method == "Runtime.exceptionThrown":
            self.errors.append(("exception", p.get("exceptionDetails")))
        elif method == "Log.entryAdded" and p["entry"].get("level") == "error":
            self.errors.append(("log", p["entry"].get("text"), p["entry"].get("url")))

    def call(self, method, session=None, **params):
        with self._lock:
            self._id += 1
            n = self._id
        msg = {"id": n, "method": method, "params": params}
        if session:
            msg["sessionId"] = session
        os.write(self._cmd_w, json.dumps(msg).encode() + b"\0")
        with self._lock:
            assert self._lock.wait_for(lambda: n in self.answers, PATIENCE), method
            answer = self.answers.pop(n)
        assert "error" not in answer, answer
        return answer["result"]

    def open(self, url):
        """A new tab at ``url`` with console, log and exceptions reported; its session."""
        target = self.call("Target.createTarget", url="about:blank")["targetId"]
        session = self.call("Target.attachToTarget", targetId=target, flatten=True)["sessionId"]
        for domain in ("Runtime", "Log", "Page"):
            self.call(f"{domain}.enable", session)
        self.call("Page.navigate", session, url=url)
        return session

    def probe(self, session):
        got = self.call("Runtime.evaluate", session, returnByValue=True,
                        expression="JSON.stringify(window.liveProbe || null)")
        return json.loads(got["result"].get("value") or "null")

    def close(self):
        try:
            self.call("Browser.close")
        except (AssertionError, OSError):
            pass
        try:
            self.proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            self.proc.kill()


def _until(check, what):
    """Wait (polling) until ``check()`` is true; fail after PATIENCE s."""
    end = time.monotonic() + PATIENCE
    while time.monotonic() < end:
        value = check()
        if value:
            return value
        time.sleep(0.1)
    pytest.fail(f"timed out waiting for {what}")


def _lines(stream, out: queue.Queue):
    for line in iter(stream.readline, ""):
        out.put(line)


def _url(lines: queue.Queue, prefix: str) -> str:
    seen = []
    while True:
        line = lines.get(timeout=PATIENCE)
        seen.append(line)
        found = re.search(rf"{prefix}.*?(http://127\.0\.0\.1:\d+/)", line)
        if found:
            return found.group(1)


def _shows_everything(p):
    s = p["shown"]
    return (s["acceleration"] and s["error"] and s["drive"] and s["criteria"] >= 8
            and s["margins"] >= 5 and "transmissibility" in s)


def test_the_live_page_follows_a_running_iterate(tmp_path):
    run = tmp_path / "run.h5"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    watcher = subprocess.Popen(SHAKETEST + ["watch", str(run), "--port", "0", "--exit-after",
                                            "600"], stderr=subprocess.PIPE, text=True,
                               stdin=subprocess.DEVNULL, env=env)
    browser = Browser(tmp_path / "profile")
    iterate = None
    try:
        wlines: queue.Queue = queue.Queue()
        threading.Thread(target=_lines, args=(watcher.stderr, wlines), daemon=True).start()
        page = browser.open(_url(wlines, "live view of"))
        _until(lambda: (browser.probe(page) or {}).get("connected"), "the page to connect")
        # the page is up and waiting: now the run starts, with its own page too
        iterate = subprocess.Popen(SHAKETEST + ["iterate", "--plant", "lab", "--record",
                                                "elcentro", "--iterations", "2", "-o",
                                                str(run), "--live", "--live-port", "0"],
                                   stderr=subprocess.PIPE, stdout=subprocess.DEVNULL,
                                   text=True, stdin=subprocess.DEVNULL, env=env)
        ilines: queue.Queue = queue.Queue()
        threading.Thread(target=_lines, args=(iterate.stderr, ilines), daemon=True).start()
        own = browser.open(_url(ilines, "live view:"))  # the run's own page, opened at once
        assert iterate.wait(timeout=PATIENCE) == 0
        ended = 1000 * time.time()
        probe = _until(lambda: (lambda p: p if p and p["last"] and p["last"]["status"]
                                == "finished" else None)(browser.probe(page)),
                       "the page to show the run's end")
        own_probe = _until(lambda: (lambda p: p if p and p["last"] and p["last"]["status"]
                                    == "finished" else None)(browser.probe(own)),
                           "the run's own page to show its end")
    finally:
        browser.close()
        for proc in (iterate, watcher):
            if proc is not None and proc.poll() is None:
                proc.terminate()
                proc.wait(timeout=60)
    records = ChannelReader(run.with_name("run.h5.live")).read()
    frames = [r["seq"] for r in records if r["t"] == "frame"]
    assert len(frames) >= 13  # the pretest's 12 frames of 5 s and 6 of 10 s per pass
    # an update for every frame, the first of them while the run was measuring
    assert sorted(probe["frames"]) == frames, (probe["frames"], frames)
    assert probe["firstFrameAt"] < ended
    assert probe["stages"][:3] == ["pretest (white noise)", "pass 1 of at most 2",
                                   "pass 2 of at most 2"]
    last = probe["last"]
    assert _shows_everything(probe), probe["shown"]
    assert [c["index"] for c in last["convergence"]] == [1, 2]
    assert probe["shown"]["convergence"] == 2
    assert last["verdict"].startswith(("PASS", "FAIL"))
    assert {m["detector"] for m in last["margins"]} >= {"displacement", "velocity",
                                                        "acceleration", "tracking_error"}
    assert own_probe["last"]["convergence"] == last["convergence"]
    assert _shows_everything(own_probe), own_probe["shown"]
    assert browser.errors == [], browser.errors
