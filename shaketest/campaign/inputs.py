"""The inputs of campaign runs: records, plant presets and their per-run variants.

A run's plant is a preset (``plant``) changed by ``plant_overrides`` (dotted preset keys), then
``friction_scale`` and the specimen keys:

* ``friction_scale`` s multiplies the table's Coulomb and static friction (``friction.coulomb``,
  ``friction.static``; the bristle and viscous coefficients are kept). What the controllers
  believe is kept at the preset's values (a table whose friction is not what the controller was
  tuned for) unless ``model_friction_scaled = true``, which scales their model alike. For a
  preset without ``[controller_model.friction]`` (the controller's model is the plant's), the
  preset's friction is written there to keep it fixed.
* ``specimen_frequency_hz`` f, ``specimen_mass_kg`` m and ``specimen_damping`` ζ switch the
  payload to the preset's SDOF specimen (``payload.type = "sdof"``) and set
  ``payload.specimen_frequency``, ``payload.specimen_mass``, ``payload.specimen_damping``; a key
  left out (or ``false``) keeps the preset's value, all three left out keep the payload.
* ``specimen_yield_drift_m`` u_y sets ``specimen.yield_drift`` of a preset whose specimen
  yields (``[specimen] model = "bouc-wen"``, docs/theory.md §8); on a linear one it is refused.

A run whose plant differs from its preset gets a derived preset file next to its artifact,
``base = "<preset>"`` plus the changed tables, so each run is reproducible from its own files.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

from ..artifacts import file_digest
from ..defaults import PLANT, RECORD
from ..errors import ShaketestError

FRICTION_LEVELS = ("coulomb", "static")
#: campaign key -> the payload field it sets (any of them makes the payload an SDOF specimen)
SPECIMEN_KEYS = {"specimen_frequency_hz": "specimen_frequency",
                 "specimen_mass_kg": "specimen_mass", "specimen_damping": "specimen_damping"}


@dataclass(frozen=True)
class Resolved:
    """What :meth:`InputCache.resolve` found for one run."""

    record: str | None
    plant_base: str
    plant_overrides: dict
    inputs: dict


def plant_digest(plant) -> str:
    """SHA-256 of a plant's physical parameters (its name and file path left out)."""
    d = dataclasses.asdict(plant)
    d.pop("name", None)
    d.pop("source", None)
    if d.get("hysteresis", 0) is None:  # a linear specimen: the digest it always had
        d.pop("hysteresis")
    return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()


def variant_overrides(params: dict, plant) -> dict:
    """Dotted preset overrides of friction scale and specimen on top of ``plant``."""
    out = {}
    scale = params["friction_scale"]
    if scale != 1.0:
        for name in FRICTION_LEVELS:
            out[f"friction.{name}"] = getattr(plant.friction, name) * scale
        model = plant.model_friction
        if params["model_friction_scaled"] and model is not None:
            for name in FRICTION_LEVELS:
                out[f"controller_model.friction.{name}"] = getattr(model, name) * scale
        elif not params["model_friction_scaled"] and model is None:
            for name, value in dataclasses.asdict(plant.friction).items():
                out[f"controller_model.friction.{name}"] = value
    for key, field in SPECIMEN_KEYS.items():
        if params.get(key) is not None:
            out["payload.type"] = "sdof"
            out[f"payload.{field}"] = params[key]
    if params.get("specimen_yield_drift_m") is not None:
        out["specimen.yield_drift"] = params["specimen_yield_drift_m"]
    return out


def _nest(dotted: dict) -> dict:
    out: dict = {}
    for key, value in dotted.items():
        node = out
        *parents, last = key.split(".")
        for part in parents:
            node = node.setdefault(part, {})
        node[last] = value
    return out


def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    return json.dumps(str(value))


def _toml_tables(table: dict, prefix: str) -> list[str]:
    scalars = [f"{k} = {_toml_value(v)}" for k, v in table.items() if not isinstance(v, dict)]
    lines = ([f"[{prefix}]"] if prefix and scalars else []) + scalars
    for k, v in table.items():
        if isinstance(v, dict):
            lines += [""] + _toml_tables(v, f"{prefix}.{k}" if prefix else k)
    return lines


def derived_preset_text(base: str, overrides: dict, comment: str) -> str:
    """A preset file: ``base = "<base>"`` and ``overrides`` as TOML tables."""
    import re

    head = [f"# {comment}", f"base = {json.dumps(base)}", ""]
    text = "\n".join(head + _toml_tables(_nest(overrides), ""))
    return re.sub(r"\n{3,}", "\n\n", text).strip() + "\n"


