"""Failed authentications counted per peer address, and how long each address must wait before
its next attempt is even checked (docs/rig-protocol.md, "Before authentication").

A recorded handshake already lets an attacker test token guesses offline, so the token must be
random (:func:`~.auth.token_bits`); this bounds the online guessing that needs no recording. The
first :data:`~shaketest.defaults.RIG_AUTH_FREE_FAILURES` failures from an address are answered at
once (a mistyped token); after those, each further one makes the address wait
``base · 2^(k − 1)`` s, at most ``cap``, before an ``auth`` from it is verified again: one
guess a minute once the wait has reached its cap. A success forgets the address. The clock
is injected, so that tests need no real waiting.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

from ..defaults import RIG_AUTH_BACKOFF_MAX_S, RIG_AUTH_BACKOFF_S, RIG_AUTH_FREE_FAILURES

MAX_PEERS = 4096  # addresses remembered; beyond, the one whose wait ended longest ago goes


@dataclass
class _Record:
    failures: int = 0
    not_before: float = 0.0  # clock time from which the next attempt is checked


class AuthThrottle:
    """Per-address count of failed authentications and the wait it imposes.

    Parameters
    ----------
    free : int
        Failures answered without a wait.
    base, cap : float
        First wait and longest wait, s.
    clock : callable
        Monotonic seconds (``time.monotonic``; tests pass their own).
    """

    def __init__(self, free: int = RIG_AUTH_FREE_FAILURES, base: float = RIG_AUTH_BACKOFF_S,
                 cap: float = RIG_AUTH_BACKOFF_MAX_S,
                 clock: Callable[[], float] = time.monotonic):
        self.free, self.base, self.cap, self.clock = free, base, cap, clock
        self._peers: dict[str, _Record] = {}

    def wait(self, peer: str) -> float:
        """Seconds until an attempt from ``peer`` is checked again (0: now)."""
        record = self._peers.get(peer)
        return 0.0 if record is None else max(0.0, record.not_before - self.clock())

    def failed(self, peer: str) -> float:
        """Count a failed attempt from ``peer``; returns the wait it now has, s."""
        record = self._peers.setdefault(peer, _Record())
        record.failures += 1
        beyond = record.failures - self.free
        delay = 0.0 if beyond <= 0 else min(self.base * 2.0 ** (beyond - 1), self.cap)
        record.not_before = self.clock() + delay
        if len(self._peers) > MAX_PEERS:
            del self._peers[min(self._peers, key=lambda p: self._peers[p].not_before)]
        return delay

    def succeeded(self, peer: str) -> None:
        """``peer`` proved it holds the token: forget its failures."""
        self._peers.pop(peer, None)
