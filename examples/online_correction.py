"""The first full-level run on a yielding specimen, with and without the online correction
(README, "Online correction"; docs/theory.md §6.2).

Run:  python examples/online_correction.py [CASE ...]        (prints one JSON line per run)

For each case (plant, record, controller) the record is conditioned at 0.3 g, the table is
identified by the pretest, 3 passes are iterated at 50 % of the level (each on a fresh
session), and the third pass's drive, scaled by 2, is played once at full level on a fresh
specimen: with ``--online-correction off`` and ``on`` (same seed, so the same sensor
noise). Printed per run: in-band RMS error, broadband correlation, the fraction of the 60
response-spectrum points within −10/+30 % of the reference's, the peak storey drift and the
specimen's lowest running frequency, and how many frames stepped the correction.

Cases named ``tuned`` were looked at while the correction's defaults were chosen; the others
were not.
"""

import json
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

from shaketest.chain.conditioning import condition_record
from shaketest.chain.earthquake import EarthquakeTest, initial_impedance, pass_backend
from shaketest.chain.iterate import IterateConfig, IterationRun, run_pass
from shaketest.signals.metrics import response_spectrum

HERE = Path(__file__).parent
HEAVY, LIGHT = (str(HERE / f"lab-specimen-yielding-{v}.toml") for v in ("heavy", "light"))
CASES = {
    "sdof-elcentro": ("tuned", "lab-specimen-yielding", "elcentro", "backstepping"),
    "heavy-elcentro": ("tuned", HEAVY, "elcentro", "backstepping"),
    "sdof-elcentro-pid": ("tuned", "lab-specimen-yielding", "elcentro", "pid"),
    "sdof-northridge": ("tuned", "lab-specimen-yielding", "northridge-sylmar-090",
                        "backstepping"),
    "3storey-lomaprieta": ("tuned", "lab-specimen-3storey", "lomaprieta-corralitos-000",
                           "backstepping"),
    "3storey-elcentro": ("held out", "lab-specimen-3storey", "elcentro", "backstepping"),
    "3storey-northridge": ("held out", "lab-specimen-3storey", "northridge-sylmar-360",
                           "backstepping"),
    "light-sanfernando": ("held out", LIGHT, "sanfernando-pacoima-164", "backstepping"),
    "light-lomaprieta": ("held out", LIGHT, "lomaprieta-corralitos-090", "backstepping"),
    "heavy-elcentro270": ("held out", HEAVY, "elcentro-270", "backstepping"),
    "sdof-sanfernando": ("held out", "lab-specimen-yielding", "sanfernando-pacoima-254",
                         "backstepping"),
}
PGA_G, LEVEL, PASSES = 0.3, 0.5, 3


def staged_drive(test, info, reference, displacement, impedance):
    """The drive of the third pass at ``LEVEL``, scaled to full level (m)."""
    run = IterationRun(reference.with_data(LEVEL * reference.data),
                       displacement.with_data(LEVEL * displacement.data), impedance,
                       replace(test.config, iterations=PASSES, online_correction="off"),
                       acceleration_noise=info.acceleration_noise)
    for _ in range(PASSES):
        with pass_backend(test, run) as backend:
            run_pass(backend, run)
    return run.completed[-1].drive.data / LEVEL


def full_level(test, info, reference, displacement, impedance, drive, correction: str) -> dict:
    run = IterationRun(reference, displacement, impedance,
                       replace(test.config, online_correction=correction),
                       acceleration_noise=info.acceleration_noise)
    backend = test.new_backend()
    backend.seed = test.seed + 50
    with backend:
        it = run_pass(backend, run, inputs=(drive, displacement.with_data(
            np.zeros(displacement.npts)), 0.0))
    ch = it.response.channels
    ratio = response_spectrum(it.response.acceleration).psa / response_spectrum(reference).psa
    return {"inband": it.metrics.bands.inband_rms_error,
            "correlation": it.metrics.as_dict()["correlation"],
            "trs_within": float(np.mean((ratio >= 0.9) & (ratio <= 1.3))),
            "peak_drift_m": float(max(np.max(np.abs(v)) for k, v in ch.items()
                                      if k.startswith("specimen_drift_"))),
            "lowest_frequency_hz": float(np.min(ch["specimen_frequency"])),
            "frames_stepped": (None if it.correction is None else
                               sum(r.refused is None for r in it.correction.log))}


def run_case(name: str) -> None:
    kind, plant, record, controller = CASES[name]
    test = EarthquakeTest(record=record, pga_g=PGA_G, plant=plant, controller=controller,
                          config=IterateConfig())
    info = test.new_backend().describe()
    cond = condition_record(record, PGA_G, test.config.band, info.fs, info.limits,
                            info.moving_mass, info.friction_force, test.fit_stroke,
                            specimen=info.specimen)
    reference = cond.acceleration.with_data(cond.acceleration.data, name="reference",
                                            meta={**cond.acceleration.meta,
                                                  "conditioning": cond.as_dict()})
    impedance, _ = initial_impedance(test, info)
    drive = staged_drive(test, info, reference, cond.displacement, impedance)
    for correction in ("off", "on"):
        row = full_level(test, info, reference, cond.displacement, impedance, drive, correction)
        print(json.dumps({"case": name, "kind": kind, "correction": correction, **row}),
              flush=True)


for case in sys.argv[1:] or CASES:
    run_case(case)
