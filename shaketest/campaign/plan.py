"""Campaign files: read a TOML plan, validate every key, expand the matrix into runs.

A campaign file has up to four kinds of tables (see ``docs/campaigns.md``)::

    [campaign]            # name, description
    [defaults]            # run keys shared by every run
    [matrix]              # run keys, each a list: the Cartesian product is expanded
    [[matrix]]            # (or several matrices)
    [[run]]               # single runs, any number

Every run is ``defaults`` overlaid with one matrix combination or one ``[[run]]``. Each run gets a
deterministic name ``<slug>-<hash>``: a readable slug of its main parameters and the first
:data:`HASH_CHARS` hex digits of the SHA-256 of its canonical parameters plus the digests of its
inputs (record file, plant parameters), so the same run always maps to the same artifact.

Everything is checked before anything runs: an unknown key, a bad value, an empty matrix, an
unknown record or preset, a sine the table cannot play, a duplicate run. Each error is an
:class:`~shaketest.errors.InputError` naming the file, the line, the table and the key.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from ..artifacts import file_digest
from ..backends.url import parse_backend_url
from ..errors import InputError
from .keys import (
    CAMPAIGN_KEYS,
    TOP_LEVEL,
    Key,
    KeyLines,
    Location,
    run_keys,
    table_label,
)

#: hex digits of the parameter hash in a run's name
HASH_CHARS = 10
#: longest slug kept in a run's name
SLUG_CHARS = 80
#: bumped when the meaning of a run's parameters changes (changes every run's name)
RUN_SCHEMA = 1


@dataclass(frozen=True)
class RunSpec:
    """One run of a campaign, fully resolved and validated.

    Parameters
    ----------
    name : str
        ``<slug>-<hash>``; the artifact is ``runs/<name>.h5`` under the output directory.
    kind : {"iterate", "sine"}
    parameters : dict
        Every key that applies to the kind, defaults filled in (JSON-ready).
    inputs : dict
        Digests of the inputs (``record_sha256``, ``plant_sha256``) that enter the name.
    record : str or None
        Library name or absolute path of the record (iterate runs).
    plant_base : str
        Preset name or absolute path the run's plant starts from.
    plant_overrides : dict
        Dotted preset keys the run changes (friction scale, specimen, ``plant_overrides``);
        empty when the plant is the preset itself.
    origin : str
        Where the run came from in the file (``[matrix] combination 3``, ``[[run]] #2``).
    """

    name: str
    kind: str
    parameters: dict
    inputs: dict
    record: str | None
    plant_base: str
    plant_overrides: dict
    origin: str
    #: the campaign's ``[acceptance]`` (and ``--accept``): how the run is judged, not what it
    #: measures, so it is not part of its name (docs/acceptance.md)
    acceptance: dict = field(default_factory=dict)

    @property
    def on_rig(self) -> bool:
        """True for a real table (``rig://`` or ``files:``): run one at a time, confirmed."""
        return not parse_backend_url(self.parameters["backend"]).simulated


@dataclass(frozen=True)
class Campaign:
    """A validated campaign: its file, name and expanded runs (matrix first, then list)."""

    path: Path
    name: str
    description: str
    runs: list = field(default_factory=list)
    file_sha256: str = ""
    acceptance: dict = field(default_factory=dict)

    def with_acceptance(self, extra: dict) -> Campaign:
        """The campaign with ``extra`` thresholds (``--accept``) over its ``[acceptance]``."""
        from dataclasses import replace

        spec = {**self.acceptance, **(extra or {})}
        return replace(self, acceptance=spec,
                       runs=[replace(r, acceptance=spec) for r in self.runs])


def _read(path: Path) -> tuple[str, dict]:
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise InputError(f"{path}: cannot read campaign file ({exc.strerror})") from None
    try:
        return text, tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: not valid TOML ({exc})") from None


def _check_table(loc: Location, table, keys: dict[str, Key], context: str) -> dict:
    """Check every key of one run-keys table; matrix tables hold lists of values."""
    if not isinstance(table, dict):
        raise loc.error("must be a table")
    out = {}
    for key, value in table.items():
        kloc = Location(loc.file, loc.lines, loc.table, key)
        if key not in keys:
            raise kloc.error(f"is unknown (known: {', '.join(keys)})")
        if context == "matrix":
            if not isinstance(value, list):
                raise kloc.error("must be a list of values in a [matrix], e.g. "
                                 f"{key} = [{json.dumps(keys[key].default)}]")
            if not value:
                raise kloc.error("is an empty list: the matrix would expand to no runs")
            hint = (f" (in a [matrix] every key takes a list of values: {key} = "
                    f"[{json.dumps(keys[key].default)}])"
                    if isinstance(keys[key].default, list) else "")
            out[key] = [_checked(kloc, keys[key], v, hint) for v in value]
        else:
            out[key] = _checked(kloc, keys[key], value)
    return out


def _checked(loc: Location, key: Key, value, hint: str = ""):
    try:
        return key.check(value)
    except ValueError as exc:
        raise loc.error(f"{exc}, got {json.dumps(value)}{hint}") from None


def _sources(doc: dict, file: str, lines: KeyLines, keys: dict) -> list[tuple]:
    """(values, where each value came from, table, origin label) of every run, defaults
    applied."""
    unknown = [k for k in doc if k not in TOP_LEVEL]
    if unknown:
        raise Location(file, lines, (unknown[0],)).error(
            f"is not a campaign table (known: {', '.join(f'[{t}]' for t in TOP_LEVEL)})")
    defaults_loc = Location(file, lines, ("defaults",))
    defaults = _check_table(defaults_loc, doc.get("defaults", {}), keys, "defaults")
    base_where = {k: Location(file, lines, ("defaults",), k) for k in defaults}
    runs = []
    matrices = doc.get("matrix", [])
    single = isinstance(matrices, dict)
    if not single and not isinstance(matrices, list):
        raise Location(file, lines, ("matrix",)).error("must be a [matrix] table or "
                                                       "[[matrix]] tables")
    for i, table in enumerate([matrices] if single else matrices, start=1):
        mloc = Location(file, lines, ("matrix",) if single else ("matrix", i))
        values = _check_table(mloc, table, keys, "matrix")
        if not values:
            raise mloc.error("is empty: give each varied key a list of values")
        names = list(values)
        for j, combo in enumerate(itertools.product(*values.values()), start=1):
            where = {**base_where, **{k: Location(file, lines, mloc.table, k) for k in names}}
            runs.append(({**defaults, **dict(zip(names, combo, strict=True))}, where,
                         mloc.table, f"{table_label(mloc.table)} combination {j}"))
    listed = doc.get("run", [])
    if not isinstance(listed, list):
        raise Location(file, lines, ("run",)).error("must be written [[run]] (a list of runs)")
    for i, table in enumerate(listed, start=1):
        rloc = Location(file, lines, ("run", i))
        values = _check_table(rloc, table, keys, "run")
        where = {**base_where, **{k: Location(file, lines, rloc.table, k) for k in values}}
        runs.append(({**defaults, **values}, where, rloc.table, table_label(rloc.table)))
    if not runs:
        raise InputError(f"{file}, line 1: the campaign has no runs; add a [matrix] or "
                         "[[run]] table")
    return runs


def _resolve(values: dict, where: dict, fallback: Location, keys: dict) -> dict:
    """The parameters of one run: the keys of its kind, defaults filled, required present."""
    kind = values.get("kind", keys["kind"].default)
    params = {}
    for name, key in keys.items():
        if kind not in key.kinds:
            loc = where.get(name)
            if loc is not None and loc.table[0] != "defaults":
                raise loc.error(f"does not apply to a '{kind}' run")
            continue
        if name in values:
            params[name] = values[name]
        elif key.optional:
            continue
        elif key.required:
            raise fallback.error(f"is a '{kind}' run without the required key '{name}'")
        else:
            params[name] = key.default
    if params["backend"] != "sim":
        for name, key in keys.items():
            if key.sim_only and name in params and params[name] != key.default:
                raise where.get(name, fallback).error(
                    f"changes the simulated plant and cannot apply to backend "
                    f"'{params['backend']}'")
    return params


def _digest(obj) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True, separators=(",", ":"))
                          .encode()).hexdigest()


