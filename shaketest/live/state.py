"""The live view's state: the side channel's records (:mod:`.channel`) folded, frame by frame,
into what the page and the terminal show (docs/live.md).

:meth:`LiveState.apply` takes one record; after a frame (and after a stage's end or the run's)
:meth:`LiveState.update` is the update the page is sent: the stage and frame, the reference,
achieved acceleration, error and drive of the stage so far (at most
:data:`~shaketest.defaults.LIVE_PLOT_POINTS` points a curve, each bucket's extremes kept),
the running criteria, the passes' convergence, the interlock margins and a sweep's
transmissibility.
"""

from __future__ import annotations

import math

import numpy as np

from ..defaults import LIVE_PLOT_POINTS
from ..signals.units import G
from . import judging
from .channel import decode

#: what a stage is called on the page
LABELS = {"pretest": "pretest (white noise)", "pass": "pass", "sine": "sine",
          "sweep": "sweep", "beat": "sine-beat", "play": "drive played"}


def _arrays(d):
    """A record with its encoded arrays decoded."""
    if isinstance(d, dict):
        if set(d) == {"b64", "dtype", "shape"}:
            return decode(d)
        return {k: _arrays(v) for k, v in d.items()}
    if isinstance(d, list):
        return [_arrays(v) for v in d]
    return d


def envelope(x: np.ndarray, fs: float, points: int = LIVE_PLOT_POINTS) -> dict:
    """``x`` on at most ``points`` points for a plot: the time (s) and value of each bucket's
    smallest and largest sample, in time order, so no peak is lost to the decimation."""
    n = x.size
    if n <= points:
        return {"t": _round(np.arange(n) / fs), "y": _round(x)}
    buckets = points // 2
    edges = np.linspace(0, n, buckets + 1).astype(int)
    idx = []
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        seg = x[a:b]
        i, j = a + int(np.argmin(seg)), a + int(np.argmax(seg))
        idx += sorted((i, j))
    idx = np.asarray(idx)
    return {"t": _round(idx / fs), "y": _round(x[idx])}


def _round(a) -> list:
    """Floats to 5 significant digits (what a plot shows), JSON-able (no NaN)."""
    return [float(f"{v:.5g}") if math.isfinite(v) else None for v in np.asarray(a, float)]


