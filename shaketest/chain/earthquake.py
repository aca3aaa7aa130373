"""The whole earthquake test as one call: condition the record, identify the table (or take a
given inverse), iterate, and keep the artifact up to date after every pass.

The identification a run starts from when it is given instead of a pretest is read here for
both chains: :func:`initial_impedance` for one axis, :func:`given_identification` for a
multi-axis run (a lab identifies its table with the specimen on once and plays several records
against it, without shaking the specimen with a pretest before each one).

This is what ``shaketest iterate`` and campaign runs call; it knows nothing of the terminal.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path

import numpy as np

from ..artifacts import file_digest, read_artifact, write_artifact
from ..backends import make_backend
from ..backends.interface import PlaybackInterrupted
from ..defaults import BACKEND, CONTROLLER, FIT_STROKE, PGA_G, PLANT, RECORD, SEED
from ..errors import ArtifactError, BackendError, InputError, ShaketestWarning
from ..memory import release_free_memory
from .iterate import IterateConfig, IterationRun, run_iterations
from .iterate_artifact import (
    NOISE_KEY,
    NOT_STARTED,
    iterate_artifact,
    resume_run,
    unidentified_artifact,
)
from .iterate_stream import PassStream
from .pretest import PretestConfig
from .record_checks import judge_conditioning
from .stopped import mark_stopped


@dataclass(frozen=True)
class EarthquakeTest:
    """What to run. ``pga_g`` None keeps the record's own peak; ``units`` and ``dt`` are the
    record file's acceleration units and sample interval where the file does not state them."""

    record: str = RECORD
    pga_g: float | None = PGA_G
    fit_stroke: bool = FIT_STROKE
    controller: str = CONTROLLER
    plant: str = PLANT
    backend: str = BACKEND
    seed: int = SEED
    config: IterateConfig = field(default_factory=IterateConfig)
    pretest: PretestConfig = field(default_factory=PretestConfig)
    inverse: str | None = None
    units: str | None = None
    dt: float | None = None
    #: play the record even if the stroke fit changes its response spectrum by more than
    #: :data:`~shaketest.defaults.CONDITIONING_SPECTRUM_TOLERANCE` (``--accept-conditioning``)
    accept_conditioning: bool = False
    #: thresholds over the plant file's ``[acceptance]`` (a campaign's, then ``--accept``)
    acceptance: dict = field(default_factory=dict)
    #: after the passes, play the best pass's drive once more with new noise to measure the
    #: noise floor (:mod:`shaketest.chain.floor_replay`)
    measure_floor: bool = False
    #: the levels of a staged run (:class:`shaketest.chain.levels.Staging`, ``--levels``;
    #: None: every pass at the record's level)
    levels: object | None = None

    def acceptance_spec(self) -> dict:
        """The specification the run is judged on: the defaults, the plant file's
        ``[acceptance]``, then :attr:`acceptance` (docs/acceptance.md)."""
        from ..plant.presets import plant_acceptance
        from ..signals.criteria import resolve_spec

        return resolve_spec((plant_acceptance(self.plant), f"{self.plant}: [acceptance]"),
                            (self.acceptance, "--accept"))

    def parameters(self) -> dict:
        params = {"record": self.record, "pga_g": self.pga_g, "band": list(self.config.band),
                  "fit_stroke": self.fit_stroke, "controller": self.controller,
                  "plant": self.plant, "backend": self.backend, "seed": self.seed,
                  "config": self.config.as_dict(), "pretest": self.pretest.as_dict(),
                  "inverse": self.inverse, "units": self.units, "dt": self.dt}
        if self.accept_conditioning:  # stored only when given: earlier runs still resume
            params["accept_conditioning"] = True
        if self.levels is not None:  # likewise: an unstaged run's parameters are as before
            params["levels"] = self.levels.as_dict()
        return params

    def new_backend(self):
        return make_backend(self.backend, plant=self.plant, controller=self.controller,
                            seed=self.seed, single_axis=True)


