"""`shaketest bench --only yielding-floor`: how much of the first full-level run's in-band error
on a yielding specimen (bench/yielding.py) sensor noise sets, and how much any correction of
the drive could remove (issue 25; docs/theory.md §6.2, "What the correction can reach").

A case is staged as :mod:`.yielding` stages it (the pretest, 2 passes at 25 % and at 50 %,
sensor noise as ``lab`` declares it). The staged drive predicted for full level, d, is then
played several times on the specimen as the 50 % passes left it, each play on its own copy:

* ``noisy``: with the sensor noise of the benchmark's own full-level pass (seed s);
* ``other_seed``: the same drive with another noise realisation (seed s + :data:`OTHER_SEED`);
* ``quiet``: the same drive with every sensor's noise set to 0 (the plant file's
  ``[sensors]``): the error the drive itself sets;
* ``oracle_quiet`` / ``oracle_noisy``: the drive corrected once by the offline update
  (docs/theory.md §6, ``d + β H⁻¹ (r − y)``) from the *quiet* play's error, i.e. with everything the
  run could ever tell about the drive's repeatable error and none of its noise, played
  without and with noise (seed s). No online correction can know more than this (it sees only
  frames already played, through noise), so ``oracle_noisy`` bounds what one can reach;
* ``online``: d with the online correction on (seed s), as the benchmark plays it;
* ``staged_quiet``: the whole staging repeated with every sensor noiseless, then its own
  predicted drive at full level: offline staged iteration's error when no noise is anywhere.

From the first three the in-band error e = B(y − r)/rms(B r) (B the reference's band) splits
into the run's noise part, rms(B(y_noisy − y_quiet)), and the drive's repeatable part,
rms(B(y_quiet − r)); with two noise seeds, ½ rms(B(y_noisy − y_other))² estimates the noise
power without the quiet play and ⟨e_noisy, e_other⟩ the repeatable power. The declared noise's
own floor (the accelerometer's noise in band, :mod:`shaketest.signals.noise_floor`) is printed
beside them: the sensor noise also moves the table, through the feedback sensors.

Tuning and reporting: nothing here is tuned; the cases are :data:`.yielding.TUNE` and the
benchmark's report cases (``--cases N``: the first N).
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np

from ..defaults import BENCH_YIELDING_FLOOR_SEED_OFFSET as OTHER_SEED
from ..defaults import CONTROLLER

#: report cases the section plays unless ``--cases`` says otherwise (about 5 min each here)
CASES = 4
#: the plays of one case (module doc), in the order they are printed
PLAYS = ("noisy", "other_seed", "quiet", "oracle_quiet", "oracle_noisy", "online",
         "staged_quiet")

QUIET_SENSORS = """
[sensors]
displacement_noise = 0.0
velocity_noise = 0.0
pressure_noise = 0.0
acceleration_noise = 0.0
"""


def quiet_plant(path: str, folder: Path) -> str:
    """A plant file that is ``path``'s plant with every sensor noiseless; its path."""
    out = folder / f"{Path(str(path)).stem}-quiet.toml"
    base = str(Path(path).resolve()) if Path(path).suffix == ".toml" else path
    out.write_text(f'base = "{base}"\ndescription = "{Path(str(path)).stem}, no sensor noise"\n'
                   + QUIET_SENSORS)
    return str(out)


def _play(test, staged, plant: str | None, seed_offset: int, inputs, online: bool):
    """One full-level pass on a copy of ``staged`` (the specimen as it left it) with the given
    pass inputs (None: the staged prediction), ``plant`` (None: the test's) and noise seed
    offset; the pass (:class:`~shaketest.chain.iterate.Iteration`)."""
    from ..backends import make_backend
    from ..chain.iterate import run_pass
    from .yielding import branch, online_config

    run = branch(staged, True, online_config(staged.config, online))
    backend = make_backend(test.backend, plant=plant or test.plant, controller=test.controller,
                           seed=test.seed, single_axis=True)
    backend.seed = test.seed + 1 + len(run.completed) + seed_offset  # as pass_backend
    backend.carry_specimen(staged.specimen_state)
    with backend:
        return run_pass(backend, run, inputs=inputs), run


def inband_error(y: np.ndarray, r: np.ndarray, fs: float, band) -> tuple:
    """B(y − r) (m/s²; B the band, Hz) and rms(B r): the in-band error of the metrics."""
    from ..signals.band_metrics import band_limited

    e = band_limited(y - r, fs, *band)
    rb = band_limited(r, fs, *band)
    return e, float(np.sqrt(np.mean(rb * rb)))


