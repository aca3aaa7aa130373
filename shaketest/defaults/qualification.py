"""Defaults of qualification (docs/qualification-spectra.md, docs/qualification-sweep.md,
docs/qualification-sequence.md): the sweep and the sine-beat, the synthesis, a plan's table,
axes and passes, what a resonance is.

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

# --- the sine sweep and the sine-beat (docs/qualification-sweep.md) ----------------------------

#: start of a resonance search, Hz: below a specimen's first mode
SWEEP_FROM_HZ = 1.0
#: end of a resonance search, Hz: AC156's and IEEE 693's rigid frequency (RIGID_FREQUENCY_HZ)
SWEEP_TO_HZ = 33.0
#: sweep rate, octaves per minute: the usual resonance-search rate (IEEE 693, IEC 60068-2-6
#: use 1–2), slow enough for a 2 %-damped mode to build up
SWEEP_RATE_OCT_PER_MIN = 2.0
#: table-acceleration amplitude of a resonance search, g: low enough not to damage a specimen
#: at its resonance (lowered to what the table and its specimen take when not given)
SWEEP_AMPLITUDE_G = 0.1
#: cycles of the sine in each beat of a sine-beat test: IEEE 693's ten
BEAT_CYCLES = 10
#: beats of a sine-beat test: IEEE 693's five
BEAT_COUNT = 5
#: pause after each beat, s: the specimen's free vibration dies out between beats
BEAT_PAUSE_S = 2.0

# --- qualification (docs/qualification-spectra.md, docs/qualification-sequence.md) ---------------

#: D5-95 a synthesis aims above the required strong motion, s: the motion's own D5-95 scatters
#: a few tenths of a second about its envelope's with the random phases and the table fit
STRONG_MOTION_MARGIN_S = 0.5
#: threshold of the bracketed duration, g: Bolt's (1973) 0.05 g, the usual one
BRACKETED_THRESHOLD_G = 0.05
#: margin kept inside both TRS/RRS bounds, a fraction of each bound: 5 % keeps a motion
#: compliant through the scatter of a table run (sensor noise, friction, a new seed)
TRS_MARGIN = 0.05
#: rigid frequency, Hz: AC156's and IEEE 693's spectra reach their zero-period acceleration here
RIGID_FREQUENCY_HZ = 33.0
#: total length of a synthesised motion, s: AC156's minimum of 30 s
SYNTHESIS_DURATION_S = 30.0
#: strong motion (D5–95) a synthesised motion must reach, s: AC156's minimum of 20 s
SYNTHESIS_STRONG_S = 20.0
#: high-pass corner of a synthesised motion's table fit, Hz: the test band's lower edge
#: (BAND_HZ), raised by the fit when the stroke needs it
SYNTHESIS_HIGHPASS_HZ = 0.25
#: matching aims the TRS at this multiple of the RRS: 1.08 ≈ √(0.9 · 1.3), the geometric centre
#: of the −10 %/+30 % tolerance (SPECTRUM_TOLERANCE), room on both sides for the table run
SYNTHESIS_AIM = 1.08
#: most matching iterations before the table fit: the error stops improving well before
SYNTHESIS_ITERATIONS = 40
#: most matching passes on the fitted motion (docs/qualification-spectra.md §2, step 4)
SYNTHESIS_REFINEMENTS = 4
#: share of the TRS points a synthesised motion must have within the tolerance: 98 %, one
#: point of 57 may miss (the table run is judged on every point, QUALIFY_TRS_SHARE)
SYNTHESIS_TRS_SHARE = 0.98
#: qualification level of an IEEE 693 RRS: high, the stricter of the standard's two
IEEE693_LEVEL = "high"
#: damping ratio of an IEEE 693 RRS: the standard's own 2 % (others by its adjustment factor)
IEEE693_DAMPING = 0.02
#: first frequency of an IEEE 693 RRS, Hz: where the standard's published shape starts
IEEE693_LOW_HZ = 0.3
#: table of a qualification plan when it names none: the lab table with its light specimen
QUALIFY_PLANT = "lab-specimen-light"
#: axes a qualification plan tests when it lists none
QUALIFY_AXES = ("x",)
#: most passes of a qualification run's iteration: one more than an earthquake test's, the
#: synthesised motion's broad band takes longer to converge (docs/qualification-sequence.md)
QUALIFY_ITERATIONS = 6
#: band of a qualification run's iteration, Hz: up to 50 Hz, past the rigid frequency (33 Hz),
#: so the TRS is controlled up to where it is judged
QUALIFY_BAND_HZ = (0.25, 50.0)
#: share of the judged TRS points a qualification run must have within the tolerance: all
QUALIFY_TRS_SHARE = 1.0
#: shift of a resonance frequency between the searches before and after a test flagged as
#: possible damage, fraction: 10 %
RESONANCE_SHIFT = 0.10
#: cycles of the sweep's ramp in at its start frequency and out at its end
SWEEP_RAMP_CYCLES = 4
