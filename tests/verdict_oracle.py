"""An oracle for the verdict, written apart from shaketest's metrics and judge.

It reads an iterate artifact with h5py alone and recomputes, pass by pass, every acceptance
criterion from the stored series with numpy and scipy only: band masks from its own FFT, the
response spectra from a first-order-hold discretisation of the oscillator
(:func:`scipy.signal.cont2discrete`, exact for excitation linear between samples, as the
suite's closed-form Nigam–Jennings recurrence is), the out-of-band threshold from its own
formula. Only the thresholds are taken from the artifact (the ``acceptance`` it was judged
on), because they are settings, not results.
"""

from __future__ import annotations

import json
import math

import h5py
import numpy as np
from scipy.signal import cont2discrete, lfilter

G0 = 9.80665


def _attr(f, key, default=None):
    if key not in f.attrs:
        return default
    v = f.attrs[key]
    if isinstance(v, bytes):
        v = v.decode()
    return json.loads(v) if isinstance(v, str) and v[:1] in "{[" else v


def _masked(x, fs, lo, hi):
    spec = np.fft.rfft(x)
    f = np.fft.rfftfreq(x.size, 1 / fs)
    spec[(f < lo) | (f > hi)] = 0
    return np.fft.irfft(spec, x.size)


def _rms_band(x, fs, lo, hi, above=False):
    spec = np.fft.rfft(x)
    f = np.fft.rfftfreq(x.size, 1 / fs)
    keep = f > hi if above else (f >= lo) & (f <= hi)
    w = np.where(f == 0, 1.0, 2.0)
    if x.size % 2 == 0:
        w[-1] = 1.0
    return math.sqrt(np.sum(w[keep] * np.abs(spec[keep]) ** 2) / x.size**2)


def psa(acc, fs, freqs, zeta=0.05):
    """5 %-damped pseudo-acceleration of base acceleration ``acc`` (FOH discretisation)."""
    out = []
    p = np.concatenate([[0.0], -acc])
    for fn in freqs:
        w = 2 * math.pi * fn
        a = np.array([[0.0, 1.0], [-w * w, -2 * zeta * w]])
        b = np.array([[0.0], [1.0]])
        ad, bd, cd, dd, _ = cont2discrete((a, b, np.array([[1.0, 0.0]]), np.array([[0.0]])),
                                          1 / fs, method="foh")
        # H(z) = C (zI − A)⁻¹ B + D with adj(zI − A) = zI − adj(A) for a 2 × 2 A
        tr, det = np.trace(ad), np.linalg.det(ad)
        den = np.array([1.0, -tr, det])
        adj = np.array([[ad[1, 1], -ad[0, 1]], [-ad[1, 0], ad[0, 0]]])
        num = dd[0, 0] * den + np.array([0.0, (cd @ bd)[0, 0], -(cd @ adj @ bd)[0, 0]])
        u = lfilter(num, den, p)[1:]
        out.append(w * w * np.max(np.abs(u)))
    return np.array(out)


def oracle(path) -> dict:
    """{pass index: {criterion: (value, threshold, passed)}} and the floors of the run."""
    with h5py.File(path, "r") as f:
        fs = float(f.attrs["fs"])
        r = f["reference/acceleration"][()]
        spec = _attr(f, "acceptance")
        lo, hi = _attr(f, "conditioning")["band_hz"]
        sigma = float(_attr(f, "source").get("acceleration_noise_m_per_s2") or 0.0)
        entries = [e for e in _attr(f, "iterations") if e["complete"]]
        given = {e["index"]: (e.get("metrics") or {}).get("trs_given") for e in entries}
        passes = {e["index"]: f[f"iterations/{e['index']:02d}/response/acceleration"][()]
                  for e in entries}
    nyq = fs / 2
    r_in = _masked(r, fs, lo, hi)
    r_in_rms = math.sqrt(np.mean(r_in**2))
    r_peak = np.max(np.abs(r))
    freqs = np.geomspace(1.0, 20.0, 60)
    psa_r = psa(r, fs, freqs)
    oob_thr = max(spec["out_of_band_noise_factor"] * sigma,
                  spec["out_of_band_reference_fraction"] * math.sqrt(np.mean(r**2))) / G0
    hb_noise = sigma * math.sqrt((min(500.0, nyq) - 50.0) / nyq)
    out = {}
    for k, a in passes.items():
        a_in = _masked(a, fs, lo, hi)
        ratio = psa(a, fs, freqs) / psa_r
        vals = {
            "correlation": (np.corrcoef(a_in, r_in)[0, 1], spec["correlation"], "min"),
            "inband_rms_error": (math.sqrt(np.mean((a_in - r_in) ** 2)) / r_in_rms,
                                 spec["inband_rms_error"], "max"),
            "instantaneous_peak_error": (np.max(np.abs(a - r)) / r_peak,
                                         spec["instantaneous_peak_error"], "max"),
            "pga_error": (abs(np.max(np.abs(a)) - r_peak) / r_peak, spec["pga_error"], "max"),
            "out_of_band_error": (_rms_band(a - r, fs, lo, hi, above=True) / G0, oob_thr,
                                  "max"),
            "high_band_ratio": ((_rms_band(a, fs, 50.0, min(500.0, nyq)) / hb_noise)
                                if sigma else None, spec["high_band_ratio"], "max"),
            "trs_rrs_min": (ratio.min(), spec["trs_rrs_min"], "min"),
            "trs_rrs_max": (ratio.max(), spec["trs_rrs_max"], "max"),
            # the record as given is not in the artifact: the stored ratio, judged here
            "trs_given_min": ((given[k] or {}).get("ratio_min"), spec["trs_rrs_min"], "min"),
            "trs_given_max": ((given[k] or {}).get("ratio_max"), spec["trs_rrs_max"], "max"),
        }
        out[k] = {n: (v, t, True if v is None else (v <= t if d == "max" else v >= t))
                  for n, (v, t, d) in vals.items()}
    eps = sigma * math.sqrt((hi - lo) / nyq) / r_in_rms
    floors = {"inband_rms_error": eps, "correlation": 1 / math.sqrt(1 + eps * eps)}
    return {"passes": out, "floors": floors}


def disagreements(verdict: dict, expected: dict, rel: float = 1e-6) -> list[str]:
    """Where a verdict (``Verdict.as_dict()``) and the oracle's pass differ: a value beyond
    ``rel``, a pass/fail on a value not within ``rel`` of its threshold, or ``passed``."""
    bad = []
    for c in verdict["criteria"]:
        v, t, ok = expected[c["name"]]
        if v is None or c["value"] is None:
            if (v is None) != (c["value"] is None):
                bad.append(f"{c['name']}: value {c['value']} vs oracle {v}")
            continue
        if not math.isclose(c["value"], v, rel_tol=rel, abs_tol=1e-12):
            bad.append(f"{c['name']}: value {c['value']!r} vs oracle {v!r}")
        if not math.isclose(c["threshold"], t, rel_tol=1e-9):
            bad.append(f"{c['name']}: threshold {c['threshold']!r} vs oracle {t!r}")
        near = math.isclose(v, t, rel_tol=rel)
        if c["passed"] != ok and not near:
            bad.append(f"{c['name']}: passed {c['passed']} vs oracle {ok}")
    if verdict["passed"] != all(ok for _, _, ok in expected.values()):
        bad.append(f"passed {verdict['passed']} vs oracle "
                   f"{all(ok for _, _, ok in expected.values())}")
    return bad
