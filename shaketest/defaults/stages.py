"""Defaults of the test stages: the sine's measurement, frames, a record's checks, the
friction identification's moves and the interlocks' high-frequency detector.

Re-exported by :mod:`shaketest.defaults` (read them as ``defaults.NAME``). Imports nothing.
"""

#: a sine's steady state is measured after this long at full amplitude, s
SINE_SETTLE_S = 2.0
#: a sine is measured at least this long (whole cycles), s
SINE_MEASURE_S = 2.0
#: frames a sine or a beat is played in, s: the overshoot guard judges each as it is measured
GUARD_FRAME_S = 1.0
#: the drive is tapered to rest over this much of the (still) padding at each end, s
DRIVE_EDGE_S = 0.25
#: latest first sample of a record file's time column, s: files start at 0 or one step, or
#: before 0 with pre-event samples; later than this, the file is a piece of a record
RECORD_START_MAX_S = 1.0
#: frequency below and above which an impedance's deviation from the simulator's analytic loop
#: is reported apart, Hz: friction dominates below it, the oil column above
IMPEDANCE_MODEL_SPLIT_HZ = 8.0
#: speed of the friction identification's slow moves between levels, m/s (capped by the
#: level's own velocity)
FRICTION_REPOSITION_VELOCITY = 0.05
#: bristle time constant σ1/σ0 printed when the measurement cannot resolve σ1, s: 1 ms
FRICTION_FALLBACK_SIGMA1_TIME_S = 1e-3
#: corner of the high-frequency acceleration interlock's high-pass, Hz: above any test's
#: content, where the inner loop's instability rings
INTERLOCK_HIGH_FREQUENCY_CORNER_HZ = 250.0
#: RMS window of the high-frequency acceleration interlock, s: a few cycles at its corner
INTERLOCK_HIGH_FREQUENCY_WINDOW_S = 0.02
