"""Defaults of commissioning a table (docs/commissioning.md) beside those in the package's
table (``COMMISSION_*`` in :mod:`shaketest.defaults`): the fits' bands and trust bounds.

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
