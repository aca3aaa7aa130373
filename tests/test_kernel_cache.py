"""A freshly compiled kernel and one loaded from numba's cache give the same bits."""

import os
import subprocess
import sys

SCRIPT = """
import hashlib, numpy as np
from shaketest.backends.sim import SimBackend
from shaketest.plant import kernel
out = []
for ctrl in ("pid", "backstepping", "tvc"):
    b = SimBackend("lab", ctrl, seed=1)
    b.open()
    t = np.arange(1500) / 1000
    r = b.play(0.01 * np.sin(2 * np.pi * 2 * t) * np.clip(t, 0, 1))
    out.append(hashlib.sha256(r.channels["acceleration"].tobytes()).hexdigest())
hits = sum(kernel.run_frame.stats.cache_hits.values())
print(hits, *out)
"""


def test_compiled_and_cached_kernels_agree_bit_for_bit(tmp_path):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path))
    runs = [subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True,
                           text=True, check=True).stdout.split() for _ in range(2)]
    (hits_first, *first), (hits_second, *second) = runs
    assert hits_first == "0" and int(hits_second) > 0   # compiled, then loaded
    assert first == second
