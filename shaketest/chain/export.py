"""Export a drive for a commercial controller: MTS RPC III, CSV with units, MATLAB.

The drive exported is the displacement command of one pass of an ``iterate`` run (the last
complete pass by default: the drive whose response was measured and accepted), of an
``iterate-mimo`` run (one channel per DOF, ``x``, ``y`` and ``yaw``: what a multi-axis
controller's DOF drive files hold), of a ``drive`` artifact, or the drive a ``sine``,
``sweep``, ``beat`` or ``play`` played (on one axis of a multi-axis table, its DOF drive with
the undriven DOF at zero). Every file carries its units,
sample rate and where it came from (the artifact, the pass, the record, the table), in the form
its readers expect:

- RPC III (``.rsp``/``.tim``/``.drv``): one 32-bit floating-point channel per drive channel
  (``drive``, or ``drive_x``, ``drive_y`` ...), written with the ``rpc3-file`` package;
  ``DELTA_T`` is the sample interval and ``UNITS.CHAN_k`` the units; provenance goes in
  ``SHAKETEST.*`` header keys.
- CSV: ``# key: value`` provenance lines, then ``time [s],drive [m]`` (several channels:
  ``time [s],x [m],y [m],yaw [rad]``).
- MAT (MATLAB 5): variables ``drive`` (samples × channels), ``time``, ``fs``, ``units``
  (one per channel when there are several), ``channels`` and ``source``.

``--units mm`` scales the channels in metres; a yaw channel stays in radians.

Files are written under a temporary name and renamed, so a reader never sees half a file.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..artifacts import read_artifact
from ..defaults import EXPORT_UNITS
from ..errors import ArtifactError, InputError
from ..signals.trace import Trace

FORMATS = ("rpc3", "csv", "mat")
#: export unit -> factor from metres
UNITS = {"m": 1.0, "mm": 1e3}
#: RPC III keys hold at most 32 characters, values at most 96
RPC_KEY_MAX, RPC_VALUE_MAX = 32, 96


@dataclass(frozen=True)
class ExportedDrive:
    """What :func:`export_drive` wrote."""

    path: Path
    format: str
    pass_index: int | None
    npts: int
    fs: float
    units: str  # of the channels in metres as exported (m or mm)
    peak: float  # the largest of ``peaks``' channels in ``units``
    channels: tuple[str, ...] = ("drive",)
    channel_units: tuple[str, ...] = ()
    peaks: tuple[float, ...] = ()  # per channel, in its ``channel_units``

    def as_dict(self) -> dict:
        return {"path": str(self.path), "format": self.format, "pass": self.pass_index,
                "npts": self.npts, "fs_hz": self.fs, "units": self.units, "peak": self.peak,
                "channels": list(self.channels), "channel_units": list(self.channel_units),
                "peaks": list(self.peaks)}


#: the artifacts whose drive ``play`` replays
DRIVE_KINDS = ("iterate", "iterate-mimo", "drive")
#: the artifacts whose drive ``export`` writes: those, and the one-axis tests' (a multi-axis
#: table's as its DOF drive, docs/multiaxis.md §11)
EXPORT_KINDS = DRIVE_KINDS + ("sine", "sweep", "beat", "play")


def played_drive(art) -> Trace:
    """The drive a ``sine``, ``sweep``, ``beat`` or ``play`` artifact played: one channel (m),
    or on a multi-axis table one per DOF (m, rad), the driven axis's the drive and every
    other zero, as the table was commanded."""
    drive = art.trace("drive", "drive")
    source = art.attrs.get("source") or {}
    prov = source.get("provenance", source) if art.kind == "play" else source
    axis, dofs = prov.get("axis"), prov.get("dofs")
    if axis is None or not dofs:
        return drive
    data = np.zeros((drive.npts, len(dofs)))
    data[:, dofs.index(axis)] = drive.data
    units = tuple("rad" if d in ("roll", "pitch", "yaw") else "m" for d in dofs)
    return Trace(data, drive.fs, units, "drive", channel_names=tuple(dofs))


def stored_drive(path, pass_index: int | None = None,
                 kinds: tuple[str, ...] = DRIVE_KINDS) -> tuple[Trace, int | None, dict]:
    """The drive of an ``iterate`` or ``iterate-mimo`` pass or a ``drive`` artifact, with its
    provenance.

    Parameters
    ----------
    path : path-like
        An ``iterate`` or ``iterate-mimo`` artifact (complete or not: only complete passes are
        exported) or a ``drive`` artifact.
    pass_index : int, optional
        The pass (1-based, as the iterate table numbers them); default the run's best pass
        (``best_pass``, docs/acceptance.md), else (an artifact made before it) the last
        complete one.

    Returns
    -------
    drive : Trace
        m (one channel), or one channel per DOF (m, and rad for yaw).
    pass_index : int or None
        The pass exported (None for a ``drive`` artifact).
    provenance : dict
        ``artifact``, ``kind``, ``record``, ``pga_g``, ``backend`` (e.g.
        ``sim:paper/backstepping``), ``plant``, ``plant_source``, ``controller``, ``seed`` and
        ``pass`` where known.
    """
    art = read_artifact(path, kinds, allow_incomplete=True)
    prov = {"artifact": str(Path(path).resolve()), "kind": art.kind, **_table_provenance(art)}
    if art.kind not in ("iterate", "iterate-mimo"):
        if pass_index is not None:
            raise InputError(f"{path}: a {art.kind} artifact has no passes; drop --pass")
        if art.kind == "drive":
            return art.trace("drive", "drive"), None, prov
        return played_drive(art), None, prov
    complete = _complete_passes(art)
    best = art.attrs.get("best_pass") if art.kind == "iterate" else None
    if pass_index is None and best is not None and int(best) in complete:
        pass_index = int(best)
    chosen = _chosen_pass(path, complete, pass_index)
    prov["pass"] = chosen
    key = f"iterations/{chosen:02d}/drive" if art.kind == "iterate" else f"passes/{chosen}/drive"
    return art.trace(key, "drive"), chosen, prov


def _table_provenance(art) -> dict:
    """Where the drive was made: the record and the table, plant and controller by name.

    A backend spec alone (``sim``) does not say which table a drive was corrected on; the
    artifact's ``source`` names it (``backend_name``) and its settings.
    """
    params = art.attrs.get("parameters", {})
    source = art.attrs.get("source") or {}
    backend = source.get("backend") if isinstance(source.get("backend"), dict) else {}
    table = art.attrs.get("table") if isinstance(art.attrs.get("table"), dict) else {}

    def pick(key):
        return backend.get(key, params.get(key, table.get(key)))

    return {"record": str(params.get("record", "")), "pga_g": params.get("pga_g"),
            "backend": str(source.get("backend_name") or table.get("name")
                           or params.get("backend") or params.get("plant", "")),
            "plant": pick("plant"), "plant_source": backend.get("plant_source"),
            "controller": pick("controller"), "seed": pick("seed")}


def _complete_passes(art) -> list[int]:
    """The complete passes' numbers (an iterate-mimo artifact lists metrics of those only)."""
    if art.kind == "iterate":
        return [e["index"] for e in art.attrs.get("iterations", []) if e["complete"]]
    return [int(e["index"]) for e in art.attrs.get("metrics") or []]


