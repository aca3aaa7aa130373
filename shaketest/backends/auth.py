"""Shared-secret authentication for the rig protocol: token, handshake proof, session keys.

The token never appears on a command line (where ``ps`` would show it): it comes from the
environment variable :data:`TOKEN_ENV`, or from a file named by ``--token-file`` or by
:data:`TOKEN_FILE_ENV`. It is used as the bytes it is stored as, surrounding ASCII whitespace
removed (docs/rig-protocol.md, "Token"). The handshake ("Handshake and version negotiation",
"Session keys and sealed messages")::

    mac = HMAC-SHA256(token, "shaketest-rig/2 client" | server_nonce | client_nonce)
    client_to_rig | rig_to_client = HKDF-SHA256(ikm=token, salt=server_nonce | client_nonce,
                                                info="shaketest-rig/2 session keys", L=64)

with the nonces as raw bytes (32 random bytes each, lowercase hex on the wire). Version 3 uses
the same with ``/3`` in both labels, so the negotiated version is bound into the proof and
the keys: a version rewritten on the path gives each end other keys.
"""

from __future__ import annotations

import hashlib
import hmac
import math
import os
import secrets
import stat
from collections import Counter
from pathlib import Path

from ..defaults import RIG_TOKEN_MIN_BITS
from ..errors import InputError
from .codes import NONCE_BYTES

TOKEN_ENV = "SHAKETEST_RIG_TOKEN"
TOKEN_FILE_ENV = "SHAKETEST_RIG_TOKEN_FILE"
MIN_TOKEN_BYTES = 16
NEW_TOKEN_BYTES = 32  # what `shaketest rig token new` draws: 256 bits
#: the byte classes a token's characters are drawn from, and how many each has
_CLASSES = ((range(0x61, 0x7B), 26), (range(0x41, 0x5B), 26), (range(0x30, 0x3A), 10),
            (range(0x21, 0x7F), 33), (range(0x80, 0x100), 128))
CLIENT_LABEL = b"shaketest-rig/2 client"
KEYS_INFO = b"shaketest-rig/2 session keys"
KEY_BYTES = 32  # per direction
ASCII_WHITESPACE = b" \t\n\r\x0b\x0c"
_PRIVATE_MODE_MASK = stat.S_IRWXG | stat.S_IRWXO  # group/other permission bits

_HOW = (f"set {TOKEN_ENV}, or pass --token-file FILE (or set {TOKEN_FILE_ENV}); make one with "
        "`shaketest rig token new --output rig.token`")


def load_token(token_file: str | os.PathLike | None = None, env=None) -> bytes:
    """The shared secret, from ``token_file``, else :data:`TOKEN_ENV`, else :data:`TOKEN_FILE_ENV`.

    Surrounding ASCII whitespace (a trailing newline) is stripped; the rest is used as bytes
    exactly as stored (a hex token is used as its ASCII digits, not decoded).

    Raises
    ------
    InputError
        No token anywhere, an unreadable or group/world-accessible file, or a token shorter
        than :data:`MIN_TOKEN_BYTES` bytes.
    """
    env = os.environ if env is None else env
    if token_file is None and env.get(TOKEN_ENV):
        return _checked(env[TOKEN_ENV].encode().strip(ASCII_WHITESPACE), f"${TOKEN_ENV}")
    path = token_file if token_file is not None else env.get(TOKEN_FILE_ENV)
    if not path:
        raise InputError(f"no rig token: {_HOW}")
    return _checked(_read_token_file(Path(path)), str(path))


def _read_token_file(path: Path) -> bytes:
    try:
        mode = path.stat().st_mode
        data = path.read_bytes()
    except OSError as exc:
        raise InputError(f"{path}: cannot read rig token file ({exc.strerror}); {_HOW}") from None
    if os.name == "posix" and mode & _PRIVATE_MODE_MASK:
        raise InputError(f"{path}: rig token file is readable by other users; "
                         f"run `chmod 600 {path}`")
    return data.strip(ASCII_WHITESPACE)


