"""Defaults of commissioning a table (docs/commissioning.md): the probe, the measuring drives,
the margins a design must meet, the fits' bands and trust bounds, the twin check and its
benchmark.

Re-exported by :mod:`shaketest.defaults` (read them as ``defaults.NAME``). Imports nothing.
"""

#: cosine ramps at either end of a measuring drive, s; left out of the spectra
COMMISSION_RAMP_S = 2.0
#: the broadband measuring drive's acceleration rises as f^tilt: 0.5 (√f), so the table's
#: response, falling above its oil column, keeps its coherence up to the top of the band
COMMISSION_DRIVE_TILT = 0.5
#: the uncertainty corners the designs must also hold on: ± this many standard errors of the
#: valve bandwidth and the oil compliance ...
COMMISSION_CORNER_SIGMAS = 2.0
#: ... and at least this share of each either way
COMMISSION_CORNER_FLOOR = 0.05
#: a specimen fit is believed only with a damping ratio up to this (the search's edge) ...
COMMISSION_SPECIMEN_DAMPING_MAX = 0.3
#: ... and a mass up to this many times the table's (else the rigid fit gives the moving mass)
COMMISSION_SPECIMEN_MASS_MAX = 10.0
#: a rigid table's mass is fitted from here up, Hz, where inertia outweighs friction
COMMISSION_RIGID_BAND_HZ = 20.0
#: lowest frequency of the continuity equation's fit, Hz: below it the valve's leakage and the
#: friction's share of the load pressure blur the flow balance
COMMISSION_HYDRAULICS_LOW_HZ = 2.0
#: a frequency enters a commissioning fit only where the coherence reaches this
COMMISSION_FIT_COHERENCE_MIN = 0.8
#: share of the tracking-error interlock the friction identification's following error may reach
COMMISSION_FRICTION_TRACKING_SHARE = 0.7
#: top of the verification drive, Hz: the test band a table is tuned for, with room above it
COMMISSION_VERIFY_TOP_HZ = 50.0
#: coherence the verification's measured response needs at a frequency to be compared
COMMISSION_VERIFY_COHERENCE = 0.9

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
#: continuity refits weighted by the residual's random error at the fit before
#: (docs/commissioning.md §3.2): two settle the weight (a third moved no tuning table's valve
#: by 0.01 %)
COMMISSION_CONTINUITY_REWEIGHTS = 2
#: unseen tables of `shaketest bench --only commissioning` (held-out seeds): each is
#: commissioned, runs 3 records × 3 controllers and El Centro once rehearsed, 4–6 min here
BENCH_COMMISSION_TABLES = 3
#: first held-out seed of the commissioning benchmark (`--first-seed`): seeds 0–3 and 3000–3299
#: are tuning, 1000–1002 were run with an earlier version of the method, 2000–2019 and 2020–2039
#: were the first and second held-out sets and have all been looked at since; 2040 up are held
#: out (docs/commissioning.md §8)
BENCH_COMMISSION_HELD_OUT_SEED = 2040
#: held-out family tables with a specimen in `shaketest bench --only amplitude` (besides the
#: issue's two specimens); each runs a sweep, a beat and a sine, about 30 s here
BENCH_AMPLITUDE_TABLES = 6
#: tables `shaketest bench --only commissioning` runs at once: one, so a table's timings are
#: its own on a shared machine (--workers N for a quicker, noisier pass)
BENCH_COMMISSION_WORKERS = 1
#: how often the masses and the friction are refitted in turn from the same runs (§3.3)
COMMISSION_REFIT_PASSES = 6
