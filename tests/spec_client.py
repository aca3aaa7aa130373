"""A second rig client, written from docs/rig-protocol.md alone: the standard library and numpy,
nothing of the shaketest package. It speaks version 2 (one displacement axis), checks every
drive with its own limit check (section 12, rigid payload only), and is what
tests/test_spec_client.py runs through a session against `shaketest rig serve` to show that
the text is enough to write a client from.
"""

from __future__ import annotations

import hashlib
import hmac
import json
import math
import secrets
import socket
import struct
import time

import numpy as np

PREFIX = struct.Struct("<4sII")  # section 3
PLAIN, SEALED = b"SHKT", b"SHKS"
VERSION = 2
HEARTBEAT, ERROR = "heartbeat", "error"


class RigRefused(Exception):
    """The rig sent an ``error``: ``code``, ``message``, ``fatal``."""

    def __init__(self, fields: dict, sealed: bool):
        super().__init__(f"{fields['code']}: {fields['message']}")
        self.code, self.fatal, self.sealed = fields["code"], fields["fatal"], sealed


# ---- keys (sections 6, 7) ---------------------------------------------------------------------

def _hmac(key: bytes, msg: bytes) -> bytes:
    return hmac.new(key, msg, hashlib.sha256).digest()


def proof(token: bytes, server_nonce: bytes, client_nonce: bytes) -> str:
    return hmac.new(token, b"shaketest-rig/2 client" + server_nonce + client_nonce,
                    hashlib.sha256).hexdigest()


def keys(token: bytes, server_nonce: bytes, client_nonce: bytes) -> tuple[bytes, bytes]:
    """(client_to_rig, rig_to_client): HKDF-SHA256 as section 7 writes it out."""
    prk = _hmac(server_nonce + client_nonce, token)
    info = b"shaketest-rig/2 session keys"
    t1 = _hmac(prk, info + b"\x01")
    t2 = _hmac(prk, t1 + info + b"\x02")
    return t1, t2


# ---- the limit check (section 12) -------------------------------------------------------------

K, BETA, L = 32, 14.0, 32


def _window(s: np.ndarray) -> list[np.ndarray]:
    """W, W', W'' of the Kaiser window in s (step 3: the I0 series in q)."""
    q = BETA**2 * (1.0 - (s / K) ** 2) / 4.0
    w0, w1, w2 = (np.zeros_like(s) for _ in range(3))
    for m in range(60):
        c = 1.0 / math.factorial(m) ** 2
        w0 += c * q**m
        if m >= 1:
            w1 += c * m * q ** (m - 1)
        if m >= 2:
            w2 += c * m * (m - 1) * q ** (m - 2)
    i0 = sum((BETA**2 / 4.0) ** m / math.factorial(m) ** 2 for m in range(60))
    dq, ddq = -BETA**2 * s / (2 * K**2), -BETA**2 / (2 * K**2)
    return [w0 / i0, w1 * dq / i0, (w2 * dq**2 + w1 * ddq) / i0]


def _sinc(s: np.ndarray) -> list[np.ndarray]:
    """sinc, sinc', sinc'' in s."""
    zero = np.abs(s) < 1e-9
    t = np.where(zero, 1.0, s)
    f0 = np.where(zero, 1.0, np.sin(np.pi * t) / (np.pi * t))
    f1 = np.where(zero, 0.0, (np.cos(np.pi * t) - f0) / t)
    f2 = np.where(zero, -np.pi**2 / 3.0, -np.pi**2 * f0 - 2.0 * f1 / t)
    return [f0, f1, f2]


def weights(p: float) -> np.ndarray:
    """(3, 2K + 1): the corrected weights of orders 0, 1, 2 at phase p (step 4)."""
    s = p + K - np.arange(2 * K + 1, dtype=float)
    inside = np.abs(s) < K
    f, w = _sinc(s), _window(s)
    g = [f[0] * w[0], f[1] * w[0] + f[0] * w[1], f[2] * w[0] + 2 * f[1] * w[1] + f[0] * w[2]]
    a = np.vstack([s**q for q in range(5)])
    out = np.empty((3, 2 * K + 1))
    for k in range(3):
        v = np.where(inside, g[k], 0.0)
        t = np.array([(-1.0) ** k * math.factorial(k) if q == k else 0.0 for q in range(5)])
        out[k] = v - a.T @ np.linalg.solve(a @ a.T, a @ v - t)
    return out


_WEIGHTS = [weights(j / L) for j in range(L)]


