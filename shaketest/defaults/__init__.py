"""Every default of a test, written once: the library, the campaigns and the CLI all read these.

One name per default, with its units and why it has the value it has. A stage's dataclass field,
a function's keyword, a campaign key and a command-line option take their default from here, so
they cannot drift apart (``tests/test_defaults.py`` fails on a copy of a distinctive literal
elsewhere in the package). SI units, except where a name says g (the user's edge), % or Hz.
The paper's table itself (hydraulics, friction, payload, rates, limits) is not here: it lives
in ``plant/presets/paper.toml`` only (read through :mod:`shaketest.plant.paper`).

A package: this module holds the core of the table (what runs, the band and the pretest,
identification, conditioning, the iteration and its staged levels, judging a run and the
acceptance specification, outputs, the live view); its topic modules hold the rest and are
re-exported here, so every default reads as ``defaults.NAME`` (``from shaketest import
defaults``) wherever it is defined: :mod:`.backends` (the rig emulator and client, the files
exchange, the simulated tables' ramps and stop), :mod:`.stages` (the sine test, frames, a
record's checks, friction identification, the interlocks' detector), :mod:`.specimens`
(specimen limits, the amplitude guards of sine-type tests, hysteretic specimens),
:mod:`.commissioning`, :mod:`.qualification` (sweep, beat, synthesis, plans) and
:mod:`.bench` (the benchmarks' cases and bounds). The package imports nothing else of
shaketest (layer 0, docs/architecture.md).
"""

from __future__ import annotations

from .backends import *  # noqa: F403
from .backends import RIG_HOST
from .bench import *  # noqa: F403
from .commissioning import *  # noqa: F403
from .qualification import *  # noqa: F403
from .specimens import *  # noqa: F403
from .stages import *  # noqa: F403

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
