"""El Centro at 0.3 g on the yielding specimens, and what the converged drive does to a
specimen it has already damaged (README, "A yielding specimen"; docs/theory.md §8).

Run:  python examples/yielding_specimen.py [OUTPUT_DIR]      (prints JSON; about 3 min)

Iterates 5 passes on ``lab-specimen-yielding``, ``lab-specimen-3storey`` and the yielding
specimen's elastic twin (``lab-specimen-yielding-elastic.toml`` here), then plays the best
pass's drive on ``lab-specimen-yielding`` twice in one session (seed 99): once on a fresh
specimen, once more 5 s later on the specimen the first run damaged.
"""

import json
import sys
from pathlib import Path

import h5py
import numpy as np

from shaketest import EarthquakeTest, IterateConfig, iterate, make_backend
from shaketest.plant.presets import load_preset
from shaketest.signals.band_metrics import band_metrics

out = Path(sys.argv[1] if len(sys.argv) > 1 else "yielding-out")
out.mkdir(parents=True, exist_ok=True)
here = Path(__file__).parent
PLANTS = {"sdof": "lab-specimen-yielding", "3storey": "lab-specimen-3storey",
          "elastic": str(here / "lab-specimen-yielding-elastic.toml")}


def specimen(response, yield_drift: float) -> dict:
    """Ductility per storey, frequency at the start, lowest and at the end, peak force and
    dissipated energy of one pass's (or one play's) specimen channels."""
    n = sum(1 for k in response if k.startswith("specimen_drift_"))
    f = np.asarray(response["specimen_frequency"])
    return {"ductility": [float(np.max(np.abs(response[f"specimen_drift_{i + 1}"])))
                          / yield_drift for i in range(n)],
            "frequency_hz": [float(f[0]), float(f.min()), float(f[-1])],
            "peak_force_n": float(np.max(np.abs(response["specimen_force_1"]))),
            "dissipated_j": float(response["specimen_hysteretic_energy"][-1])}


def summary(path: Path, plant) -> dict:
    with h5py.File(path, "r") as f:
        passes = json.loads(f.attrs["iterations"])
        best = int(f.attrs["best_pass"])
        rows = {}
        for p in (passes[0], passes[best - 1]):
            m = p["metrics"]
            row = {"inband": m["inband_rms_error_fraction"], "correlation": m["correlation"],
                   "pga_error": m["peak_error_fraction"]}
            if plant.hysteresis is not None:
                g = f[f"iterations/{p['index']:02d}/response"]
                row.update(specimen({k: g[k][()] for k in g if k.startswith("specimen")},
                                    plant.hysteresis.yield_drift))
            rows[str(p["index"])] = row
        return {"best_pass": best, "passes": rows}


results = {}
for key, plant_name in PLANTS.items():
    path = out / f"{key}.h5"
    path.unlink(missing_ok=True)  # this script's own output of an earlier run
    iterate(EarthquakeTest(record="elcentro", pga_g=0.3, plant=plant_name,
                           config=IterateConfig(iterations=5)), path)
    results[key] = summary(path, load_preset(plant_name))

plant = load_preset(PLANTS["sdof"])
with h5py.File(out / "sdof.h5", "r") as f:
    reference = f["reference/acceleration"][()]
    drive = f[f"iterations/{int(f.attrs['best_pass']):02d}/drive"][()]
    band = json.loads(f.attrs["conditioning"])["band_hz"]
table = make_backend("sim", plant=PLANTS["sdof"], controller="backstepping", seed=99)
replay = {}
with table:
    fs, noise = table.info.fs, table.info.acceleration_noise
    for name in ("fresh", "damaged"):
        if name == "damaged":
            table.play(np.full(int(5 * fs), drive[-1]))  # 5 s at rest between the two runs
        r = table.play(drive)
        m = band_metrics(reference, r.channels["acceleration"], fs, band, noise)
        replay[name] = {"inband": m.inband_rms_error, "correlation": m.inband_correlation,
                        **specimen(r.channels, plant.hysteresis.yield_drift)}
results["replay"] = replay
print(json.dumps(results, indent=1))