def _chosen_pass(path, complete: list[int], pass_index: int | None) -> int:
    if not complete:
        raise ArtifactError(f"{path}: no complete pass to take the drive from; finish the run with "
                            "`shaketest iterate ... --resume`")
    chosen = complete[-1] if pass_index is None else pass_index
    if chosen not in complete:
        raise InputError(f"{path}: --pass {chosen} is not a complete pass of this run "
                         f"(complete: {', '.join(map(str, complete))})")
    return chosen


def _columns(drive: Trace, units: str) -> tuple[np.ndarray, tuple[str, ...], tuple[str, ...]]:
    """(samples × channels) in the export units, the channel names and their units: channels
    in metres scaled to ``units``, any other (yaw, rad) as stored."""
    stored = drive.channel_units
    factor = np.array([UNITS[units] if u == "m" else 1.0 for u in stored])
    names = ("drive",) if drive.n_channels == 1 else drive.channels
    return (drive.as_2d() * factor, names,
            tuple(units if u == "m" else u for u in stored))


def export_drive(run_path, fmt: str, output, pass_index: int | None = None,
                 units: str = EXPORT_UNITS) -> ExportedDrive:
    """Write the drive of ``run_path`` to ``output`` as ``fmt`` (:data:`FORMATS`) in ``units``.

    Raises
    ------
    InputError
        Unknown format or units, an output that is the input, a pass that is not stored.
    """
    if fmt not in FORMATS:
        raise InputError(f"--format {fmt!r}: use one of {', '.join(FORMATS)}")
    if units not in UNITS:
        raise InputError(f"--units {units!r}: use one of {', '.join(UNITS)}")
    output = Path(output)
    if output.exists() and output.resolve() == Path(run_path).resolve():
        raise InputError(f"{output}: the output is the input artifact; choose another --output")
    drive, chosen, prov = stored_drive(run_path, pass_index, EXPORT_KINDS)
    prov["samples"] = drive.npts  # RPC III pads to whole frames; its readers return the zeros
    data, names, channel_units = _columns(drive, units)
    _WRITERS[fmt](output, data, drive.fs, names, channel_units, prov)
    peaks = tuple(float(np.max(np.abs(c))) if c.size else 0.0 for c in data.T)
    in_metres = [p for p, u in zip(peaks, channel_units, strict=True) if u == units]
    return ExportedDrive(output, fmt, chosen, drive.npts, drive.fs, units,
                         max(in_metres, default=0.0), names, channel_units, peaks)


