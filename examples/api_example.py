"""The earthquake test through shaketest's Python API, on the simulated `lab` table.

Run:  python examples/api_example.py [OUTPUT_DIR]      (docs/api.md walks through it)
"""

import sys
from pathlib import Path

from shaketest import (
    EarthquakeTest,
    IterateConfig,
    PretestConfig,
    condition,
    identify,
    invert,
    iterate,
    make_backend,
    pretest,
    read_record,
    report,
)
from shaketest.chain.inversion_quality import inversion_quality
from shaketest.signals.units import G

out = Path(sys.argv[1] if len(sys.argv) > 1 else "api-out")
band = (0.25, 20.0)

# 1. A record, conditioned for the table it will run on (limits, mass, friction, specimen).
table = make_backend("sim", plant="lab", controller="backstepping", seed=1)
info = table.describe()
record = read_record("elcentro")
cond = condition(record, 0.2, band=band, fs_out=info.fs, limits=info.limits,
                 moving_mass=info.moving_mass, friction_force=info.friction_force,
                 specimen=info.specimen)
print(f"{record.meta['name']}: PGA {abs(cond.acceleration.data).max() / G:.3f} g, "
      f"band {cond.band[0]:.3g}-{cond.band[1]:.3g} Hz, {cond.acceleration.duration:.1f} s")

# 2. The chain by hand: white-noise pretest, H^-1 = S_ii/S_io (Eq. 32), h^-1 = IFFT(H^-1).
with table:
    pt = pretest(table, PretestConfig(band=band, duration=30.0, seed=1))
imp = identify(pt.drive, pt.response.acceleration, band)
inverse = invert(imp)
quality = inversion_quality(inverse, imp.frequency, imp.H)
print(f"identified: worst coherence {imp.summary()['min_coherence']:.4f}; inverse "
      f"{inverse.taps} taps, in-band error {100 * quality.rms_error:.2f} % RMS")

# 3. The whole test in one call, as `shaketest iterate` runs it; the artifact is kept current.
test = EarthquakeTest(record="elcentro", pga_g=0.2, plant="lab", controller="backstepping",
                      seed=1, config=IterateConfig(iterations=2, band=band))
run = iterate(test, out / "run.h5")
final = run.completed[-1].metrics
print(f"after {len(run.completed)} passes: correlation {100 * final.correlation:.2f} %, "
      f"in-band RMS error {100 * final.bands.inband_rms_error:.2f} %, "
      f"{'PASS' if final.passed else 'FAIL'}")

# 4. The report of the run.
result = report([out / "run.h5"], out / "report", formats=("html",))
print("report:", ", ".join(str(f) for f in result.files))
