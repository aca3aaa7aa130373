"""Defaults of the specimens a table carries: the limits a specimen gets when its plant file
declares none, the amplitude guards of sine-type tests (docs/safety.md), and a hysteretic
specimen's keys (docs/theory.md §8).

Re-exported by :mod:`shaketest.defaults` (read them as ``defaults.NAME``). Imports nothing.
"""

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
