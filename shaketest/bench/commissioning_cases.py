"""One table × record × controller case of the commissioning benchmark, and its judgement.

A case is judged by the project's one judge (:func:`shaketest.signals.criteria.judge`) on its
last pass, with the issue's bounds as the acceptance specification: in-band correlation
≥ 99 %, in-band RMS error ≤ max(2 %, 1.2 × its noise floor — what the table's declared sensor
noise alone gives on this record, :meth:`shaketest.signals.noise_floor.NoiseContext.floors`),
50–500 Hz content ≤ 1.5 × the sensor noise, TRS/RRS within −10/+30 % (docs/commissioning.md
§8).
"""

from __future__ import annotations

from pathlib import Path

from ..defaults import (
    ACCEPT_CORRELATION,
    BENCH_COMMISSION_HIGH_BAND_BOUND,
    BENCH_COMMISSION_INBAND_BOUND,
    BENCH_COMMISSION_INBAND_FLOOR_FACTOR,
    BENCH_COMMISSION_PASSES,
    BENCH_COMMISSION_PGA_G,
    SPECTRUM_TOLERANCE,
)

#: the issue's bounds on backstepping after commissioning (docs/commissioning.md §8)
INBAND_BOUND = BENCH_COMMISSION_INBAND_BOUND
INBAND_FLOOR_FACTOR = BENCH_COMMISSION_INBAND_FLOOR_FACTOR
HIGH_BAND_BOUND = BENCH_COMMISSION_HIGH_BAND_BOUND
#: the criteria of the whole bound, by their names in :data:`criteria.EARTHQUAKE`
JUDGED = ("correlation", "inband_rms_error", "high_band_ratio", "trs_rrs_min", "trs_rrs_max")
#: the records every table runs, each from another earthquake, and their level (g)
RECORDS = ("elcentro", "northridge-sylmar-090", "lomaprieta-corralitos-000")
PGA_G = BENCH_COMMISSION_PGA_G
CONTROLLERS = ("pid", "tvc", "backstepping")
PASSES = BENCH_COMMISSION_PASSES


def bound_spec(inband_floor: float | None) -> dict:
    """The acceptance specification of the bound, given the run's in-band noise floor."""
    return {"correlation": ACCEPT_CORRELATION,
            "inband_rms_error": max(INBAND_BOUND, INBAND_FLOOR_FACTOR * (inband_floor or 0.0)),
            "high_band_ratio": HIGH_BAND_BOUND,
            "trs_rrs_min": 1 + SPECTRUM_TOLERANCE[0], "trs_rrs_max": 1 + SPECTRUM_TOLERANCE[1]}


def judge_run(run) -> dict:
    """The last pass of an :class:`~shaketest.chain.iterate.IterationRun` against the bound:
    each judged criterion's value, the in-band floor and bound, and ``passed``."""
    from ..signals.criteria import judge

    ctx = run.noise_context
    floor = ctx.floors().get("inband_rms_error")
    spec = bound_spec(floor)
    last = run.completed[-1]
    verdict = judge(last.metrics.as_dict(), spec, ctx, last.index)
    picked = {c.name: c for c in verdict.criteria if c.name in JUDGED}
    return {"passes": len(run.completed),
            **{name: c.value for name, c in picked.items()},
            "inband_floor": floor, "inband_bound": spec["inband_rms_error"],
            "failing": [name for name, c in picked.items() if not c.passed],
            "passed": all(c.passed for c in picked.values())}


def run_case(truth_path: str, table_path: str, record: str, controller: str,
             out_dir: Path, seed: int, rehearse: bool = False) -> dict:
    """One record × controller on the true table with the commissioned settings (rehearsed on
    the twin first when ``rehearse``); a refusal or a trip is returned as ``error``. A
    controller that ``table_path`` marks not designed is refused as ``iterate --table`` refuses
    it (``refused_not_designed``), before anything plays."""
    from ..chain.earthquake import EarthquakeTest, run_earthquake_test
    from ..chain.iterate import IterateConfig
    from ..chain.rehearse import rehearsal_record, run_rehearsed_test
    from ..errors import ShaketestError
    from ..plant.table import join_spec, not_designed

    refused = not_designed(table_path, controller)
    if refused is not None:  # what `iterate --table` refuses is counted as refused, not run
        return {"error": refused.message("--allow-undesigned"), "refused_not_designed": True}
    test = EarthquakeTest(record=record, pga_g=PGA_G, controller=controller,
                          plant=join_spec(truth_path, table_path), seed=seed,
                          config=IterateConfig(iterations=PASSES))
    out = out_dir / f"{controller}-{record}{'-rehearsed' if rehearse else ''}.h5"
    try:
        if rehearse:
            twin_out = out.with_name(f"{out.stem}.twin.h5")
            twin_run, run = run_rehearsed_test(test, table_path, out, twin_out)
            first = run.completed[0].metrics
            return {"predicted_inband": rehearsal_record(twin_run, twin_out)[
                "predicted_inband"], "first_pass_inband": float(first.bands.inband_rms_error)}
        run = run_earthquake_test(test, out)
    except ShaketestError as exc:
        return {"error": str(exc)}
    first = run.completed[0].metrics
    return {**judge_run(run), "first_pass_inband": float(first.bands.inband_rms_error)}