def _atomic(output: Path, write, suffix: str = "") -> None:
    """Call ``write(tmp)`` then rename onto ``output``; no partial file is ever left.

    ``suffix`` ends the temporary name, for writers that insist on an extension.
    """
    output.parent.mkdir(parents=True, exist_ok=True)
    tmp = output.with_name(f".{output.name}.tmp-{os.getpid()}{suffix}")
    try:
        write(tmp)
        os.replace(tmp, output)
    except OSError as exc:
        raise InputError(f"{output}: cannot write the export ({exc.strerror or exc})") from None
    finally:
        tmp.unlink(missing_ok=True)


def _provenance_lines(prov: dict, fs: float, units: tuple[str, ...]) -> list[tuple[str, str]]:
    from .. import __version__

    items = [("quantity", "displacement command (drive)"), ("units", ",".join(units)),
             ("sample_rate_hz", f"{fs:.12g}"), ("shaketest_version", __version__)]
    return items + [(k, str(v)) for k, v in prov.items() if v not in ("", None)]


def _write_csv(output: Path, data: np.ndarray, fs: float, names, units, prov: dict) -> None:
    def write(tmp):
        with open(tmp, "w", encoding="utf-8") as f:
            for key, value in _provenance_lines(prov, fs, units):
                f.write(f"# {key}: {value}\n")
            columns = [f"{n} [{u}]" for n, u in zip(names, units, strict=True)]
            f.write(",".join(["time [s]", *columns]) + "\n")
            t = np.arange(data.shape[0]) / fs
            np.savetxt(f, np.column_stack([t, data]), delimiter=",", fmt="%.9g")
    _atomic(output, write)


def _write_mat(output: Path, data: np.ndarray, fs: float, names, units, prov: dict) -> None:
    from scipy.io import savemat

    source = {k: str(v) for k, v in _provenance_lines(prov, fs, units)}
    one = len(names) == 1
    variables = {"drive": data, "time": (np.arange(data.shape[0]) / fs).reshape(-1, 1),
                 "fs": float(fs), "units": units[0] if one else np.array(units, dtype=object),
                 "channels": names[0] if one else np.array(names, dtype=object),
                 "source": source}

    def write(tmp):
        with open(tmp, "wb") as f:
            savemat(f, variables, do_compression=True)
    _atomic(output, write)


def _write_rpc3(output: Path, data: np.ndarray, fs: float, names, units, prov: dict) -> None:
    import rpc3
    import rpc3.rpc3

    rpc3.rpc3.progressbar = False  # its tqdm bar would land in our stderr
    extra = {f"SHAKETEST.{k.upper()}"[:RPC_KEY_MAX]: str(v)[-RPC_VALUE_MAX + 1:]
             for k, v in _provenance_lines(prov, fs, units)}
    channels = [rpc3.Channel(name=n if n == "drive" else f"drive_{n}", unit=u, dt=1.0 / fs,
                             data=data[:, k].astype(np.float32))
                for k, (n, u) in enumerate(zip(names, units, strict=True))]

    def write(tmp):
        rpc3.write(str(tmp), channels, datatype=float, overwrite=True, extra_params=extra)
    _atomic(output, write, suffix=".rsp")  # rpc3 appends '.rpc' to any other extension


_WRITERS = {"csv": _write_csv, "mat": _write_mat, "rpc3": _write_rpc3}
