"""El Centro at 0.3 g on the yielding specimens, staged as a lab stages it, and what five
full-level passes do to a specimen that keeps its damage (README, "A yielding specimen";
docs/theory.md §8.6 and §9).

Run:  python examples/yielding_specimen.py [OUTPUT_DIR]      (prints JSON; about 5 min)

Iterates 3 passes at 25 % and at 50 %, then plays 100 % once (``--levels 25%,50%,100%
--final``) on ``lab-specimen-yielding``, ``lab-specimen-3storey`` and the yielding specimen's
elastic twin (``lab-specimen-yielding-elastic.toml`` here); then iterates 5 passes at full level
on ``lab-specimen-yielding``, every pass meeting the specimen the passes before it damaged,
until the storey-drift interlock stops it.
"""

import json
import sys
from pathlib import Path

import h5py
import numpy as np

from shaketest import EarthquakeTest, IterateConfig, iterate
from shaketest.chain.levels import parse_levels
from shaketest.errors import BackendError
from shaketest.plant.presets import load_preset

out = Path(sys.argv[1] if len(sys.argv) > 1 else "yielding-out")
out.mkdir(parents=True, exist_ok=True)
here = Path(__file__).parent
PLANTS = {"sdof": "lab-specimen-yielding", "3storey": "lab-specimen-3storey",
          "elastic": str(here / "lab-specimen-yielding-elastic.toml")}
STAGED = parse_levels("25%,50%,100%", final=True)


def specimen(response, yield_drift: float) -> dict:
    """Ductility per storey, frequency at the start, lowest and at the end, peak force and
    dissipated energy (since the specimen was new) of one pass's specimen channels."""
    n = sum(1 for k in response if k.startswith("specimen_drift_"))
    f = np.asarray(response["specimen_frequency"])
    return {"ductility": [float(np.max(np.abs(response[f"specimen_drift_{i + 1}"])))
                          / yield_drift for i in range(n)],
            "frequency_hz": [float(f[0]), float(f.min()), float(f[-1])],
            "peak_force_n": float(np.max(np.abs(response["specimen_force_1"]))),
            "dissipated_j": float(response["specimen_hysteretic_energy"][-1])}


def summary(path: Path, plant) -> dict:
    """Per complete pass: level, in-band error, correlation, PGA error and the specimen."""
    with h5py.File(path, "r") as f:
        passes = json.loads(f.attrs["iterations"])
        rows = {}
        for p in passes:
            if not p["complete"]:
                continue
            m = p["metrics"]
            row = {"level": p.get("level", 1.0), "inband": m["inband_rms_error_fraction"],
                   "correlation": m["correlation"], "pga_error": m["peak_error_fraction"]}
            if plant.hysteresis is not None:
                g = f[f"iterations/{p['index']:02d}/response"]
                row.update(specimen({k: g[k][()] for k in g if k.startswith("specimen")},
                                    plant.hysteresis.yield_drift))
            rows[str(p["index"])] = row
        stopped = f.attrs.get("incomplete_reason")
        return {"passes": rows, "stopped": None if stopped is None else str(stopped),
                "stopped_in": None if stopped is None else len(passes)}


results = {}
for key, plant_name in PLANTS.items():
    path = out / f"{key}.h5"
    path.unlink(missing_ok=True)  # this script's own output of an earlier run
    try:
        iterate(EarthquakeTest(record="elcentro", pga_g=0.3, plant=plant_name,
                               config=IterateConfig(iterations=3), levels=STAGED), path)
    except BackendError:
        pass  # an interlock: the summary says which pass it stopped
    results[key] = summary(path, load_preset(plant_name))

path = out / "sdof-full.h5"
path.unlink(missing_ok=True)
try:
    iterate(EarthquakeTest(record="elcentro", pga_g=0.3, plant=PLANTS["sdof"],
                           config=IterateConfig(iterations=5)), path)
except BackendError:
    pass  # the storey-drift interlock: what the summary reports
results["full"] = summary(path, load_preset(PLANTS["sdof"]))
print(json.dumps(results, indent=1))