def initial_impedance(test: EarthquakeTest, info=None, on_frame=None):
    """The impedance the first frame uses: from ``test.inverse`` (checked against the table
    ``info`` declares: :func:`shaketest.chain.provenance.require_compatible`) or a fresh pretest."""
    from .identify import identify
    from .impedance_artifact import read_impedance, read_impedance_group
    from .pretest import run_pretest
    from .provenance import require_compatible

    if test.inverse is not None:
        inv = read_artifact(test.inverse, ("inverse", "impedance"))
        if info is not None:
            require_compatible(inv, info)
        if inv.kind == "impedance":
            return read_impedance(test.inverse)[0], {"impedance": str(test.inverse),
                                                     "file_digest": file_digest(test.inverse)}
        src = inv.attrs.get("source", {})
        if inv.has("impedance/frequency"):  # inverses carry their impedance
            return read_impedance_group(inv, "impedance"), {
                "inverse": str(test.inverse), "file_digest": file_digest(test.inverse),
                "impedance": src.get("input", "")}
        path = src.get("input")  # an inverse made before they did: its impedance file
        if path and not Path(path).is_file():  # recorded relative to where it was made
            path = str(Path(test.inverse).parent / Path(path).name)
        if not path or not Path(path).is_file() or file_digest(path) != src.get("file_digest"):
            raise ArtifactError(f"{test.inverse}: the impedance it was made from ({path}) is "
                                "missing or changed; re-make the inverse with `shaketest "
                                "invert` (it then carries its impedance)")
        return read_impedance(path)[0], {"inverse": str(test.inverse), "impedance": path,
                                         "file_digest": src.get("file_digest")}
    backend = test.new_backend()
    with backend:
        pt = run_pretest(backend, test.pretest, on_frame)
    imp = identify(pt.drive, pt.response.acceleration, test.config.band)
    return imp, {"pretest": "run in-line", "levels": pt.levels, **imp.summary()}


#: the fix a refused multi-axis identification names
IDENTIFY_HERE = "run without --inverse to identify this table"


def given_identification(path, info, band) -> tuple:
    """A multi-axis run's identification made before (``iterate --plant biaxial --inverse``):
    the :class:`~shaketest.chain.identify.MimoImpedance` stored in ``path`` and the
    ``source["identification"]`` entry that names it, checked against the table ``info``
    (a :class:`~shaketest.backends.multiaxis_backend.MultiAxisInfo`) and the run's ``band``.

    It is an earlier ``iterate-mimo`` run's H and the H⁺ it played (checked as
    :func:`shaketest.chain.iterate_artifact.stored_impedance` checks them) or a multi-channel
    ``impedance`` artifact (:func:`shaketest.chain.impedance_artifact.read_mimo_impedance`).
    Another sample rate or other DOF is refused (the matrix inverse cannot be applied);
    another table, inner loop or band is warned of (the first passes then start from a wrong
    inverse, and the iteration corrects only within the band the inverse was made for), as
    :func:`shaketest.chain.provenance.require_compatible` does for one axis.

    Raises
    ------
    InputError
        Another sample rate or other DOF than the table's.
    ArtifactError
        Not an ``iterate-mimo`` or ``impedance`` artifact, or an H⁺ that is not H's inverse.
    """
    from .impedance_artifact import read_mimo_impedance
    from .iterate_artifact import stored_impedance

    art = read_artifact(path, ("iterate-mimo", "impedance"), allow_incomplete=True)
    if art.kind == "iterate-mimo":
        mimp = stored_impedance(path, art)
        made_on = (art.attrs.get("source") or {}).get("backend_name", "")
    else:
        mimp, art = read_mimo_impedance(path)
        made_on = (art.attrs.get("table") or {}).get("name", "")
    _require_same_axes(path, mimp, info)
    _warn_if_other(path, made_on, mimp.band, info, band)
    return mimp, {"inverse": str(path), "kind": art.kind, "file_digest": file_digest(path),
                  "identified_on": made_on,
                  "identification": (art.attrs.get("source") or {}).get("identification")}


