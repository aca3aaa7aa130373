"""Every default of a test, written once: the library, the campaigns and the CLI all read these.

One name per default, with its units and why it has the value it has. A stage's dataclass field,
a function's keyword, a campaign key and a command-line option take their default from here, so
they cannot drift apart (``tests/test_defaults.py`` fails on a copy of a distinctive literal
elsewhere in the package). SI units, except where a name says g (the user's edge), % or Hz.
The paper's table itself (hydraulics, friction, payload, rates, limits) is not here: it lives
in ``plant/presets/paper.toml`` only (read through :mod:`shaketest.plant.paper`).

This module imports nothing of the package (layer 0, docs/architecture.md).
"""

from __future__ import annotations

# --- what runs, and on what -------------------------------------------------------------------

#: plant preset of the simulated table: the paper's section 4 table (docs/theory.md §1)
PLANT = "paper"
#: table behind the backend: the simulator, which needs no hardware
BACKEND = "sim"
#: inner loop: the paper's backstepping integral law, the best tracker on every preset
#: (docs/control-design.md); one of :func:`shaketest.control.registry.names`
CONTROLLER = "backstepping"
#: seed of sensor noise and random drives: 0, so a run repeats bit for bit
SEED = 0
#: record of an earthquake test: the paper's El Centro (docs/acceptance.md)
RECORD = "elcentro"
#: target peak acceleration of the reference, g: the paper's El Centro level (Figs. 10–15)
PGA_G = 0.26
#: raise the high-pass corner until the drive fits the stroke, rather than refuse the record
FIT_STROKE = True
#: plant preset of a multi-axis test when none is named (the multi-axis API and simulator): the
#: two-translation table, the smallest multi-axis one (docs/multiaxis.md)
MULTIAXIS_PLANT = "biaxial"
#: inner loop of a friction identification: PID needs no friction model, so it runs on a table
#: nobody has identified yet (docs/friction-identification.md)
FRICTION_CONTROLLER = "pid"

# --- the band and the pretest (Step 1) ---------------------------------------------------------

#: identification and test band, Hz: the paper's 0.25–20 Hz, El Centro's content on a ±50 mm table
BAND_HZ = (0.25, 20.0)
#: pretest noise level: 0.02 g RMS table acceleration, small next to any test, well above noise
PRETEST_LEVEL = 0.02
#: units of PRETEST_LEVEL: "g" (table-acceleration RMS) or "mm" (drive RMS)
PRETEST_LEVEL_UNITS = "g"
#: lower the default pretest level on a table that cannot play it to one that fits STROKE_MARGIN
#: of every limit (docs/safety.md): it serves the identification, it is no test requirement; a
#: level the user gives is played or refused
FIT_PRETEST_LEVEL = True
#: pretest length including ramps, s: 13 Welch averages of 2 cycles of 0.25 Hz at 1 kHz
PRETEST_DURATION_S = 60.0
#: quantity with a flat pretest spectrum: acceleration, so H has the same SNR across the band
PRETEST_WHITE = "acceleration"
#: frames of a multi-axis pretest's drive, s (each limit-checked before it moves, the state
#: carried over between them; docs/multiaxis-chain.md §1)
MULTIAXIS_PRETEST_FRAME_S = 5.0
#: a multi-axis pretest's yaw noise peaks at most this fraction of the yaw limit
MULTIAXIS_PRETEST_YAW_FRACTION = 0.5

# --- identification and inversion (Steps 2–3) ---------------------------------------------------

#: estimator of H⁻¹: h1, Eq. 32 (H⁻¹ = S_ii/S_io)
IDENTIFY_METHOD = "h1"
#: coherence γ² under which H⁻¹ is Tikhonov-weighted (docs/theory.md, regularisation)
REGULARIZE_COHERENCE_MIN = 0.9
#: condition number of an FRF matrix above which H⁺ is Tikhonov-regularised (theory §4.1)
REGULARIZE_CONDITION_MAX = 100.0

# --- conditioning a record for a table ----------------------------------------------------------

