"""Rig tokens: judged by an entropy estimate, not by length alone; `shaketest rig token new`
makes one; failed authentications are throttled per peer address (an injected clock: no
test waits for real time)."""

import os
import secrets
import stat

import pytest
from cli_helpers import run_cli
from fake_backend import FakeBackend
from rig_helpers import TIMEOUT, TOKEN, client, raw_connection, short_config, wait_until

from shaketest.backends import auth
from shaketest.backends.auth import client_mac, new_nonce, token_bits
from shaketest.backends.emulator import RigEmulator
from shaketest.backends.protocol import PROTOCOL_VERSION, ErrorCode, MsgType
from shaketest.backends.throttle import AuthThrottle
from shaketest.defaults import RIG_AUTH_FREE_FAILURES, RIG_TOKEN_MIN_BITS
from shaketest.errors import InputError


@pytest.mark.parametrize("word", ["internationalism", "characterization", "passwordpassword",
                                  "abcdefghijklmnop", "correcthorsebatterystaple",
                                  "0123456789012345678901234567", "aaaaaaaaaaaaaaaaaaaaaaaa"])
def test_a_word_or_a_pattern_is_refused_as_a_token_whatever_its_length(word):
    assert len(word) >= auth.MIN_TOKEN_BYTES  # the old length rule accepted every one
    with pytest.raises(InputError, match="looks guessable.*rig token new"):
        auth.load_token(env={auth.TOKEN_ENV: word})


def test_random_tokens_pass_and_the_estimate_is_near_their_true_entropy():
    for _ in range(200):
        token = auth.new_token().encode()
        assert auth.load_token(env={auth.TOKEN_ENV: token.decode()}) == token
        assert 200 < token_bits(token) <= 256 + 1e-9  # 64 hex digits: 256 bits
    # 16 random bytes as hex (128 bits) pass too; the letters of a 16-letter word cannot
    assert min(token_bits(secrets.token_hex(16).encode()) for _ in range(200)) >= \
        RIG_TOKEN_MIN_BITS
    assert token_bits(b"internationalism") < 16 * 4.71  # below 16 · log2(26) whatever it is


def test_rig_token_new_writes_a_private_file_and_never_overwrites(tmp_path, capsys):
    path = tmp_path / "rig.token"
    code, out, _ = run_cli(["rig", "token", "new", "--output", path], capsys)
    assert code == 0 and "wrote a new rig token" in out
    assert stat.S_IMODE(os.stat(path).st_mode) == 0o600
    token = auth.load_token(path, env={})
    assert len(token) == 64 and set(token.decode()) <= set("0123456789abcdef")
    code, _, err = run_cli(["rig", "token", "new", "--output", path], capsys)
    assert code == 2 and "never overwritten" in err
    assert auth.load_token(path, env={}) == token
    code, out, _ = run_cli(["rig", "token", "new"], capsys)
    assert code == 0 and len(out.strip()) == 64 and out.strip() != token.decode()


class Clock:
    def __init__(self):
        self.now = 1000.0

    def __call__(self):
        return self.now


def test_the_throttle_lets_a_few_mistakes_through_then_doubles_the_wait_up_to_its_cap():
    clock = Clock()
    t = AuthThrottle(free=3, base=1.0, cap=8.0, clock=clock)
    assert [t.failed("10.0.0.1") for _ in range(7)] == [0, 0, 0, 1.0, 2.0, 4.0, 8.0]
    assert t.failed("10.0.0.1") == 8.0 and t.wait("10.0.0.1") == 8.0
    assert t.wait("10.0.0.2") == 0.0  # per address
    clock.now += 5.0
    assert t.wait("10.0.0.1") == 3.0
    clock.now += 3.0
    assert t.wait("10.0.0.1") == 0.0
    t.succeeded("10.0.0.1")
    assert t.failed("10.0.0.1") == 0.0  # a success forgets the failures


def _attempt(address, token: bytes) -> str:
    """One handshake with ``token``; the rig's plain refusal message, or 'welcome'."""
    conn = raw_connection(address)
    try:
        conn.send(MsgType.HELLO, {"protocol": PROTOCOL_VERSION, "client": "guesser"})
        nonce = conn.recv(TIMEOUT).fields["nonce"]
        cn = new_nonce()
        conn.send(MsgType.AUTH, {"client_nonce": cn, "mac": client_mac(token, nonce, cn)})
        conn.allow_plain_error = True
        to_rig, to_client = auth.session_keys(token, nonce, cn)
        conn.seal(send_key=to_rig, recv_key=to_client)
        reply = conn.recv(TIMEOUT)
        if reply.type is MsgType.WELCOME:
            conn.send(MsgType.BYE)
            return "welcome"
        assert reply.fields["code"] is ErrorCode.AUTH_FAILED, reply
        return reply.fields["message"]
    finally:
        conn.close()


def test_200_wrong_tokens_from_one_address_get_only_a_few_checked():
    clock = Clock()  # frozen: no wait ever elapses unless the test moves it
    emu = RigEmulator(FakeBackend(), TOKEN, short_config(), clock=clock).start()
    try:
        wrong = secrets.token_hex(32).encode()
        answers = [_attempt(emu.address, wrong) for _ in range(200)]
        checked = [a for a in answers if "does not match" in a]
        throttled = [a for a in answers if "too many failed authentications" in a]
        assert len(checked) == RIG_AUTH_FREE_FAILURES + 1  # the last one sets the first wait
        assert len(throttled) == 200 - len(checked)
        assert _attempt(emu.address, TOKEN) != "welcome"  # not even the right token, until...
        clock.now += emu.throttle.wait("127.0.0.1") + 0.001
        assert _attempt(emu.address, TOKEN) == "welcome"  # ...the wait is over
        assert emu.throttle.wait("127.0.0.1") == 0.0
        # the welcomed guess said bye; its session frees the rig's one slot on the rig's thread
        assert wait_until(lambda: not emu.busy)
        with client(emu) as rig:  # and the address starts afresh
            assert rig.info.fs > 0
    finally:
        emu.stop()
