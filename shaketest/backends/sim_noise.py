"""The simulator's sensor noise: one session's stream of standard normals, the next frame's
drawn in a background thread while the chain works on the frame just measured.

A noisy preset (``lab``) needs four normals per control sample, 14 million for an El Centro
run of a pretest and five passes: a tenth of the kernel's own time, spent before each frame
could start. numpy's generator fills an array without holding the interpreter lock, so the
next frame's block is drawn beside the chain's work (identification, limit check, the
artifact) on another core, and is ready when the frame is played.

The values are the stream's, in order, whatever the frames' sizes: a generator's normals do
not depend on how the draws are split (tests/test_sim_noise.py), a block drawn ahead is the
next one of the stream, and a frame of another size takes what it needs from the block and
leaves the rest for the frame after it. So a run is bit-identical to one drawing each frame's
noise when it plays.
"""

from __future__ import annotations

import threading

import numpy as np

#: rows (control samples) up to which the next frame's noise is drawn ahead: 32 MB, far above
#: a 5 s frame at 10 kHz (50 000), so a single huge frame is never held twice
MAX_AHEAD_ROWS = 1 << 20
#: rows below which a frame's noise is drawn when it plays: a thread costs more than a short
#: frame's draw (a sweep's 0.2 s frames), an iterate or pretest frame (5 s, 50 000) is above
MIN_AHEAD_ROWS = 1 << 15
COLUMNS = 4  # displacement, velocity, pressure, acceleration sensor


class NoiseStream:
    """The standard normals of ``rng``, (rows × 4) per frame, drawn one frame ahead."""

    def __init__(self, rng: np.random.Generator, max_ahead: int = MAX_AHEAD_ROWS,
                 min_ahead: int = MIN_AHEAD_ROWS):
        self._rng, self._max_ahead, self._min_ahead = rng, max_ahead, min_ahead
        self._buffer = np.zeros((0, COLUMNS))
        self._thread: threading.Thread | None = None
        self._drawn: np.ndarray | None = None

    def take(self, rows: int) -> np.ndarray:
        """The next ``rows`` × 4 normals of the stream (C-contiguous), and the same number
        after them started in the background."""
        self._collect()
        have = self._buffer
        if have.shape[0] >= rows:
            out, self._buffer = have[:rows], have[rows:]
        else:
            more = self._rng.standard_normal((rows - have.shape[0], COLUMNS))
            out = np.concatenate([have, more]) if have.shape[0] else more
            self._buffer = np.zeros((0, COLUMNS))
        self._ahead(rows)
        return out

    def _ahead(self, rows: int) -> None:
        need = rows - self._buffer.shape[0]
        if need <= 0 or not self._min_ahead <= rows <= self._max_ahead:
            return
        started = threading.Event()

        def draw():
            started.set()
            try:
                self._drawn = self._rng.standard_normal((need, COLUMNS))  # fills without the GIL
            except MemoryError:  # the frame that needs it draws it itself
                pass

        self._thread = threading.Thread(target=draw, name="sim-noise", daemon=True)
        self._thread.start()
        started.wait()  # it holds the GIL only until the fill begins: the kernel runs beside it

    def _collect(self) -> None:
        """Wait for the block being drawn and put it behind what is left of the last one."""
        if self._thread is None:
            return
        self._thread.join()
        self._thread = None
        drawn, self._drawn = self._drawn, None
        if drawn is not None:  # None: the draw failed (no memory), the stream is where it was
            self._buffer = np.concatenate([self._buffer, drawn]) if self._buffer.shape[0] \
                else drawn