def limit_check(x, fs: float, limits: dict, mass: float, friction: float, held=()) -> dict:
    """{quantity: (peak, time)} of every limit the drive ``x`` (m) exceeds (section 12)."""
    x = np.asarray(x, dtype=float)
    biggest = int(np.argmax(np.abs(x)))
    if abs(x[biggest]) > 1e9:  # step 1
        return {"displacement": (abs(x[biggest]), biggest / fs)}
    h = np.asarray(held, dtype=float)
    pad = np.full(2 * K, h[0] if h.size else x[0])  # step 2
    z = list(np.concatenate([pad, h, x]))
    u0, u1, u2 = z[-1], z[-2], z[-3]
    z += [2 * u0 - z[-1 - k] + (u0 - 2 * u1 + u2) * k * k for k in range(1, K + 1)]
    z = np.array(z)
    o = pad.size + h.size
    first, last = o - min(K, h.size), o + x.size - 1  # step 5
    peaks = {"displacement": (0.0, 0.0), "velocity": (0.0, 0.0), "acceleration": (0.0, 0.0),
             "force": (0.0, 0.0)}
    samples = np.arange(first, last + 1)
    window = z[first - K:last + K + 1]
    for j in range(L):
        keep = samples + j / L <= last
        keep &= (samples + j / L > first) if h.size else (samples + j / L >= first)
        t = (samples + j / L - o) / fs
        values = []
        for k in range(3):
            v = np.convolve(window, _WEIGHTS[j][k][::-1], mode="valid") * fs**k  # step 4
            values.append(v[:samples.size])
        values[0] = z[samples] if j == 0 else values[0]
        values.append(mass * np.abs(values[2]) + friction)  # step 6, rigid
        for name, v in zip(peaks, values, strict=True):
            v = np.abs(np.where(np.isnan(v), np.inf, v))[keep]
            if v.size and v.max() > peaks[name][0]:
                peaks[name] = (float(v.max()), float(t[keep][int(np.argmax(v))]))
    lims = {"displacement": limits["stroke"], "velocity": limits["velocity"],
            "acceleration": limits["acceleration"], "force": limits["force"]}
    return {n: p for n, p in peaks.items() if p[0] > lims[n]}  # step 7


# ---- the connection (sections 3, 4, 7, 14) ---------------------------------------------------

def _no_repeats(pairs):
    keys_seen = [k for k, _ in pairs]
    if len(set(keys_seen)) != len(keys_seen):
        raise ValueError("a repeated key")
    return dict(pairs)


def _reject(name):
    raise ValueError(f"{name} in a header")


