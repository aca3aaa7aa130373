"""What a record must be to be played as an earthquake, and what the stroke fit may change.

:func:`check_record_span` refuses what cannot be an earthquake record (too short for the band,
or a piece of a longer one); :func:`judge_conditioning` judges the change the stroke fit made
(the high-pass corner raised) against
:data:`~shaketest.defaults.CONDITIONING_SPECTRUM_TOLERANCE` before anything is played
(docs/acceptance.md, "Conditioning that changes the record").
"""

from __future__ import annotations

from ..defaults import CONDITIONING_SPECTRUM_TOLERANCE, RECORD_START_MAX_S, SPECTRUM_BAND_HZ
from ..errors import InputError
from ..signals.trace import Trace
from ..signals.units import G


def check_record_span(record: Trace, band) -> None:
    """Refuse what cannot be an earthquake record: shorter than one period of the band's
    high-pass corner (the band's lowest frequency is not in it at all), or starting later than
    :data:`RECORD_START_MAX_S` (a piece cut from a longer record, or a first column that is not
    time). Pre-event samples at negative times are a record's own and are kept."""
    name = record.meta.get("source_file") or record.meta.get("name") or record.name
    lo = float(band[0])
    if lo > 0 and record.duration < 1.0 / lo:
        raise InputError(f"record {name}: {record.npts} samples, {record.duration:.3g} s, "
                         f"shorter than one period of the {lo:g} Hz high-pass corner "
                         f"({1.0 / lo:.3g} s): not an earthquake record; give the whole record "
                         "or raise the band's low corner")
    t0 = float(record.meta.get("t0", 0.0) or 0.0)
    if t0 > RECORD_START_MAX_S:
        raise InputError(f"record {name}: its time column starts at t = {t0:g} s; a record "
                         f"starts at 0 (or before, with pre-event samples): this looks like a "
                         "piece of a longer record, or its first column is not time; give the "
                         "whole record or shift its time column to start at 0")


def judge_conditioning(cond, accepted: bool, name: str = "",
                       can_accept: bool = True) -> str | None:
    """What the stroke fit did to the record, judged against
    :data:`~shaketest.defaults.CONDITIONING_SPECTRUM_TOLERANCE` before anything is played.

    Returns
    -------
    str or None
        The line to warn with when the corner was raised (None when nothing changed).

    Raises
    ------
    InputError
        The response spectrum changed by more than the tolerance and ``accepted`` is False.
    """
    if not cond.corner_raised:
        return None
    lo, used = cond.band_requested[0], cond.band[0]
    what = (f"record {name or cond.acceleration.meta.get('record', '')!r} at "
            f"{cond.pga / G:.3g} g: fitting the table's stroke raised the high-pass corner from "
            f"{lo:g} Hz to {used:.3g} Hz and changed its 5 %-damped response spectrum over "
            f"{SPECTRUM_BAND_HZ[0]:g}–{SPECTRUM_BAND_HZ[1]:g} Hz by "
            f"{100 * cond.spectrum_change:.1f} %")
    tol = f"{100 * CONDITIONING_SPECTRUM_TOLERANCE:g} %"
    if cond.within_tolerance:
        return f"{what} (within the {tol} tolerance)"
    if not accepted:
        fix = ("lower --pga, or pass --accept-conditioning to test the changed record (its "
               "TRS is then also judged against the record as given)" if can_accept else
               "lower --pga (a multi-axis run takes no --accept-conditioning)")
        raise InputError(f"{what}, more than the {tol} tolerance: the test would not "
                         f"reproduce the record; {fix}")
    return f"{what}, more than the {tol} tolerance, accepted with --accept-conditioning"