def _error(run, it) -> tuple:
    """The pass's in-band error at full level (:func:`inband_error`)."""
    from ..chain.levels import level_reference

    ref = level_reference(run, 1.0)[0]
    return inband_error(it.response.acceleration.data, ref.data, ref.fs, run.signal_band)


def _oracle_inputs(run, it) -> tuple:
    """The offline update's inputs from pass ``it`` (the drive corrected by its error)."""
    from ..chain.levels import level_reference
    from ..chain.update import double_integral

    ref = level_reference(run, 1.0)[0]
    err = ref.with_data(ref.data - it.response.channels["acceleration"])
    return (it.drive.data, double_integral(err, run.config.band, run.acceleration_noise),
            run.config.beta)


def best_factor_fit(y: np.ndarray, r: np.ndarray, fs: float, band) -> np.ndarray:
    """``y`` filtered by the best complex factor per frequency over the whole record,
    M = S_yr / S_yy (the least-squares fit of M·y to r, 1 s Welch segments, 1 outside
    ``band``; docs/theory.md §6.2): what an online correction of the drive's spectrum could
    reach at most on a table linear over the run, knowing the whole run (m/s²)."""
    from ..chain.online_correction import CorrectionSettings, DriveCorrector
    from ..defaults import CORRECTION_NPERSEG
    from ..signals.scipy_signal import load as load_scipy_signal

    load_scipy_signal()  # without scipy.stats (signals/scipy_signal.py)
    from scipy.signal import csd, welch

    kw = dict(fs=fs, nperseg=CORRECTION_NPERSEG, noverlap=CORRECTION_NPERSEG // 2,
              detrend=False)
    f, s_yy = welch(y, **kw)
    _, s_yr = csd(y, r, **kw)
    fit = DriveCorrector(fs, band, CORRECTION_NPERSEG, CorrectionSettings())
    with np.errstate(divide="ignore", invalid="ignore"):
        fit.factor = np.where((f >= band[0]) & (f <= band[1]) & (s_yy > 0), s_yr / s_yy, 1.0)
    return fit.filtered(y)


def _staged(test, output: Path):
    from ..chain.earthquake import run_earthquake_test

    return run_earthquake_test(test, output)


def run_case(case, folder: Path, controller: str, plant_path: str | None = None,
             staged_quiet: bool = True) -> dict:
    """The plays of one case (module doc) and the decomposition of their errors."""
    from ..chain.earthquake import EarthquakeTest
    from ..chain.iterate import IterateConfig
    from ..chain.levels import Staging, level_reference
    from ..errors import ShaketestError
    from ..signals.noise_floor import NoiseContext
    from . import yielding as Y

    t0 = time.perf_counter()
    path = plant_path or Y.design(case, folder)
    quiet = quiet_plant(path, folder)
    test = EarthquakeTest(record=case.record, pga_g=Y.BENCH_YIELDING_PGA_G, plant=path,
                          controller=controller, accept_conditioning=True,
                          config=Y.online_config(IterateConfig(iterations=Y.PASSES), False),
                          levels=Staging(Y.LEVELS))
    row = {"case": case.name, "controller": controller}
    try:
        staged = _staged(test, folder / f"{Path(path).stem}-{controller}.h5")
        plays = {}
        it, run = _play(test, staged, None, 0, None, False)
        plays["noisy"] = (it, run)
        plays["other_seed"] = _play(test, staged, None, OTHER_SEED, None, False)
        plays["quiet"] = _play(test, staged, quiet, 0, None, False)
        oracle = _oracle_inputs(*reversed(plays["quiet"]))
        plays["oracle_quiet"] = _play(test, staged, quiet, 0, oracle, False)
        plays["oracle_noisy"] = _play(test, staged, None, 0, oracle, False)
        plays["online"] = _play(test, staged, None, 0, None, True)
        if staged_quiet:
            qtest = dataclasses.replace(test, plant=quiet)
            qstaged = _staged(qtest, folder / f"{Path(path).stem}-{controller}-quiet.h5")
            plays["staged_quiet"] = _play(qtest, qstaged, None, 0, None, False)
    except ShaketestError as exc:
        row.update(error=str(exc), wall_s=time.perf_counter() - t0)
        return row
    errors = {}
    for name, (it, run) in plays.items():
        e, r_rms = _error(run, it)
        errors[name] = e
        row[name] = float(np.sqrt(np.mean(e * e))) / r_rms
    quiet_it, quiet_run = plays["quiet"]
    ref = level_reference(staged, 1.0)[0]
    e, _ = inband_error(best_factor_fit(quiet_it.response.acceleration.data, ref.data, ref.fs,
                                        staged.signal_band), ref.data, ref.fs,
                        staged.signal_band)
    row["best_factor_quiet"] = float(np.sqrt(np.mean(e * e))) / r_rms
    ctx = NoiseContext.of(ref.data, ref.fs, staged.signal_band, staged.acceleration_noise)
    row["sensor_floor"] = ctx.floors().get("inband_rms_error", 0.0)
    n, o, q = errors["noisy"], errors["other_seed"], errors["quiet"]
    row["noise_part"] = float(np.sqrt(np.mean((n - q) ** 2))) / r_rms
    row["noise_part_two_seeds"] = float(np.sqrt(0.5 * np.mean((n - o) ** 2))) / r_rms
    row["repeatable_two_seeds"] = float(np.sqrt(max(np.mean(n * o), 0.0))) / r_rms
    row["best_factor_noisy"] = float(np.hypot(row["best_factor_quiet"], row["noise_part"]))
    if "staged_quiet" in errors:  # the table's response to the noise the staging wrote
        sq = errors["staged_quiet"]
        row["drive_noise_part"] = float(np.sqrt(np.mean((q - sq) ** 2))) / r_rms
        # what no correction from frames already played can remove: this run's noise and the
        # drive's noise (neither is predictable from earlier frames); the best ratio left
        row["online_ratio_bound"] = row["noisy"] / float(np.hypot(row["noise_part"],
                                                                  row["drive_noise_part"]))
    row["wall_s"] = time.perf_counter() - t0
    return row


