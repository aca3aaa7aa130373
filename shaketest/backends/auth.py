"""Shared-secret authentication for the rig protocol: token loading and HMAC challenge–response.

The token never appears on a command line (where ``ps`` would show it): it comes from the
environment variable :data:`TOKEN_ENV`, or from a file named by ``--token-file`` or by
:data:`TOKEN_FILE_ENV`. Both ends prove they know it (docs/rig-protocol.md, "Handshake")::

    client mac = HMAC-SHA256(token, "shaketest-rig/1 client" | server_nonce | client_nonce)
    server mac = HMAC-SHA256(token, "shaketest-rig/1 server" | client_nonce | server_nonce)

with the nonces as raw bytes (32 random bytes each, hex on the wire).
"""

from __future__ import annotations

import hashlib
import hmac
import os
import secrets
import stat
from pathlib import Path

from ..errors import InputError
from .protocol import NONCE_BYTES

TOKEN_ENV = "SHAKETEST_RIG_TOKEN"
TOKEN_FILE_ENV = "SHAKETEST_RIG_TOKEN_FILE"
MIN_TOKEN_BYTES = 16
CLIENT_LABEL = b"shaketest-rig/1 client"
SERVER_LABEL = b"shaketest-rig/1 server"
_PRIVATE_MODE_MASK = stat.S_IRWXG | stat.S_IRWXO  # group/other permission bits

_HOW = (f"set {TOKEN_ENV}, or pass --token-file FILE (or set {TOKEN_FILE_ENV}); make one with "
        "`python -c 'import secrets; print(secrets.token_hex(32))' > rig.token && "
        "chmod 600 rig.token`")


def load_token(token_file: str | os.PathLike | None = None, env=None) -> bytes:
    """The shared secret, from ``token_file``, else :data:`TOKEN_ENV`, else :data:`TOKEN_FILE_ENV`.

    Surrounding whitespace (a trailing newline) is stripped.

    Raises
    ------
    InputError
        No token anywhere, an unreadable or group/world-accessible file, or a token shorter
        than :data:`MIN_TOKEN_BYTES` bytes.
    """
    env = os.environ if env is None else env
    if token_file is None and env.get(TOKEN_ENV):
        return _checked(env[TOKEN_ENV].strip().encode(), f"${TOKEN_ENV}")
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
    return data.strip()


def _checked(token: bytes, where: str) -> bytes:
    if len(token) < MIN_TOKEN_BYTES:
        raise InputError(f"{where}: rig token is {len(token)} bytes, at least "
                         f"{MIN_TOKEN_BYTES} are needed; {_HOW}")
    return token


def new_nonce() -> str:
    """A fresh random nonce, hex."""
    return secrets.token_hex(NONCE_BYTES)


def _mac(token: bytes, label: bytes, first_hex: str, second_hex: str) -> str:
    msg = label + bytes.fromhex(first_hex) + bytes.fromhex(second_hex)
    return hmac.new(token, msg, hashlib.sha256).hexdigest()


def client_mac(token: bytes, server_nonce: str, client_nonce: str) -> str:
    """What the client sends to prove it holds ``token``."""
    return _mac(token, CLIENT_LABEL, server_nonce, client_nonce)


def server_mac(token: bytes, server_nonce: str, client_nonce: str) -> str:
    """What the rig sends to prove it holds ``token`` (so a client never trusts an impostor)."""
    return _mac(token, SERVER_LABEL, client_nonce, server_nonce)


def macs_equal(expected: str, received: str) -> bool:
    """Constant-time comparison of two hex MACs."""
    return hmac.compare_digest(expected.encode(), received.encode())
