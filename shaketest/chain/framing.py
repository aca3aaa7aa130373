"""How a drive is cut into frames and joined again: frame bounds, the splice crossfade, the
taper to rest at both ends (docs/theory.md §6)."""

from __future__ import annotations

import numpy as np

from ..defaults import DRIVE_EDGE_S


def splice_window(n: int) -> np.ndarray:
    """Raised cosine rising from 0 to 1 over ``n`` samples; its complement fades out.

    w and 1 − w sum to one and have zero slope at both ends, so a crossfade between two
    smooth drives is continuous in value and in slope.
    """
    k = (np.arange(n) + 0.5) / n
    return 0.5 - 0.5 * np.cos(np.pi * k)


#: the drive is tapered to rest over this much of the (still) padding at each end, s
EDGE_SECONDS = DRIVE_EDGE_S


def rest_taper(npts: int, n_edge: int) -> np.ndarray:
    """1 inside, raised cosine to exactly 0 over ``n_edge`` samples at each end.

    The FIR's pre- and post-ringing would otherwise leave the drive off rest at t = 0 and at
    the end: a step that the table turns into an acceleration spike.
    """
    w = np.ones(npts)
    if n_edge > 0:
        ramp = splice_window(n_edge)
        w[:n_edge] = ramp
        w[npts - n_edge:] = ramp[::-1]
        w[0] = w[-1] = 0.0
    return w


def frame_bounds(npts: int, frame_samples: int) -> list[tuple[int, int]]:
    """(start, stop) of each frame; a short remainder joins the last frame."""
    starts = list(range(0, npts, frame_samples))
    if len(starts) > 1 and npts - starts[-1] < frame_samples // 2:
        starts.pop()
    return [(s, starts[i + 1] if i + 1 < len(starts) else npts) for i, s in enumerate(starts)]