def _slug(params: dict) -> str:
    plant = Path(params["plant"]).stem
    parts = ([f"sine-{params['freq_hz']:g}hz-{params['amplitude_g']:g}g"]
             if params["kind"] == "sine" else
             [Path(params["record"]).stem, f"{params['pga_g']:g}g"])
    parts += [params["controller"], plant]
    if params["friction_scale"] != 1.0:
        parts.append(f"fr{params['friction_scale']:g}")
    if params["specimen_frequency_hz"] is not None:
        parts.append(f"spec{params['specimen_frequency_hz']:g}hz")
    if params.get("specimen_mass_kg") is not None:
        parts.append(f"spec{params['specimen_mass_kg']:g}kg")
    if params.get("specimen_damping") is not None:
        parts.append(f"specz{params['specimen_damping']:g}")
    if params.get("specimen_yield_drift_m") is not None:
        parts.append(f"specuy{1e3 * params['specimen_yield_drift_m']:g}mm")
    if params["plant_overrides"]:
        parts.append("ovr")
    backend = parse_backend_url(params["backend"])
    if not backend.simulated:
        parts.append(backend.kind)
    slug = re.sub(r"[^A-Za-z0-9.]+", "-", "-".join(parts)).strip("-")
    return slug[:SLUG_CHARS]