#: drive (data) rate of a conditioned record, Hz: the paper's 1 kHz controller data rate
DRIVE_RATE_HZ = 1000.0
#: fraction of the stroke and velocity limits a fitted drive may use: 10 % kept for tracking error;
#: a level fitted to the table (the pretest's) keeps the same 10 % below every limit
STROKE_MARGIN = 0.9
#: cosine ramps and still padding at each end of a conditioned drive, s
CONDITION_RAMP_S = 0.5
#: largest change of a record's 5 %-damped response spectrum over 1–20 Hz that fitting the
#: stroke (raising the high-pass corner) may make without the user's consent, fraction: 10 %,
#: the lower side of the TRS tolerance below: a larger loss alone would fail a TRS judged
#: against the record as given (docs/acceptance.md, "Conditioning that changes the record")
CONDITIONING_SPECTRUM_TOLERANCE = 0.10

# --- iteration (Steps 3–8, docs/theory.md) -------------------------------------------------------

#: most passes of an iterative test: the paper's 5
ITERATIONS = 5
#: passes above which the CLI warns of the cost (every pass plays the whole record)
MANY_PASSES = 20
#: frame length, s: 4 Welch segments of FRAME_NPERSEG at 1 kHz, short enough to follow a change
FRAME_S = 10.0
#: crossfade between frames' drives, s: continuous value and slope at every joint
SPLICE_S = 0.25
#: run-to-run correction gain β: < 1 converges for inverse errors up to (2 − β)/β ≈ 150 %
BETA = 0.8
#: largest accepted β: at 1.5 an inverse a third too large already fails to converge
BETA_MAX = 1.5
#: re-identify H⁻¹ after every frame (the paper's online procedure)
ONLINE_UPDATE = True
#: Welch segment of a frame's re-identification, samples: 2 s at 1 kHz
FRAME_NPERSEG = 2048
#: coherence above which a frame's estimate is merged: a few seconds of motion scatter below it
FRAME_COHERENCE_MIN = 0.995
#: weight of a frame's estimate in the merge: follows a real change over a few frames
MERGE_ALPHA = 0.3

# --- staged levels (docs/theory.md §9) ----------------------------------------------------------

#: largest change |ρ − 1| the level-to-level FRF extrapolation (eq. 9.1) may make at any
#: frequency: a straight line through two reduced levels is a first-order guess, and a guess
#: that more than halves or doubles the table's response is more likely scatter than physics
LEVEL_PREDICTION_MAX_CHANGE = 0.5
#: bins the extrapolated ratio ρ is averaged over: removes single-bin Welch scatter, far
#: narrower than a specimen resonance's half-power band on the pretest's grid
LEVEL_RHO_SMOOTH_BINS = 3
#: g, the level every record of `shaketest bench --only yielding` is scaled to: `lab-specimen-
#: yielding`'s El Centro level, which takes the shipped specimen well past yield
BENCH_YIELDING_PGA_G = 0.3
#: issue 25's bound on the first full-level run's broadband correlation (done when)
BENCH_YIELDING_CORRELATION = 0.98
#: issue 25's bound on its in-band RMS error, fraction
BENCH_YIELDING_INBAND = 0.05
#: issue 25's bound on its share of TRS/RRS points within −10/+30 %
BENCH_YIELDING_TRS_SHARE = 0.95
#: issue 25's share of the cases that must meet all three
BENCH_YIELDING_CASES_SHARE = 0.90
#: FIR length of a frame's inverse, samples: 2 s at 1 kHz
FRAME_TAPS = 2048
#: online correction of the drive within a run (docs/theory.md §6.2): "auto" runs it when the
#: backend declares a yielding specimen ([specimen] model = "bouc-wen"), "on" always, "off" never
ONLINE_CORRECTION = "auto"
#: the values --online-correction takes
ONLINE_CORRECTION_MODES = ("auto", "on", "off")
#: fraction of a frame's measured ratio T − 1 the correction steps by
CORRECTION_GAIN = 1.0
#: coherence (drive→response and drive→reference) a frequency needs to be corrected at
CORRECTION_COHERENCE_MIN = 0.9
#: |T − 1| must exceed this many standard errors of the frame's estimate: noise is not corrected
CORRECTION_SIGNIFICANCE = 3.0
#: |T − 1| below this is not corrected either: a drive already within 2 % is left as it is
CORRECTION_DEADBAND = 0.02
#: largest change of the correction factor in one frame, |ΔM|
CORRECTION_STEP_MAX = 0.25
#: largest correction factor away from 1, |M − 1|
CORRECTION_MAX = 0.5
#: Welch segment of a frame's correction estimate, samples: 1 s at 1 kHz
CORRECTION_NPERSEG = 1024
#: stop the passes when one no longer improves (docs/theory.md, stall rule)
STOP_ON_STALL = True
#: a pass improving the in-band error by less than this fraction of the best so far stalls
STALL_FRACTION = 0.03
#: width of the frequency smoothing of the error periodogram in the correction gain, Hz
UPDATE_SMOOTH_HZ = 0.5
#: multiple of the declared noise power subtracted in the correction gain (1: the Wiener gain)
UPDATE_NOISE_MARGIN = 1.0

