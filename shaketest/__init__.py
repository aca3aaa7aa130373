"""shaketest: earthquake tests on electro-hydraulic shaking tables.

Units are SI inside (m, m/s², N, Pa, V, s); accelerations are shown in g only at the user's edge.
"""

__version__ = "0.1.0"
