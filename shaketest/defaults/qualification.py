"""Defaults of qualification's tools (docs/qualification-spectra.md,
docs/qualification-sweep.md) beside those in the package's table (``SYNTHESIS_*``, ``SWEEP_*``,
``BEAT_*``, ``QUALIFY_*`` in :mod:`shaketest.defaults`): the synthesis's rate, the sweep's
compression loop, what a resonance is.

Re-exported by :mod:`shaketest.defaults` (read them as ``defaults.NAME``). Imports nothing.
"""

#: rate of the spectrum matching, Hz: content up to SYNTHESIS_MATCH_TOP_HZ, four samples per
#: period of its top
SYNTHESIS_RATE_HZ = 200.0
#: matching holds the RRS's last value (its ZPA) up to here, Hz: past the rigid frequency, so
#: the motion's ZPA is the RRS's
SYNTHESIS_MATCH_TOP_HZ = 50.0
#: TRS at the rigid frequency over the table's PGA above which the motion is not rigid there:
#: a rigid oscillator reads its base's peak, so 10 % more is content resonating it
QUALIFY_RIGIDITY_LIMIT = 1.10
#: a beat's response is looked at until this share of a beat after its command ends (lag)
BEAT_TAIL = 0.1
#: a peak of the transmissibility must rise at least this high (|T|) to count as a resonance
RESONANCE_MIN_AMPLIFICATION = 2.0
#: a resonance's fit uses the spectral estimate within this many half-power half-widths of
#: its peak
RESONANCE_FIT_HALF_WIDTHS = 3.0
#: "outside the resonance" in a sweep's result: farther than this many half-power half-widths
#: ζfₙ from every fₙ
RESONANCE_OUTSIDE_HALF_WIDTHS = 3.0
#: the sweep's compression loop (docs/qualification-sweep.md §3): a rising drive gain moves by
#: (target/measured)^γ per frame, γ this (1: all at once)
SWEEP_CONTROL_GAIN = 0.8
#: ... by at most this factor per frame
SWEEP_MAX_STEP = 1.5
#: ... and stays within [1/this, this] of the rigid-table drive
SWEEP_MAX_CORRECTION = 4.0
#: the shortest frame of the compression loop (whole cycles), s
SWEEP_FRAME_S = 0.2