# --- judging a run (docs/acceptance.md) ----------------------------------------------------------

#: band of the TRS/RRS response-spectrum comparison, Hz: where a specimen's modes lie
SPECTRUM_BAND_HZ = (1.0, 20.0)
#: damping ratio of the response-spectrum oscillators: the usual 5 %
SPECTRUM_DAMPING = 0.05
#: log-spaced oscillator frequencies of a response spectrum over SPECTRUM_BAND_HZ
SPECTRUM_POINTS = 60
#: accepted TRS/RRS deviation (below, above), fraction: −10 %/+30 %, the usual qualification band
SPECTRUM_TOLERANCE = (-0.10, 0.30)
#: band of the "table acceleration content" check, Hz (its top is cut at the Nyquist rate)
HIGH_BAND_HZ = (50.0, 500.0)
#: out-of-band error allowed: this many times the declared acceleration sensor noise ...
OOB_NOISE_FACTOR = 3.0
#: ... or this fraction of the reference's RMS, whichever is larger
OOB_REFERENCE_FRACTION = 0.02

# --- the acceptance specification (docs/acceptance.md, "The acceptance specification") ---------
# Every criterion a run is judged on, with its default threshold. A plant file's, a campaign's
# ``[acceptance]`` table and ``--accept NAME=VALUE`` override them (in that order).