def _require_same_axes(path, mimp, info) -> None:
    if not np.isclose(mimp.fs, info.fs):
        raise InputError(f"{path}: identified at {mimp.fs:g} Hz but {info.name} runs at "
                         f"{info.fs:g} Hz; {IDENTIFY_HERE}")
    dofs = tuple(info.dofs)
    if tuple(mimp.frf.outputs) != dofs or tuple(mimp.frf.inputs) != dofs:
        raise InputError(f"{path}: identified for DOF {', '.join(mimp.frf.inputs)} but "
                         f"{info.name} has {', '.join(dofs)}; {IDENTIFY_HERE}")


def _warn_if_other(path, made_on: str, inverse_band, info, band) -> None:
    other = []
    if made_on and made_on != info.name:
        other.append(f"identified on {made_on!r}, not {info.name!r}")
    if not np.allclose(inverse_band, band):
        other.append(f"its inverse covers {inverse_band[0]:g}-{inverse_band[1]:g} Hz, this run "
                     f"{band[0]:g}-{band[1]:g} Hz")
    if other:
        warnings.warn(ShaketestWarning(
            f"{path}: {'; '.join(other)}; the first passes start from a wrong inverse "
            f"({IDENTIFY_HERE})"), stacklevel=3)


def pass_backend(test: EarthquakeTest, run: IterationRun):
    """A fresh session for the next pass; a simulator's noise is seeded ``seed + pass``.

    A real table's sensor noise is new in every pass. A simulator reseeded with the same seed
    at every session would repeat one noise realisation, which the drive update then learns to
    cancel: in-band errors below the sensor's noise floor that no table can reach
    (docs/acceptance.md). The pass number keeps a resumed run identical to an uninterrupted one.
    """
    backend = test.new_backend()
    if hasattr(backend, "seed"):
        backend.seed = test.seed + 1 + len(run.completed)
    return backend


def planned_passes(config: IterateConfig, staging) -> int:
    """The most passes a run plays: ``iterations``, at each level of a staged run."""
    if staging is None:
        return config.iterations
    return sum(staging.passes_at(i, config.iterations) for i in range(len(staging.fractions)))


def _require_room(output, run, info, samples=None, passes=None) -> None:
    """Refuse a run whose artifact the output's disk cannot hold, before the table moves: every
    pass stores its drive and every channel, and while a pass is measured the snapshot before
    it stays on disk beside the one being grown (docs/artifacts.md, "Outputs")."""
    from ..artifacts.outputs import require_room, series_bytes

    if run is not None:
        samples = run.reference.npts
        passes = planned_passes(run.config, run.staging)
    per_pass = series_bytes(samples, len(info.channels) + 1, grown=True)
    final = series_bytes(samples, 2) + passes * per_pass
    require_room(output, 2 * final - per_pass)


def _require_same_law(path, source: dict, info) -> None:
    """Refuse to continue a run with a control law whose file changed since (the same
    ``NAME``, other bytes: control/law_file.py records their SHA-256); shipped laws have none."""
    stored = ((source or {}).get("backend") or {}).get("controller_sha256")
    asked = info.provenance.get("controller_sha256")
    if stored != asked:
        raise InputError(f"{path}: resume file was played by a controller file of SHA-256 "
                         f"{stored or 'none (a shipped controller)'} but this command's is "
                         f"{asked or 'none (a shipped controller)'}; resume with the same "
                         f"law file or start a new --output")


