"""The whole earthquake test as one call, on a table of any number of axes: condition the
record (its components, on more axes), identify the table (or take a given identification),
iterate, and keep the artifact up to date after every pass.

One test specification, :class:`EarthquakeTest`, built from :mod:`shaketest.defaults`, says
what to run on every table; :func:`run_earthquake_test` runs it. A one-axis plant is iterated
frame by frame here (the ``iterate`` artifact), a multi-axis one in matrix form by
:mod:`.dof_run` (the ``iterate-mimo`` artifact, docs/multiaxis-chain.md). The identification a
run is given instead of a pretest is read by :mod:`.given_identification`.

This is what ``shaketest iterate``, campaigns and ``qualify`` call; it knows nothing of the
terminal.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from functools import cached_property, partial
from pathlib import Path

from ..artifacts import write_artifact
from ..backends import make_backend
from ..backends.interface import PlaybackInterrupted
from ..defaults import BACKEND, CONTROLLER, FIT_STROKE, PGA_G, PLANT, RECORD, SEED
from ..errors import ArtifactError, BackendError, InputError, ShaketestWarning
from ..memory import release_free_memory
from .given_identification import initial_impedance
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

#: options of a one-axis run only, with the value that leaves them off
ONE_AXIS_ONLY = {"units": None, "dt": None, "accept_conditioning": False, "acceptance": {},
                 "measure_floor": False, "levels": None}
#: options of a multi-axis run only, likewise
MULTI_AXIS_ONLY = {"components": None, "axes": None, "plant_overrides": {}, "baseline": None}


@dataclass(frozen=True)
class EarthquakeTest:
    """What to run, on a table of any number of axes (:attr:`multiaxis`: the plant's kind).

    ``pga_g`` None keeps the record's own peak; ``units`` and ``dt`` are the record file's
    acceleration units and sample interval where the file does not state them. On a
    multi-axis plant ``components`` and ``axes`` choose the record's components and the driven
    axes (:func:`shaketest.chain.components.select_components`), ``plant_overrides`` are dotted
    preset keys (e.g. ``{"specimen.enabled": True}``) and ``baseline`` plays the diagonal-only
    pass first (None: only when some axis is undriven). An option of the other kind of table
    is refused (:meth:`require_fits_table`).
    """

    record: str = RECORD
    pga_g: float | None = PGA_G
    fit_stroke: bool = FIT_STROKE
    controller: str = CONTROLLER
    plant: str = PLANT
    #: the table, as :func:`~shaketest.backends.make_backend` takes it (``sim``: the preset
    #: simulated; ``rig://HOST:PORT``: the table a rig serves)
    backend: str = BACKEND
    seed: int = SEED
    config: IterateConfig = field(default_factory=IterateConfig)
    pretest: PretestConfig = field(default_factory=PretestConfig)
    #: an earlier identification, instead of a pretest (:mod:`.given_identification`)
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
    components: str | None = None
    axes: str | None = None
    plant_overrides: dict = field(default_factory=dict)
    baseline: bool | None = None

    @cached_property
    def multiaxis(self) -> bool:
        """Whether the plant is a multi-axis table
        (:func:`~shaketest.plant.multiaxis_preset.is_multiaxis`)."""
        from ..plant.multiaxis_preset import is_multiaxis

        return is_multiaxis(self.plant)

    def require_fits_table(self) -> None:
        """Refuse an option the plant's kind of table does not have (it would be ignored).

        Raises
        ------
        InputError
            Naming the option, the plant and the fix.
        """
        other = ONE_AXIS_ONLY if self.multiaxis else MULTI_AXIS_ONLY
        kind = "multi-axis" if self.multiaxis else "single-axis"
        for name, off in other.items():
            if getattr(self, name) != off:
                raise InputError(f"{name} = {getattr(self, name)!r} is not available on the "
                                 f"{kind} plant {self.plant!r}; leave it at {off!r}")
        if self.multiaxis and self.config.online_update:
            raise InputError(f"config.online_update is not available on the multi-axis plant "
                             f"{self.plant!r}; set IterateConfig(online_update=False)")

    def acceptance_spec(self) -> dict:
        """The specification the run is judged on: the defaults, the plant file's
        ``[acceptance]``, then :attr:`acceptance` (docs/acceptance.md)."""
        from ..plant.presets import plant_acceptance
        from ..signals.criteria import resolve_spec

        return resolve_spec((plant_acceptance(self.plant), f"{self.plant}: [acceptance]"),
                            (self.acceptance, "--accept"))

    def parameters(self) -> dict:
        """The test as its artifact stores it (and a resume compares): each kind of table
        stores the keys it always has, so that earlier runs still resume."""
        if self.multiaxis:
            return self._multiaxis_parameters()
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

    def _multiaxis_parameters(self) -> dict:
        params = {"record": self.record, "pga_g": self.pga_g, "plant": self.plant,
                  "controller": self.controller, "seed": self.seed,
                  "components": self.components, "axes": self.axes,
                  "fit_stroke": self.fit_stroke,
                  "plant_overrides": dict(self.plant_overrides),
                  "config": self.config.as_dict(), "pretest": self.pretest.as_dict(),
                  "baseline": self.baseline, "inverse": self.inverse}
        if self.backend != BACKEND:  # stored only when another: earlier runs still resume
            params["backend"] = self.backend
        return params

    def params(self):
        """A multi-axis plant's parameters, with :attr:`plant_overrides`
        (:func:`~shaketest.plant.multiaxis_preset.load_multiaxis`)."""
        from ..plant.multiaxis_preset import load_multiaxis

        return load_multiaxis(self.plant, self.plant_overrides or None)

    def new_backend(self, offset: int = 0):
        """A session on the table; a simulator's noise seeded ``seed + offset`` (a rig's noise
        is its own). A multi-axis table's session reads in DOF
        (:func:`~shaketest.backends.dof_session.dof_session`)."""
        if not self.multiaxis:
            return make_backend(self.backend, plant=self.plant, controller=self.controller,
                                seed=self.seed + offset, single_axis=True)
        from ..backends.dof_session import dof_session

        plant = self.params() if self.backend == BACKEND else self.plant
        return dof_session(make_backend(self.backend, plant=plant, controller=self.controller,
                                        seed=self.seed + offset))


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


def run_earthquake_test(test: EarthquakeTest, output=None, resume: bool = False,
                        on_iteration=None, on_frame=None, on_pass=None):
    """Run (or resume) the test on its table and keep ``output`` written after every pass
    (and, on a multi-axis table, frame by frame as each pass is measured).

    A one-axis run returns its :class:`~shaketest.chain.iterate.IterationRun` and calls
    ``on_iteration(run)`` after every pass; ``output`` is required. A multi-axis run returns its
    :class:`~shaketest.chain.mimo_iterate.MimoRun` and calls ``on_pass(run, pass)``; without
    ``output`` it is kept in memory only (:func:`.dof_run.run_dof_test`).

    Raises
    ------
    InputError
        An option the plant's kind of table does not have (:meth:`EarthquakeTest.
        require_fits_table`), or a one-axis run without ``output``.
    BackendError
        If playback was interrupted; the artifact then holds every frame measured and is
        marked incomplete with the reason (and the interlock trip, if one stopped it). The
        artifact is first written as soon as the pretest is identified, so a run killed
        during pass 1 resumes without repeating the pretest.
    """
    test.require_fits_table()
    if test.multiaxis:
        if on_iteration is not None:
            raise TypeError("a multi-axis run reports its passes to on_pass(run, pass)")
        from .dof_run import run_dof_test

        return run_dof_test(test, output, resume, on_pass, on_frame)
    if on_pass is not None:
        raise TypeError("a one-axis run reports its passes to on_iteration(run)")
    if output is None:
        raise InputError(f"{test.plant}: a single-axis earthquake test needs an output "
                         "artifact path")
    return _run_one_axis(test, output, resume, on_iteration, on_frame)


def _run_one_axis(test: EarthquakeTest, output, resume: bool, on_iteration,
                  on_frame) -> IterationRun:
    """The one-axis run, frame by frame, written to the ``iterate`` artifact."""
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