#: in-band correlation of achieved and reference, at least: 0.99 is lab practice for an
#: iterated earthquake test (no standard sets it); noise alone caps it at 1/√(1 + ε_floor²)
ACCEPT_CORRELATION = 0.99
#: in-band RMS error, at most (fraction): 3 %, lab practice for an iterated test (no standard
#: sets it; the sensor floor of `lab` at 0.2 g is 0.7–1.2 %)
ACCEPT_INBAND_RMS_ERROR = 0.03
#: largest instantaneous error over the reference's peak, at most (fraction): the PGA
#: tolerance below applied to every sample (no standard sets it)
ACCEPT_INSTANTANEOUS_PEAK_ERROR = 0.10
#: PGA error |PGA_a − PGA_r|/PGA_r, at most (fraction): ±10 %, the usual lab tolerance on the
#: peak of a reproduced record (no standard sets it)
ACCEPT_PGA_ERROR = 0.10
#: content of the 50–500 Hz band over what the sensor noise alone puts there, at most: 5×
#: (no standard; the inner loop's friction spikes and noise show here, docs/acceptance.md)
ACCEPT_HIGH_BAND_RATIO = 5.0
#: sine test: acceleration distortion re the fundamental, at most (%): 25 %, IEC 60068-2-6
ACCEPT_SINE_DISTORTION_PCT = 25.0
#: sine test: fundamental acceleration amplitude error, at most (%): ±15 % at the reference
#: point, IEC 60068-2-6
ACCEPT_SINE_AMPLITUDE_ERROR_PCT = 15.0
# the multi-axis run's interplay of its axes (docs/acceptance.md, "Multi-axis runs")
#: in-band RMS of an undriven translation over the largest driven one's, at most (fraction):
#: 5 %, lab practice for an earthquake table (IEC 60068-2-6 allows a vibration table's
#: transverse motion up to 50 %, far looser; no seismic standard sets one)
ACCEPT_COUPLING = 0.05
#: peak of each held rotation (roll, pitch, yaw) over its limit, at most (fraction): 1 %, a
#: platen that rocks by more tests its specimen with a motion nobody asked for (lab practice)
ACCEPT_ROTATION = 0.01
#: peak force fight of redundant actuators over one actuator's rated force, at most
#: (fraction): 5 %, the force the actuators spend against each other instead of on the platen
#: (lab practice for over-actuated tables)
ACCEPT_FORCE_FIGHT = 0.05
#: |zero-lag correlation| of two achieved (or given) components, at most: 0.3, the bound
#: qualification practice for simultaneous multi-axis tests sets (IEEE 344, AC156)
ACCEPT_AXES_CORRELATION = 0.3
#: mean magnitude-squared coherence of two components over the judged band, at most: 0.5,
#: the same practice's bound on coherence between the axes
ACCEPT_AXES_COHERENCE = 0.5
#: Welch segment of that coherence, s: 4 s resolves 0.25 Hz, and a 30 s motion gives 14
#: half-overlapping segments (two independent noises then read about 1/14)
INDEPENDENCE_SEGMENT_S = 4.0
#: fewest half-overlapping segments a short record's coherence is averaged over (its segments
#: are shortened to reach it)
INDEPENDENCE_MIN_SEGMENTS = 8
#: most draws of a component's random phases a multi-component synthesis tries for one that
#: is independent of the components before it
SYNTHESIS_INDEPENDENCE_DRAWS = 8
#: a criterion that worsens in each of this many consecutive passes is warned of
WORSENING_PASSES = 2
#: ... and by at least this fraction in all over those passes
WORSENING_FRACTION = 0.03
#: the stall stop needs this many consecutive passes that do not improve on the best before
#: them (one noisy pass is not a trend)
STALL_PASSES = 2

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

# --- the rig emulator (docs/rig-protocol.md) ---------------------------------------------------

#: interface `rig serve` listens on: this machine only (another needs --allow-remote and a token)
RIG_HOST = "127.0.0.1"
#: TCP port `rig serve` listens on: in the private range (49152–65535), assigned to no service
RIG_PORT = 50020
#: client silence, s, after which the rig ramps down by itself: a few missed frames, not one
RIG_HEARTBEAT_TIMEOUT_S = 3.0
#: time, s, a new connection has in all to authenticate: a slow client, never a squatter
RIG_HANDSHAKE_TIMEOUT_S = 2.0

#: longest wait, s, for a prompt answer from a rig (connect, handshake steps, confirmations)
RIG_TIMEOUT_S = 5.0
#: least estimated entropy, bits, of a rig token: a recorded handshake lets anyone test guesses
#: offline, and 2⁹⁶ guesses are beyond any search; a 16-letter word estimates at most 75
RIG_TOKEN_MIN_BITS = 96.0
#: failed authentications from one address answered at once; a mistyped token is not an attack
RIG_AUTH_FREE_FAILURES = 3
#: s the next attempt waits after the first failure beyond those, doubling with each further
#: failure up to RIG_AUTH_BACKOFF_MAX_S
RIG_AUTH_BACKOFF_S = 1.0
#: s, the longest wait between two checked attempts: a guesser gets one try a minute
RIG_AUTH_BACKOFF_MAX_S = 60.0
#: bytes a response file of the files:DIR exchange may have (rig.toml 'max_response_bytes'):
#: 64 MiB holds a 4-minute frame at 1 kHz of 10 columns written with 17 digits; parsing one
#: costs a few times its size in memory, and a file past it is refused unread
FILES_MAX_RESPONSE_BYTES = 64 * 1024 * 1024
#: the most 'max_response_bytes' may declare: 1 GiB (a bigger answer is not one frame's)
FILES_MAX_RESPONSE_BYTES_CAP = 1024 * 1024 * 1024

# --- outputs ------------------------------------------------------------------------------------