class InputCache:
    """Resolves and checks the inputs of runs, reading each record and preset once.

    Relative record and preset paths are taken relative to ``base_dir`` (the campaign file's
    folder).
    """

    def __init__(self, base_dir: Path):
        self.base_dir = Path(base_dir)
        self._records: dict = {}
        self._plants: dict = {}

    def _path(self, value: str) -> Path | None:
        p = Path(value)
        p = p if p.is_absolute() else self.base_dir / p
        return p.resolve() if p.is_file() else None

    def record(self, value: str) -> tuple[str, str, float]:
        """(name or absolute path, file SHA-256, duration in s) of a record."""
        if value not in self._records:
            from ..signals.records import find_record, read_record, records_dir

            entry = find_record(value)
            if entry is not None:
                ref, path = entry.name, records_dir() / entry.file
            else:
                path = self._path(value)
                ref = str(path) if path else value
            trace = read_record(ref)
            self._records[value] = (ref, file_digest(path or ref), trace.duration)
        return self._records[value]

    def plant_base(self, value: str) -> str:
        """A shipped preset's name, or the absolute path of a preset file."""
        from ..plant.presets import preset_names

        if value in preset_names():
            return value
        path = self._path(value)
        return str(path) if path else value

    def plant(self, base: str, overrides: dict):
        """The validated :class:`PlantParams` of ``base`` with dotted ``overrides``."""
        key = (base, json.dumps(overrides, sort_keys=True))
        if key not in self._plants:
            from ..plant.presets import load_preset

            self._plants[key] = load_preset(base, overrides)
        return self._plants[key]

    def resolve(self, params: dict, loc_of) -> Resolved:
        """Resolve and check one run's record and plant; ``loc_of(key)`` names a key's line.

        Raises
        ------
        InputError
            An unknown record or preset, a preset change that is not valid, or a run the
            simulated table cannot play (sine over the limits, frame or pretest too short).
        """
        record, inputs = None, {}
        try:
            if params["kind"] == "iterate":
                record, inputs["record_sha256"], duration = self.record(params["record"])
        except ShaketestError as exc:
            raise loc_of("record").error(f"names no readable record: {exc}") from None
        base = self.plant_base(params["plant"])
        if params.get("table"):  # the plant with a commissioned table's controllers
            from ..plant.table import join_spec

            table = self._path(params["table"])
            if table is None:
                raise loc_of("table").error(f"names no file: {params['table']}")
            base = join_spec(base, str(table))
        from ..plant.table import not_designed

        found = None if params.get("allow_undesigned") else not_designed(
            base, params["controller"])
        if found is not None:  # a controller its TABLE.toml marks not designed
            raise loc_of("table" if params.get("table") else "plant").error(
                found.message("allow_undesigned = true"))
        if params["backend"] != "sim":
            return Resolved(record, base, {}, inputs)
        overrides = dict(params["plant_overrides"])
        try:
            overrides.update(variant_overrides(params, self.plant(base, overrides)))
        except ShaketestError as exc:
            key = "plant_overrides" if overrides else "plant"
            raise loc_of(key).error(f"gives no valid plant: {exc}") from None
        try:
            plant = self.plant(base, overrides)
        except ShaketestError as exc:
            given = [k for k in SPECIMEN_KEYS if params.get(k) is not None]
            key = given[0] if given else "friction_scale"
            raise loc_of(key).error(f"gives no valid plant: {exc}") from None
        inputs["plant_sha256"] = plant_digest(plant)
        check_playable(params, plant, loc_of, duration if record else None)
        return Resolved(record, base, overrides, inputs)


def check_playable(params: dict, plant, loc_of, record_seconds: float | None) -> None:
    """Checks that need the simulated table: sine limits, pretest and frame lengths."""
    import numpy as np

    from ..backends.sim import SimBackend
    from ..signals.trace import Trace
    from ..signals.units import G

    table = SimBackend(plant, params["controller"], params["seed"])
    info = table.info
    if params["kind"] == "sine":
        from ..chain.sine import SineSpec, planned_drive, sine_drive

        spec = SineSpec(params["freq_hz"], params["amplitude_g"] * G)
        try:
            sine_drive(spec, info.fs)
        except ShaketestError as exc:
            raise loc_of("freq_hz").error(f"is not playable: {exc}") from None
        try:  # the drive the run will play: its feedforward gain and ramps applied
            planned_drive(table, spec, f"sine {spec.freq:g} Hz at {params['amplitude_g']:g} g")
        except ShaketestError as exc:
            raise loc_of("amplitude_g").error(f"is beyond the table: {exc}") from None
        return
    from ..chain.pretest import check_config

    test = iterate_test(params, plant=PLANT, record=RECORD)  # neither is read by the checks
    try:
        check_config(test.pretest, info.fs)
    except ShaketestError as exc:
        raise loc_of("pretest_duration_s").error(f"does not fit the band: {exc}") from None
    if record_seconds is not None:
        reference = Trace(np.zeros(int(record_seconds * info.fs)), info.fs, "m/s^2")
        try:
            test.config.check(reference)
        except ShaketestError as exc:
            raise loc_of("frame_seconds").error(f"does not fit the record: {exc}") from None


def iterate_test(params: dict, plant: str, record: str, acceptance: dict | None = None):
    """The :class:`EarthquakeTest` of an iterate run (``plant``, ``record`` as resolved)."""
    from ..chain.earthquake import EarthquakeTest
    from ..chain.iterate import IterateConfig
    from ..chain.pretest import PretestConfig

    band = tuple(params["band"])
    config = IterateConfig(iterations=params["iterations"], frame_seconds=params["frame_seconds"],
                           splice_seconds=params["splice_seconds"], beta=params["beta"],
                           online_update=params["online_update"], band=band)
    pretest = PretestConfig(band=band, level=params["pretest_level_g"], level_units="g",
                            duration=params["pretest_duration_s"], seed=params["seed"])
    return EarthquakeTest(record=record, pga_g=params["pga_g"], fit_stroke=params["fit_stroke"],
                          controller=params["controller"], plant=plant,
                          backend=params["backend"], seed=params["seed"], config=config,
                          pretest=pretest, acceptance=dict(acceptance or {}))
