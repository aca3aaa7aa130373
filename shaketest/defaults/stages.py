"""Defaults of the test stages beside the core table's: the sine test, the sine's measurement,
frames, a record's checks, the friction identification (docs/friction-identification.md) and
the interlocks' high-frequency detector.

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

# --- friction identification (docs/friction-identification.md) ---------------------------------

#: velocity levels of the Stribeck runs, log-spaced: enough points to fit F_c, F_s, v_s, σ2
FRICTION_LEVELS = 14
#: lowest cruise velocity, m/s: well inside the Stribeck region of a hydraulic table
FRICTION_V_MIN = 1e-3
#: amplitude of the pre-sliding sines, µm: a few µm keeps the bristles from sliding
FRICTION_PRESLIDING_AMPLITUDE_UM = 8.0
#: share of the stroke (either side of centre) a Stribeck run travels across
FRICTION_STROKE_FRACTION = 0.75
#: peak of the sin² acceleration pulse between cruises, m/s²: at most half a table's limit
FRICTION_ACCELERATION = 20.0
#: cruise a Stribeck pass aims at, s (capped by the stroke)
FRICTION_CRUISE_S = 1.5
#: measured cruise each direction needs at a level, s: fast levels repeat passes until it
FRICTION_MIN_WINDOW_S = 0.3
#: cruise left out after each acceleration pulse, m (or FRICTION_SETTLE_S, whichever is
#: longer): the bristles settle over a few F_s/σ0 of travel after a reversal
FRICTION_SETTLE_DISTANCE = 0.5e-3
#: ... s: the loop settles over a few oil-column periods after the pulse
FRICTION_SETTLE_S = 0.03
#: start amplitude of the decaying 5 Hz sine that relieves the bristles before the
#: pre-sliding sines, m
FRICTION_RELIEF_AMPLITUDE = 0.25e-3
#: frequencies of the pre-sliding sines, Hz: two octaves and more for σ0 and σ1
FRICTION_PRESLIDING_FREQS_HZ = (2.0, 5.0, 10.0, 20.0)
#: measured time of each pre-sliding sine, s (rounded up to whole cycles)
FRICTION_PRESLIDING_S = 3.0

# --- the sine test ------------------------------------------------------------------------------

#: sine test frequency, Hz: mid-band, where the table tracks well
SINE_FREQ_HZ = 2.0
#: sine test table-acceleration amplitude, g
SINE_AMPLITUDE_G = 0.2
#: cycles of cosine ramp into and out of a sine test
SINE_RAMP_CYCLES = 2
#: harmonics a cycle's tracking fits by default: the fundamental and 2…5 (the distortion of
#: a sine test and a sweep is read from 2…5)
TRACKING_HARMONICS = 5