#: what a report writes: every output it can (self-contained HTML, PDF, PNG figures)
REPORT_FORMATS = ("html", "pdf", "png")
#: units of an exported drive: SI, as the artifacts store it
EXPORT_UNITS = "m"
#: free space an output needs beyond its estimated size, as a fraction of it: HDF5's chunk
#: and metadata overhead is a few per cent; the rest is room for an estimate that is short
OUTPUT_SPACE_MARGIN = 0.25
#: and in bytes on top: attributes, provenance and the file's own structures (a small
#: artifact is mostly these)
OUTPUT_SPACE_SLACK_BYTES = 1 << 20
#: numba's cache folder of another kernel version is removed once unused this long, s: a day.
#: Every process touches its own folder when it starts, so only versions no process has started
#: with for a day go; one still running from before loses cached code, never its run (numba
#: recreates a missing folder when it saves; docs/control-design.md)
JIT_CACHE_STALE_S = 24 * 3600.0

# --- resonant specimens and the amplitude of sine-type tests (docs/safety.md) -------------------

#: peak absolute acceleration a specimen may see when its plant file declares no
#: [specimen.limits], g: above the 1.7–3.3 g the shipped specimen presets reach in their
#: documented sweeps and beats, below the 11 g an unguarded sine gave a 1.5 %-damped specimen
SPECIMEN_ACCELERATION_LIMIT_G = 5.0
#: peak drift (displacement relative to the table) a specimen may see by default, m: a
#: conservative guard a lab replaces with its specimen's rating
SPECIMEN_DRIFT_LIMIT_M = 0.05
#: a yielding specimen's storey-drift interlock trips when a storey's drift reaches this
#: fraction of its declared ``storey_drift_limit``: the storeys go on moving while the table
#: is brought to rest, and the margin keeps that overshoot within the limit (docs/safety.md,
#: "Storey drift")
STOREY_DRIFT_TRIP_FRACTION = 0.9
#: the softened shear buildings a yielding specimen's drift is also predicted with before a
#: drive plays (the substitute structure, docs/safety.md eq. SD.3): this many storey stiffness
#: factors, geometric from 1 down to the secant stiffness at the storey drift limit, each with
#: the equivalent damping ζ0 + coefficient × (1 − 1/√μ) of its ductility μ (Gulkan and Sozen)
SUBSTITUTE_STIFFNESS_STEPS = 6
#: the coefficient of the substitute structure's equivalent damping (Gulkan and Sozen's 0.2)
SUBSTITUTE_DAMPING_COEFFICIENT = 0.2
#: how far the table's fundamental may exceed the command (fraction of the command amplitude)
#: in a sine, a beat or a sweep: past it the test stops and the table is ramped down
AMPLITUDE_OVERSHOOT = 0.10
#: a sine plays the rigid-table drive unless the predicted table response exceeds it by more
#: than this fraction, and the drive cut by the prediction beyond it (so a table the sine
#: already tracked plays exactly what it did)
SINE_FEEDFORWARD_DEADBAND = 0.02
#: largest correction of a drive by a predicted table response (either way): a prediction
#: asking for more is not trusted and the test is refused
FEEDFORWARD_MAX_GAIN = 4.0
#: the sweep's drive gain may not rise above (1 + this) times the smallest gain measured right
#: within the hold below (docs/qualification-sweep.md §3a)
SWEEP_RISE_MARGIN = 0.03
#: the hold, in time constants 1/(ζωₙ) of the declared specimen: a dip of the table's response
#: its free vibration fills again is over by then (e^-2 of it is left)
SWEEP_HOLD_TIME_CONSTANTS = 2.0
#: a sine's hold, from its start: its response builds up over 1/(ζωₙ) (e^-3 short after three)
SINE_HOLD_TIME_CONSTANTS = 3.0
#: a sine's drive gain rises by at most this factor per 0.2 s frame: at an antiresonance the
#: table answers a step of the drive at once and the specimen takes it back only slowly
SINE_MAX_RISE = 1.1
#: a falling drive gain is carried this many times as far along its trend as a rising one
#: (the table's gain climbs fastest just before a peak; tuned on the tuning tables, §3a)
SWEEP_FALLING_LEAD = 1.5
#: a sine-beat after the first is played at the gain its predecessor measured, raised by at
#: most this factor (docs/qualification-sweep.md §6a)
BEAT_MAX_RISE = 1.5