def run_name(params: dict, inputs: dict) -> str:
    """``<slug>-<hash>``: the hash covers the parameters and the input digests."""
    identity = {"run_schema": RUN_SCHEMA, "parameters": params, "inputs": inputs}
    return f"{_slug(params)}-{_digest(identity)[:HASH_CHARS]}"


def load_campaign(path) -> Campaign:
    """Read, validate and expand a campaign file.

    Raises
    ------
    InputError
        Naming the file, the line, the table and the key of the first problem found.
    """
    from .inputs import InputCache
    from .multiaxis import resolve_run

    path = Path(path)
    text, doc = _read(path)
    file, lines, keys = str(path), KeyLines.scan(text), run_keys()
    meta = doc.get("campaign", {})
    if not isinstance(meta, dict):
        raise Location(file, lines, ("campaign",)).error("must be a table")
    for key, value in meta.items():
        if key not in CAMPAIGN_KEYS:
            raise Location(file, lines, ("campaign",), key).error(
                f"is unknown (known: {', '.join(CAMPAIGN_KEYS)})")
        _checked(Location(file, lines, ("campaign",), key), Key((), CAMPAIGN_KEYS[key]), value)
    acceptance = _acceptance(doc, file, lines)
    cache = InputCache(path.parent)
    runs, seen = [], {}
    for values, where, table, origin in _sources(doc, file, lines, keys):
        fallback = Location(file, lines, table)
        params = _resolve(values, where, fallback, keys)
        resolved = resolve_run(cache, params, lambda k, w=where, f=fallback: w.get(k, f))
        name = run_name(params, resolved.inputs)
        if name in seen:
            raise fallback.error(f"repeats {seen[name]} exactly (same run {name})")
        seen[name] = origin
        runs.append(RunSpec(name, params["kind"], params, resolved.inputs, resolved.record,
                            resolved.plant_base, resolved.plant_overrides, origin,
                            acceptance))
    return Campaign(path, meta.get("name", path.stem), meta.get("description", ""), runs,
                    file_digest(path), acceptance)


def _acceptance(doc: dict, file: str, lines: KeyLines) -> dict:
    """The ``[acceptance]`` table, every name and threshold checked."""
    from ..signals.criteria import resolve_spec

    table = doc.get("acceptance", {})
    loc = Location(file, lines, ("acceptance",))
    if not isinstance(table, dict):
        raise loc.error("must be a table of criterion = threshold")
    for key, value in table.items():
        try:
            resolve_spec({key: value})
        except InputError as exc:
            raise Location(file, lines, ("acceptance",), key).error(
                str(exc).split(": ", 1)[1]) from None
    return dict(table)

