"""Imported first by the campaign's fork server: one BLAS/OpenMP thread per pool worker.

The variables must be set before numpy loads its BLAS, so this module imports nothing heavy.
The workers are the parallelism: OpenBLAS's own (spinning) threads on top of them made every
run about 1.5 times slower with two workers on two cores. A value already set in the
environment is kept.
"""

from __future__ import annotations

import os

BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")

for _name in BLAS_THREAD_VARIABLES:
    os.environ.setdefault(_name, "1")