# --- hysteretic specimens ([specimen] model = "bouc-wen", docs/theory.md §8) ---------------------

#: the keys of a Bouc–Wen specimen a plant file may leave out, with the value it then gets: an
#: elastic–plastic loop of moderate knee (n = 2), unloading at the initial stiffness (β = γ), no
#: degradation and no pinching (0 switches each off); the pinching shape (used only when
#: ``pinching`` > 0) is of the order Foliente (1995) fitted to timber joints
HYSTERESIS_DEFAULTS = {"sharpness": 2.0, "beta_fraction": 0.5, "strength_degradation": 0.0,
                       "stiffness_degradation": 0.0, "pinching": 0.0, "pinching_rate": 0.1,
                       "pinching_level": 0.1, "pinching_width": 0.2,
                       "pinching_width_growth": 0.005, "pinching_lambda": 0.5,
                       "storey_drift_limit": 0.05}
#: the running secant stiffness: an excursion of a storey's drift ends (a peak) once the drift
#: has come back this fraction of the yield drift from its extreme (smaller wiggles are the
#: same excursion) ...
SECANT_REVERSAL_FRACTION = 0.02
#: ... and a peak-to-peak secant is taken only over a cycle at least this fraction of the yield
#: drift wide (a smaller one keeps the estimate: it is elastic, at the initial stiffness)
SECANT_SPAN_FRACTION = 0.2

# --- the sine test ------------------------------------------------------------------------------

#: sine test frequency, Hz: mid-band, where the table tracks well
SINE_FREQ_HZ = 2.0
#: sine test table-acceleration amplitude, g
SINE_AMPLITUDE_G = 0.2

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

# --- commissioning a table (docs/commissioning.md) -----------------------------------------------