def _checked(token: bytes, where: str) -> bytes:
    if len(token) < MIN_TOKEN_BYTES:
        raise InputError(f"{where}: rig token is {len(token)} bytes, at least "
                         f"{MIN_TOKEN_BYTES} are needed; {_HOW}")
    bits = token_bits(token)
    if bits < RIG_TOKEN_MIN_BITS:
        raise InputError(f"{where}: rig token looks guessable (about {bits:.0f} bits of entropy "
                         f"estimated, at least {RIG_TOKEN_MIN_BITS:g} are needed: a word, a "
                         f"pattern or too short); {_HOW}")
    return token


def token_bits(token: bytes) -> float:
    """An estimate, in bits, of how hard ``token`` is to guess (docs/rig-protocol.md, "Token").

    ``n · H`` with n the bytes that are not the third or later of a run (the same byte again,
    or one more or one less than the byte before: ``aaaa``, ``abcd``, ``4321``) and H the
    Miller–Madow estimate of the entropy per byte of the token's own byte frequencies, at most
    log2 of its number of distinct bytes and of P, the size of the character classes it uses
    (lowercase 26, uppercase 26, digits 10, other ASCII 33, non-ASCII 128). A random token
    scores near its true entropy (64 hex digits: 223–256 of 256 bits); English words repeat
    letters and score far lower (a 16-letter word below 16 · log2 16 = 64). It cannot tell a
    long passphrase of words from random letters: make tokens at random
    (:func:`new_token`).
    """
    n = len(token)
    if n == 0:
        return 0.0
    counts = Counter(token)
    h = -sum(c / n * math.log2(c / n) for c in counts.values())
    h += (len(counts) - 1) / (2.0 * n * math.log(2.0))  # Miller–Madow: plug-in reads low
    used = set(token)
    pool, seen = 0, set()
    for members, size in _CLASSES:
        inside = used & set(members) - seen
        if inside:
            pool += size
            seen |= inside
    steps = [b - a for a, b in zip(token, token[1:], strict=False)]
    runs = sum(1 for s0, s1 in zip(steps, steps[1:], strict=False)
               if s0 == s1 and abs(s0) <= 1)
    return (n - runs) * min(h, math.log2(max(pool, 2)), math.log2(max(len(counts), 2)))


def new_token() -> str:
    """A fresh token: :data:`NEW_TOKEN_BYTES` random bytes as lowercase hex digits."""
    return secrets.token_hex(NEW_TOKEN_BYTES)


def new_nonce() -> str:
    """A fresh random nonce, hex."""
    return secrets.token_hex(NONCE_BYTES)


def _label(label: bytes, version: int) -> bytes:
    """``label`` of protocol ``version`` (the v2 labels name version 2)."""
    return label.replace(b"/2 ", f"/{int(version)} ".encode())


def client_mac(token: bytes, server_nonce: str, client_nonce: str, version: int = 2) -> str:
    """What the client sends in ``auth`` to prove it holds ``token`` (lowercase hex)."""
    msg = (_label(CLIENT_LABEL, version) + bytes.fromhex(server_nonce)
           + bytes.fromhex(client_nonce))
    return hmac.new(token, msg, hashlib.sha256).hexdigest()


def macs_equal(expected: str, received: str) -> bool:
    """Constant-time comparison of two hex MACs."""
    return hmac.compare_digest(expected.encode(), received.encode())


def hkdf_sha256(ikm: bytes, salt: bytes, info: bytes, length: int) -> bytes:
    """HKDF with SHA-256 (RFC 5869): extract ``PRK = HMAC(salt, ikm)``, then expand
    ``T(i) = HMAC(PRK, T(i-1) | info | i)`` and take the first ``length`` bytes."""
    prk = hmac.new(salt, ikm, hashlib.sha256).digest()
    out, block, i = b"", b"", 1
    while len(out) < length:
        block = hmac.new(prk, block + info + bytes([i]), hashlib.sha256).digest()
        out, i = out + block, i + 1
    return out[:length]


def session_keys(token: bytes, server_nonce: str, client_nonce: str,
                 version: int = 2) -> tuple[bytes, bytes]:
    """(client-to-rig key, rig-to-client key) of one session, 32 bytes each: a message sealed
    in one direction can never be taken for one in the other."""
    okm = hkdf_sha256(token, bytes.fromhex(server_nonce) + bytes.fromhex(client_nonce),
                      _label(KEYS_INFO, version), 2 * KEY_BYTES)
    return okm[:KEY_BYTES], okm[KEY_BYTES:]