class SpecClient:
    """One session with a version-2 rig."""

    def __init__(self, host: str, port: int, token: bytes, timeout: float = 5.0):
        self.sock = socket.create_connection((host, port), timeout)
        self.token, self.timeout = token, timeout
        self.send_key = self.recv_key = None
        self.sent = self.received = 0
        self.seq = 0
        self.held = np.zeros(2 * K)  # the commands the table was last given (at rest)

    # framing
    def _send(self, mtype: str, fields: dict | None = None, rows=None) -> None:
        header = json.dumps({"type": mtype, **(fields or {})}).encode()
        payload = b"" if rows is None else np.asarray(rows, "<f8").tobytes()
        if self.send_key is None:
            self.sock.sendall(PREFIX.pack(PLAIN, len(header), len(payload)) + header + payload)
            return
        body = PREFIX.pack(SEALED, len(header), len(payload)) + header + payload
        counter = struct.pack("<Q", self.sent)
        self.sent += 1
        self.sock.sendall(body + counter + _hmac(self.send_key, body + counter))

    def _exactly(self, n: int, deadline: float) -> bytes:
        data = b""
        while len(data) < n:
            self.sock.settimeout(max(deadline - time.monotonic(), 0.001))
            chunk = self.sock.recv(n - len(data))
            if not chunk:
                raise ConnectionError("the rig closed the connection")
            data += chunk
        return data

    def _recv(self, deadline: float) -> tuple[str, dict, np.ndarray | None, bool]:
        prefix = self._exactly(PREFIX.size, deadline)
        magic, header_len, payload_len = PREFIX.unpack(prefix)
        sealed = magic == SEALED
        if magic not in (PLAIN, SEALED) or (sealed and self.recv_key is None):
            raise ValueError(f"BAD_FRAMING: magic {magic!r}")
        rest = self._exactly(header_len + payload_len + (40 if sealed else 0), deadline)
        header, payload = rest[:header_len], rest[header_len:header_len + payload_len]
        if sealed:
            counter_bytes, tag = rest[-40:-32], rest[-32:]
            if not hmac.compare_digest(_hmac(self.recv_key, prefix + header + payload
                                             + counter_bytes), tag):
                raise ValueError("BAD_MAC")
            if struct.unpack("<Q", counter_bytes)[0] != self.received:
                raise ValueError("REPLAYED or OUT_OF_ORDER")
            self.received += 1
        fields = json.loads(header.decode("utf-8"), object_pairs_hook=_no_repeats,
                            parse_constant=_reject)
        mtype = fields.pop("type")
        if not sealed and self.recv_key is not None and mtype != ERROR:
            raise ValueError(f"UNEXPECTED_MESSAGE: a plain {mtype}")  # section 6
        rows = None
        if mtype in ("drive", "response"):
            rows = np.frombuffer(payload, "<f8").reshape(fields["n_channels"],
                                                         fields["n_samples"])
            if not np.all(np.isfinite(rows)) or np.max(np.abs(rows), initial=0) > 1e9:
                raise ValueError("BAD_VALUE: payload")
        return mtype, fields, rows, sealed

    def _await(self, wanted: str, seconds: float):
        deadline = time.monotonic() + seconds
        while True:
            mtype, fields, rows, sealed = self._recv(deadline)
            if mtype == HEARTBEAT:
                continue
            if mtype == ERROR:
                raise RigRefused(fields, sealed)
            if mtype != wanted:
                raise ValueError(f"UNEXPECTED_MESSAGE: {mtype}, expected {wanted}")
            return fields, rows

    # the session
    def open(self) -> dict:
        """Sections 6–9: hello, challenge, auth, the sealed welcome; returns the declaration."""
        self._send("hello", {"protocol": VERSION, "client": "spec client"})
        challenge, _ = self._await("challenge", self.timeout)
        if challenge["protocol"] != VERSION:
            raise ValueError(f"the rig speaks protocol {challenge['protocol']}")
        server_nonce, client_nonce = bytes.fromhex(challenge["nonce"]), secrets.token_bytes(32)
        self._send("auth", {"client_nonce": client_nonce.hex(),
                            "mac": proof(self.token, server_nonce, client_nonce)})
        self.send_key, self.recv_key = keys(self.token, server_nonce, client_nonce)
        self.welcome, _ = self._await("welcome", self.timeout)  # in all, section 6
        decl = self.welcome
        if decl["drive_channels"] != [["displacement", "m"]]:
            raise ValueError("not a version-2 table")
        names = dict(map(tuple, decl["response_channels"]))
        if names.get("acceleration") != "m/s^2" or names.get("displacement") != "m":
            raise ValueError("BAD_VALUE: a required channel is missing")
        if decl["specimen"] is not None:  # step 6: this client has no specimen term
            raise ValueError("a specimen is declared; this client cannot check its force")
        return decl

    def check(self, x) -> dict:
        d = self.welcome
        return limit_check(x, d["fs"], d["limits"], d["moving_mass"], d["friction_force"],
                           self.held)

    def play(self, x, checked: bool = True) -> np.ndarray:
        """One frame (section 11); returns the response rows. Refused locally, unless
        ``checked`` is False, when section 12 says the limits would be exceeded."""
        x = np.asarray(x, dtype=float)
        if checked and self.check(x):
            raise ValueError(f"refused by the client's own limit check: {self.check(x)}")
        seq = self.seq + 1
        self._send("drive", {"seq": seq, "n_samples": x.size, "n_channels": 1}, x)
        fields, rows = self._await("response", self.timeout + 2 * x.size / self.welcome["fs"])
        if (fields["seq"], fields["n_samples"], fields["n_channels"]) != (
                seq, x.size, len(self.welcome["response_channels"])):
            raise ValueError("SEQUENCE: the response does not answer the frame")
        self.seq = seq
        self.held = np.concatenate([self.held, x])[-2 * K:]
        return rows

    def ramp_down(self) -> int:
        self._send("ramp_down", {"reason": ""})  # a reason may be empty (section 15)
        fields, _ = self._await("at_rest", self.timeout + self.welcome["ramp_down_seconds"])
        self.seq, self.held = fields["last_seq"], np.zeros(2 * K)
        return fields["last_seq"]

    def bye(self) -> int:
        """Section 14: bye, read at_rest, then the client closes."""
        self._send("bye")
        fields, _ = self._await("at_rest", self.timeout + self.welcome["ramp_down_seconds"])
        self.sock.close()
        return fields["last_seq"]