def run(which: str = "report", cases: int | None = None, controller: str = CONTROLLER,
        staged_quiet: bool = True, on_case=None) -> dict:
    """The rows of the ``which`` set (``"tune"``: :data:`.yielding.TUNE`; ``"report"``: the
    first ``cases`` report cases) under ``controller``."""
    import tempfile

    from . import yielding as Y

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        if which == "tune":
            from ..plant.presets import load_preset

            todo = []
            for record, preset in Y.TUNE:
                pl = load_preset(preset)
                todo.append((Y.Case(f"{record} {preset}", record, pl.hysteresis.storeys,
                                    pl.payload.specimen_mass / pl.payload.table_mass,
                                    pl.payload.specimen_frequency, float("nan")), preset))
        else:
            todo = [(c, None) for c in Y.report_cases()[:cases]]
        for case, preset in todo:
            if on_case is not None:
                on_case(case.name)
            rows.append(run_case(case, folder, controller, preset, staged_quiet))
    return {"set": which, "controller": controller, "rows": rows}


def markdown(result: dict) -> str:
    """One row per case: every play's in-band error and the decomposition (module doc)."""
    head = ("| case | sensor floor | noisy | other seed | noise part (quiet / 2 seeds) | "
            "quiet | staged quiet | drive noise part | oracle quiet / noisy | "
            "best factor + noise | online | most offline / online from played frames |")
    out = [head, "|---|---|---|---|---|---|---|---|---|---|---|---|"]

    def pct(r, k):
        return f"{100 * r[k]:.2f} %" if k in r else "—"

    for r in result["rows"]:
        if "error" in r:
            out.append(f"| {r['case']} | stopped: {r['error']} | | | | | | | | | | |")
            continue
        out.append(f"| {r['case']} | {pct(r, 'sensor_floor')} | {pct(r, 'noisy')} | "
                   f"{pct(r, 'other_seed')} | {pct(r, 'noise_part')} / "
                   f"{pct(r, 'noise_part_two_seeds')} | {pct(r, 'quiet')} | "
                   f"{pct(r, 'staged_quiet')} | {pct(r, 'drive_noise_part')} | "
                   f"{pct(r, 'oracle_quiet')} / {pct(r, 'oracle_noisy')} | "
                   f"{pct(r, 'best_factor_noisy')} | {pct(r, 'online')} | "
                   + (f"{r['online_ratio_bound']:.2f} |" if "online_ratio_bound" in r else "— |"))
    return "\n".join(out)


if __name__ == "__main__":  # python -m shaketest.bench.yielding_floor tune|report N controller
    import json
    import sys

    which = sys.argv[1] if len(sys.argv) > 1 else "tune"
    n = int(sys.argv[2]) if len(sys.argv) > 2 else None
    ctrl = sys.argv[3] if len(sys.argv) > 3 else CONTROLLER
    res = run(which, n, ctrl, on_case=lambda name: print(f"case: {name}", flush=True))
    print(json.dumps(res, indent=1))
    print(markdown(res))