def run_earthquake_test(test: EarthquakeTest, output, resume: bool = False,
                        on_iteration=None, on_frame=None) -> IterationRun:
    """Run (or resume) the test and keep ``output`` written after every pass.

    Raises
    ------
    BackendError
        If playback was interrupted; the artifact then holds every frame measured and is
        marked incomplete with the reason (and the interlock trip, if one stopped it). The
        artifact is first written as soon as the pretest is identified, so a run killed
        during pass 1 resumes without repeating the pretest.
    """
    from .iterate import IterationRun

    params = test.parameters()
    spec = test.acceptance_spec()  # a bad [acceptance] is refused before anything is played
    info = test.new_backend().describe()
    initial = source = conditioning = None

    stream = None

    def save(r: IterationRun, reason: str | None = None, stop=None) -> None:
        if stream is not None and stream.active:  # the pass is in the file: close it
            stream.end(r, reason, stop)
        else:
            art = iterate_artifact(r, initial, params, source, conditioning, reason)
            if stop is not None:
                mark_stopped(art, stop)
            write_artifact(output, art)
        if on_iteration is not None and reason is None:
            on_iteration(r)

    if resume:
        run, initial, source = resume_run(output, params)
        _require_same_law(output, source, info)
        run.acceptance = spec
        conditioning = run.reference.meta["conditioning"]
        _require_room(output, run, info)
    else:
        from .conditioning import condition_record

        cond = condition_record(test.record, test.pga_g, test.config.band, info.fs,
                                info.limits, info.moving_mass, info.friction_force,
                                test.fit_stroke, units=test.units, specimen=info.specimen,
                                dt=test.dt)
        test.config.check(cond.acceleration)
        changed = judge_conditioning(cond, test.accept_conditioning, test.record)
        if changed is not None:  # printed, and stored below (conditioning["judgement"])
            warnings.warn(ShaketestWarning(changed), stacklevel=2)
        conditioning = cond.as_dict(accepted=test.accept_conditioning)
        reference = cond.acceleration.with_data(
            cond.acceleration.data, name="reference",
            meta={**cond.acceleration.meta, "conditioning": conditioning})
        source = {"record": cond.acceleration.meta, "backend": info.provenance,
                  "backend_name": info.name, NOISE_KEY: info.acceleration_noise}
        displacement = cond.displacement
        del cond  # its velocity is not needed: one long record's copy less
        release_free_memory()  # the conditioning's temporaries, under the passes
        _require_room(output, None, info, reference.npts,
                      planned_passes(test.config, test.levels))
        try:
            initial, ident = initial_impedance(test, info, on_frame)
        except PlaybackInterrupted as exc:  # the pretest stopped: nothing to resume from
            art = unidentified_artifact(reference, displacement, params, source,
                                        conditioning)
            mark_stopped(art, exc)
            write_artifact(output, art)
            raise BackendError(f"pretest: {exc}; the run in {output} (incomplete) has no "
                               "identification to resume from, start it again") from exc
        run = IterationRun(reference, displacement, initial, test.config,
                           acceleration_noise=info.acceleration_noise, acceptance=spec,
                           staging=test.levels)
        source["identification"] = ident
        save(run, NOT_STARTED)  # a kill during pass 1 keeps the pretest's identification

    stream = PassStream(output, params, source, conditioning, initial)
    try:
        try:
            run_iterations(partial(pass_backend, test, run), run, on_iteration=save,
                           on_frame=on_frame, sink=stream)
        except PlaybackInterrupted as exc:
            save(run, str(exc), exc)
            raise BackendError(f"{exc}; every measured frame is in {output} (incomplete), "
                               f"continue with --resume") from exc
    except ArtifactError as failed:  # the disk filled during the run (docs/artifacts.md)
        if Path(output).is_file():
            raise ArtifactError(f"{failed}; {output} keeps the passes before, continue with "
                                "--resume once there is room") from failed
        raise
    finally:
        stream.discard()  # anything else (kill): the artifact keeps its last snapshot
    if test.measure_floor and run.completed:
        from .floor_replay import replay_best

        run.measured_floor = replay_best(test, run)
        write_artifact(output, iterate_artifact(run, initial, params, source, conditioning,
                                                previous=output))
    return run
