"""``shaketest rig check``: open a rig, read its declaration, round-trip a frame of zeros."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..defaults import RIG_CHECK_FRAME_S
from .interface import BackendInfo
from .rig import RigBackend

ZERO_FRAME_SECONDS = RIG_CHECK_FRAME_S  # length of the frame `shaketest rig check` round-trips


@dataclass
class RigCheck:
    """What ``shaketest rig check`` found: the declaration and a zero-frame round trip."""

    info: BackendInfo
    declaration: dict
    round_trip_s: float
    zero_frame_samples: int
    zero_frame_peaks: dict


def check_rig(backend: RigBackend, seconds: float = ZERO_FRAME_SECONDS) -> RigCheck:
    """Open ``backend``, round-trip a frame of zeros, close; return what was seen."""
    info = backend.open()
    try:
        n = max(1, int(round(seconds * info.fs)))
        n_drive = len(info.drive_channels)
        zeros = np.zeros(n) if n_drive == 1 else np.zeros((n, n_drive))
        start = time.perf_counter()
        response = backend.play(zeros)
        elapsed = time.perf_counter() - start
        backend.ramp_down()
    finally:
        backend.close()
    peaks = {name: float(np.max(np.abs(v))) for name, v in response.channels.items()}
    return RigCheck(info, backend.declaration, elapsed, n, peaks)
