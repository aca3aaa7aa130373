"""An earthquake test rehearsed on the table's twin first (docs/commissioning.md §10).

The test runs in full on the twin (the commissioned ``TABLE.toml`` as a plant); the real table
then starts from what the twin learnt: the same conditioned reference, the twin's identified
(and online-updated) H⁻¹, and as its first drive the twin's last drive. The twin's response to
that drive is its prediction of the table's first pass; both are recorded in the artifact
(``source.rehearsal``), with the twin's own artifact named and digested, so a specimen sees
fewer full-level shakes.
"""

from __future__ import annotations

import dataclasses
from functools import partial

import numpy as np

from ..artifacts import file_digest, write_artifact
from ..backends.interface import PlaybackInterrupted
from ..errors import BackendError
from .earthquake import EarthquakeTest, pass_backend, run_earthquake_test
from .iterate import IterationRun, run_iterations, run_pass
from .iterate_artifact import NOISE_KEY, iterate_artifact


def rehearsal_record(twin_run: IterationRun, twin_output) -> dict:
    """What the twin predicts for the table's first pass, and where it came from."""
    last = twin_run.completed[-1]
    m = last.metrics
    return {"twin_artifact": str(twin_output), "twin_sha256": file_digest(twin_output),
            "twin_passes": len(twin_run.completed),
            "twin_inband_per_pass": [it.metrics.bands.inband_rms_error
                                     for it in twin_run.completed],
            "predicted_inband": m.bands.inband_rms_error,
            "predicted_correlation": m.correlation}


def run_rehearsed_test(test: EarthquakeTest, twin_plant: str, output, twin_output,
                       on_iteration=None, on_frame=None) -> tuple[IterationRun, IterationRun]:
    """Run ``test`` on the twin ``twin_plant``, then on ``test``'s table from the twin's drive.

    Returns (twin run, table run); ``output`` holds the table's passes with the twin's
    prediction (``source.rehearsal``), ``twin_output`` the twin's own run.
    """
    twin_test = dataclasses.replace(test, plant=twin_plant, backend="sim")
    twin_run = run_earthquake_test(twin_test, twin_output, on_frame=on_frame)
    info = test.new_backend().describe()
    run = IterationRun(twin_run.reference, twin_run.reference_displacement,
                       twin_run.impedance, test.config,
                       acceleration_noise=info.acceleration_noise)
    rehearsal = rehearsal_record(twin_run, twin_output)
    params = {**test.parameters(), "rehearsal": str(twin_output)}
    source = {"record": twin_run.reference.meta, "backend": info.provenance,
              "backend_name": info.name, NOISE_KEY: info.acceleration_noise,
              "identification": {"rehearsed_on": twin_plant}, "rehearsal": rehearsal}
    conditioning = twin_run.reference.meta.get("conditioning", {})

    def save(r: IterationRun, reason: str | None = None) -> None:
        write_artifact(output, iterate_artifact(r, twin_run.impedance, params, source,
                                                conditioning, reason))
        if on_iteration is not None and reason is None:
            on_iteration(r)

    last = twin_run.completed[-1]
    silent = run.reference_displacement.with_data(np.zeros(run.reference.npts))
    try:
        with pass_backend(test, run) as backend:
            run_pass(backend, run, on_frame, inputs=(last.drive.data.copy(), silent, 0.0))
        save(run)
        run_iterations(partial(pass_backend, test, run), run, on_iteration=save,
                       on_frame=on_frame)
    except PlaybackInterrupted as exc:
        save(run, str(exc))
        raise BackendError(f"{exc}; the passes measured are in {output} (incomplete; a "
                           f"rehearsed run is not resumable)") from exc
    return twin_run, run
