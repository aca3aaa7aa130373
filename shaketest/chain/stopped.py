"""What a stage keeps when playback stops early: an interlock trip, a backend failure, Ctrl-C.

The stage writes its artifact with ``status = "incomplete"``, the reason, only the finite
measured samples (an artifact never holds NaN or inf), and, after an interlock trip, the trip
(root attribute ``interlock_trip``: detector, value, limit, units, time) and what the table
measured while it was brought to rest (``interlock_trip/ramp_down/<channel>``). See
docs/safety.md and docs/artifacts.md.
"""

from __future__ import annotations

import numpy as np

from ..backends.interface import PlaybackInterrupted, Response
from ..errors import BackendError, in_cause_chain
from ..safety.interlocks import InterlockTrip


def trip_of(exc: BaseException | None) -> InterlockTrip | None:
    """The interlock trip behind ``exc`` (itself or its cause/context chain), if any."""
    return in_cause_chain(exc, InterlockTrip)


def finite_part(response: Response | None) -> Response | None:
    """``response`` up to (not including) the first sample where any channel is NaN or inf."""
    if response is None or not response.channels:
        return response
    n = response.npts
    for data in response.channels.values():
        bad = np.flatnonzero(~np.isfinite(np.asarray(data)))
        if bad.size:
            n = min(n, int(bad[0]))
    if n == response.npts:
        return response
    return Response({k: np.asarray(v)[:n].copy() for k, v in response.channels.items()},
                    response.fs, dict(response.units))


def as_response(result) -> Response | None:
    """A multi-axis :class:`~shaketest.backends.multiaxis_sim.MultiAxisResult` (n × channels,
    ``names``, ``units``) as a :class:`Response` of the same channels; a Response or None as is."""
    if result is None or isinstance(result, Response):
        return result
    return Response({n: result.data[:, k] for k, n in enumerate(result.names)}, result.fs,
                    dict(zip(result.names, result.units, strict=True)))


def measured(exc: PlaybackInterrupted) -> Response | None:
    """The finite part of everything measured before playback stopped."""
    return finite_part(exc.partial)


def mark_stopped(art, exc: BaseException) -> None:
    """Mark ``art`` incomplete with the reason, and record an interlock trip if there was one."""
    art.status = "incomplete"
    art.attrs["incomplete_reason"] = str(exc)
    trip = trip_of(exc)
    if trip is None:
        return
    art.attrs["interlock_trip"] = trip.as_dict()
    ramp = finite_part(as_response(trip.ramp_down))  # a multi-axis trip's too
    if ramp is not None:
        for name, data in ramp.channels.items():
            art.add(f"interlock_trip/ramp_down/{name}", data, ramp.units[name])


def stop_error(exc: PlaybackInterrupted, output) -> BackendError:
    """The one-line error a stage raises after writing its incomplete artifact to ``output``."""
    return BackendError(f"{exc}; what was measured is in {output} (incomplete)")