#: bandwidth, Hz, of the first-contact displacement loop: far below any oil column (≥ 30 Hz) and
#: valve, so its gain margin is ≥ 2ζ_h ω_h / ω_probe whatever the valve (docs/commissioning.md §1)
COMMISSION_PROBE_HZ = 1.0
#: RMS of the measuring drive as a share of each limit (stroke, velocity, acceleration, force):
#: peaks near a fifth of the envelope, on a table of any size
COMMISSION_LEVEL_FRACTION = 0.04
#: length of the measuring drive, s: twelve 8 s segments, half overlapped, for the spectra
COMMISSION_DRIVE_S = 56.0
#: spectral segment, s: 0.125 Hz resolution, to see a 2 Hz specimen at a few % damping
COMMISSION_SEGMENT_S = 8.0
#: hold at rest for the sensor noise, s
COMMISSION_HOLD_S = 4.0
#: top of the measuring band, Hz (capped at 0.35 × the data rate): above the 60–150 Hz valves
#: and 30–150 Hz oil columns a commissioning is meant to fit
COMMISSION_TOP_HZ = 300.0
#: top of the specimen drive, Hz: twice the highest specimen frequency a commissioning looks for
#: (15 Hz), so the resonance and the mass line above it are both in the data
COMMISSION_LOW_TOP_HZ = 30.0
#: Welch segment of the specimen drive's spectra, s: twice the broadband's, so that a lightly
#: damped specimen's half-power band (2 ζ f_s, 0.07 Hz at 2.5 Hz and 1.4 %) spans more of a
#: bin (1/16 s); a narrower bin than the peak's smooths it and the fit lowers its height
#: (docs/commissioning.md §2)
COMMISSION_LOW_SEGMENT_S = 16.0
#: margins every designed inner loop must meet over the fitted model and its uncertainty: the
#: usual robustness floor of a servo loop (min |1 + L| ≥ 0.5 bounds the sensitivity peak at 6 dB)
COMMISSION_MODULUS_MARGIN = 0.5
#: gain margin, dB: the loop survives a doubling of its gain (a flow gain or mass error of 2×)
COMMISSION_GAIN_MARGIN_DB = 6.0
#: phase margin, degrees: the loop survives 30° of unmodelled lag (a valve or delay error)
COMMISSION_PHASE_MARGIN_DEG = 30.0
#: top of the band the continuity equation is fitted over, Hz: the equation holds to 1 % up to
#: here on the simulated table, and the response's coherence falls above the oil column
COMMISSION_FIT_TOP_HZ = 100.0
#: frequencies of the commissioning's verification sines, Hz, across the test band
#: (docs/commissioning.md §6.2)
COMMISSION_SINE_HZ = (2.0, 5.0, 10.0, 20.0, 40.0)
#: share of its limit that each peak of a verification sine may reach: displacement, velocity,
#: acceleration, force and the specimen's acceleration (low level, as the issue asks)
COMMISSION_SINE_FRACTION = 0.1
#: seconds of each verification sine: cosine ramps of 2 s at either end, whole cycles of the
#: middle half of the steady part locked in
COMMISSION_SINE_S = 6.0
#: seconds of the pretest-like random drive each designed loop plays on the twin before it is
#: written (docs/commissioning.md §6.3): a loop that meets its linear margins can still diverge in
#: the nonlinear table within seconds of such a drive
COMMISSION_TWIN_CHECK_S = 30.0
#: most runs the twin check plays for one controller (members × the friction observers'
#: back-offs, docs/commissioning.md §6.4) before it marks the controller not designed
COMMISSION_TWIN_CHECK_PLAYS = 16
#: unseen tables of `shaketest bench --only commissioning` (held-out seeds): each is
#: commissioned, runs 3 records × 3 controllers and El Centro once rehearsed, 4–6 min here
BENCH_COMMISSION_TABLES = 3
#: first held-out seed of the commissioning benchmark (`--first-seed`): seeds 0–3 and 3000–3299
#: are tuning, 1000–1002 were run with an earlier version of the method, 2000–2019 and 2020–2039
#: were the first and second held-out sets and have all been looked at since; 2040 up are held
#: out (docs/commissioning.md §8)
BENCH_COMMISSION_HELD_OUT_SEED = 2040
#: commissioning tables run at once by `shaketest bench --only commissioning` (--workers)
BENCH_COMMISSION_WORKERS = 1
#: held-out family tables with a specimen in `shaketest bench --only amplitude` (besides the
#: issue's two specimens); each runs a sweep, a beat and a sine, about 30 s here
BENCH_AMPLITUDE_TABLES = 6
#: tables `shaketest bench --only commissioning` runs at once: one, so a table's timings are
#: its own on a shared machine (--workers N for a quicker, noisier pass)
BENCH_COMMISSION_WORKERS = 1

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

# --- the horizontal pair (docs/theory.md §6.1) -------------------------------------------------

#: log-spaced oscillator frequencies of a pass's RotD50/RotD100 ratio over SPECTRUM_BAND_HZ
ROTD_POINTS = 20

# --- the live view (docs/live.md) ---------------------------------------------------------------

#: port the live page is served on (127.0.0.1 only): in the private range, beside the rig
#: emulator's; 0 takes any free port (the URL is printed)
LIVE_PORT = 50080
#: the live page's address: the loopback interface only (a page of the table's state is for
#: this machine; forward it with ssh -L to look from elsewhere), as the rig emulator's default
LIVE_HOST = RIG_HOST
#: points per curve the page is sent: a 1000-px-wide plot shows no more, and an update stays a
#: few tens of kB however long the record
LIVE_PLOT_POINTS = 1200
#: windows a sweep frame is cut into for its transmissibility: a 2 s frame gives a point per
#: 0.25 s, finer than the sweep's frequency moves in a resonance's half-power band at 1 oct/min
LIVE_SWEEP_WINDOWS_PER_FRAME = 8
#: s the page a run serves stays up after the run ends, to show its last state; the viewer
#: then exits by itself (it never outlives the run by more)
LIVE_LINGER_S = 60.0
#: s between two looks at the side channel for new lines: well under a frame on any table
LIVE_POLL_S = 0.05