class LiveState:
    """Everything the view shows, kept up to date by :meth:`apply`."""

    def __init__(self):
        self.run: dict = {}
        self.reset_stage({})
        self.convergence: list[dict] = []
        self.status, self.message = "waiting", "waiting for the run to start"
        self.frames_seen = 0

    def reset_stage(self, stage: dict) -> None:
        self.stage = stage
        self.play: dict = {}
        self.parts: dict[str, list] = {"acceleration": [], "drive": [], "specimen": []}
        self.samples = 0
        self.frame_index, self.n_frames = None, stage.get("n_frames")
        self.criteria, self.verdict_line = [], "no verdict yet"
        self.margins: list[dict] = []
        self.margin_meter = None
        self.transmissibility: list[dict] = []
        self.sweep_from = 0  # the first sample of a sweep not yet in a transmissibility point

    def apply(self, record: dict) -> bool:
        """Take one record; True when the view changed enough to send an update."""
        kind = record.get("t")
        if kind == "run":
            self.__init__()
            self.run = {k: v for k, v in record.items() if k != "t"}
            self.status, self.message = "running", "run started"
            return True
        record = _arrays(record)
        if kind == "stage":
            self.reset_stage(record)
            self.message = f"{self.stage_label()} started"
            return True
        if kind == "play":
            self.play = record
            self.margin_meter = judging.Margins(record.get("interlocks"), record["fs"],
                                                record.get("piston_area"))
            self.n_frames = self.n_frames or record.get("n_frames")
            return False
        if kind == "frame":
            self._frame(record)
            return True
        if kind == "note" and record.get("kind") == "pass_end":
            self._pass_end(record)
            return True
        if kind == "stop":
            self.status = "stopped"
            self.message = f"stopped: {record['why']}"
            return True
        if kind == "end":
            self.status = "finished" if record.get("ok") else "stopped"
            self.message = "run finished" if record.get("ok") else f"run ended: {record['why']}"
            return True
        return False

    def stage_label(self) -> str:
        kind = self.stage.get("kind", "")
        label = LABELS.get(kind, kind or "stage")
        if kind == "pass":
            return f"pass {self.stage['index']} of at most {self.stage.get('iterations')}"
        if kind in ("sine", "beat"):
            return f"{label} {self.stage['freq']:g} Hz at {self.stage['amplitude'] / G:.3g} g"
        return label

    def _frame(self, rec: dict) -> None:
        chans = rec["channels"]
        acc = np.asarray(chans["acceleration"], dtype=float)
        self.parts["acceleration"].append(acc)
        drive = np.asarray(rec["drive"], dtype=float).reshape(acc.size, -1)
        self.parts["drive"].append(drive[:, 0])  # the first drive channel
        spec_name = self.stage.get("specimen_channel")
        if spec_name and spec_name in chans:
            self.parts["specimen"].append(np.asarray(chans[spec_name], dtype=float))
        self.samples += acc.size
        self.frame_index, self.n_frames = rec["i"], rec["n"]
        self.frames_seen += 1
        if self.margin_meter is not None:
            self.margins = self.margin_meter.frame(chans, self.parts["drive"][-1])
        kind = self.stage.get("kind")
        verdict = None
        if kind == "pass":
            verdict = judging.earthquake_verdict(self.stage, self.acceleration,
                                                 self.stage.get("index"))
        elif kind == "sine":
            verdict = judging.sine_verdict(self.stage, self.acceleration)
        elif kind == "sweep":
            self._sweep()
            verdict = judging.sweep_verdict(self.transmissibility)
        if verdict is not None:
            self.criteria, self.verdict_line = judging.criteria_rows(verdict), verdict.line()
        elif kind not in ("pass", "sine", "sweep"):
            self.verdict_line = f"a {LABELS.get(kind, kind)} has no verdict"
        self.message = f"{self.stage_label()}: frame {rec['i'] + 1} of {rec['n']}"

    def _sweep(self) -> None:
        """Transmissibility points from the samples not yet fitted, once they span enough."""
        s = self.sweep_from
        spec = self.parts["specimen"]
        specimen = np.concatenate(spec)[s:] if spec else None
        points = judging.sweep_points(self.stage, s, self.acceleration[s:], specimen)
        if points:
            self.transmissibility += points
            self.sweep_from = self.samples

    def _pass_end(self, rec: dict) -> None:
        m = rec["metrics"]
        v = judging.pass_verdict(self.stage, m, rec["index"])
        self.criteria, self.verdict_line = judging.criteria_rows(v), v.line()
        self.convergence.append({
            "index": rec["index"], "inband_rms_error": m.get("inband_rms_error_fraction"),
            "rms_error": m.get("rms_error_fraction"),
            "correlation": m.get("inband_correlation"), "passed": v.passed,
            "banner": v.banner(), "failing": len(v.failing)})
        self.message = f"pass {rec['index']} done: {v.banner()}"

    @property
    def acceleration(self) -> np.ndarray:
        parts = self.parts["acceleration"]
        if len(parts) > 1:  # joined once, kept joined
            self.parts["acceleration"] = [np.concatenate(parts)]
        return self.parts["acceleration"][0] if parts else np.zeros(0)

    def _plots(self) -> dict:
        fs = float(self.stage.get("fs") or self.play.get("fs") or 1.0)
        acc = self.acceleration
        n = acc.size
        out = {"achieved": envelope(acc / G, fs)}
        drives = self.parts["drive"]
        if drives:
            self.parts["drive"] = [np.concatenate(drives)]
            out["drive"] = envelope(1e3 * self.parts["drive"][0], fs)
        ref = self.stage.get("reference")
        if ref is not None:
            ref = np.asarray(ref, dtype=float)
            out["reference"] = envelope(ref[:n] / G, fs)
            out["error"] = envelope((acc - ref[:n]) / G, fs)
            out["duration"] = ref.size / fs
        return out

    def update(self) -> dict:
        """The update the page is sent (JSON-able): accelerations in g, drive in mm."""
        return {"seq": self.frames_seen, "status": self.status, "message": self.message,
                "run": {k: self.run.get(k) for k in ("command", "output", "pid")},
                "stage": {"kind": self.stage.get("kind"), "label": self.stage_label()
                          if self.stage else "", "index": self.stage.get("index")},
                "frame": {"index": self.frame_index, "count": self.n_frames,
                          "seconds": self.samples / float(self.stage.get("fs") or 1.0)},
                "plots": self._plots(), "criteria": self.criteria,
                "verdict": self.verdict_line, "convergence": self.convergence,
                "margins": self.margins, "transmissibility": self.transmissibility}
