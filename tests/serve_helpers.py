"""`shaketest rig serve` in a child process for tests: its stderr read line by line by a thread,
and every wait on the child's own output (bounded, never a timer racing)."""

import os
import queue
import re
import signal
import subprocess
import sys
import threading

from rig_helpers import TOKEN

STARTUP = 180.0  # s: bound on a fresh interpreter importing numpy/scipy/numba, loading its cache
ANSWER = 60.0  # s: bound on a running rig answering


def _default_signals():
    """The child's own dispositions: started from a shell that ignores SIGINT (a background
    job, nohup) it would inherit SIG_IGN and never see the Ctrl-C."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


class Rig:
    """`shaketest rig serve` in a child process, its stderr read line by line by a thread."""

    def __init__(self, tmp_path, plant: str = "paper"):
        token = tmp_path / "rig.token"
        if not token.exists():
            token.write_text(TOKEN.decode() + "\n")
            token.chmod(0o600)
        self.latch = tmp_path / "rig-not-safe.json"
        env = {k: v for k, v in os.environ.items() if not k.startswith("SHAKETEST_RIG")}
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "shaketest.cli.main", "rig", "serve", "--port", "0",
             "--plant", plant, "--token-file", str(token), "--latch-file", str(self.latch)],
            stderr=subprocess.PIPE, text=True, env=env,
            preexec_fn=_default_signals)
        self.lines: queue.Queue = queue.Queue()
        self.seen: list[str] = []
        threading.Thread(target=self._read, daemon=True).start()
        announced = self.wait_for("Ctrl-C to stop", STARTUP)
        self.port = int(re.search(r"127\.0\.0\.1:(\d+)", announced).group(1))

    def _read(self):
        for line in self.proc.stderr:
            self.lines.put(line)
        self.lines.put(None)

    def wait_for(self, text: str, bound: float) -> str:
        """The first line (from now on) that holds ``text``; fails if the child ends first."""
        while True:
            line = self.lines.get(timeout=bound)
            assert line is not None, f"rig serve ended before '{text}': {''.join(self.seen)}"
            self.seen.append(line)
            if text in line:
                return line

    def stop(self):
        if self.proc.poll() is None:
            self.proc.terminate()  # SIGTERM: `rig serve` stops cleanly
        self.proc.wait(ANSWER)
