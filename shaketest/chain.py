"""The identification chain as artifacts: pretest → impedance → inverse → first drive.

Each function here reads the previous stage's artifact, calls the DSP in :mod:`shaketest.pretest`,
:mod:`shaketest.identify` and :mod:`shaketest.invert`, and builds the next artifact. Every
artifact carries ``parameters``, ``source`` (input path and ``file_digest``, plus the upstream
backend provenance) and ``table`` (the name, rate and envelope of the table it was measured on,
so a drive can be checked against the limits without opening the table again).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from .artifacts import KINDS, Artifact, file_digest, read_artifact
from .errors import ArtifactError, InputError, ShaketestError
from .identify import COHERENCE_MIN, Impedance, Spectra, SpectraConfig, identify, regularize
from .invert import InverseFilter, apply_inverse, inversion_quality, pad_reference
from .limits import Specimen, TableLimits, require_within_limits
from .trace import Trace
from .units import G

#: how the regularisation is described in the impedance artifact
REGULARIZATION = ("H_inv = weight * H_inv_raw; weight = band taper (1 on [lo, hi], raised cosine "
                  "to 0 at lo/2 and 1.5 hi) * Tikhonov coherence weight min(1, coherence / "
                  "coherence_min), i.e. conj(H)/(|H|^2 + lambda) with lambda = |H|^2 "
                  "(coherence_min/coherence - 1)+; weight = 1 means H_inv_raw unchanged "
                  "(Eq. 32 for h1)")


def _source(path: Path, upstream: dict) -> dict:
    return {"input": str(path), "file_digest": file_digest(path),
            "backend": upstream.get("backend", ""),
            "backend_name": upstream.get("backend_name", ""),
            "provenance": upstream.get("provenance", {})}


def _table(art: Artifact) -> dict:
    table = art.attrs.get("table")
    if not isinstance(table, dict) or "limits" not in table:
        raise ArtifactError(f"{art.path}: root attribute 'table' is missing or malformed; "
                            f"re-make it with the shaketest chain")
    return table


def require_compatible(art: Artifact, info) -> None:
    """Where an artifact meets a table: refuse another sample rate, warn of another table.

    An identification is of one table, one inner loop and one rate: at another rate it is
    wrong outright; on another table or controller it still works, but the first passes start
    from a wrong inverse.
    """
    import warnings

    from .errors import ShaketestWarning

    fs = float(art.attrs.get("fs", info.fs))
    if not np.isclose(fs, info.fs):
        raise InputError(f"{art.path}: made at {fs:g} Hz but {info.name} runs at {info.fs:g} "
                         "Hz; identify this table at its own rate (shaketest identify)")
    table = art.attrs.get("table") or {}
    other = []
    if table.get("name") and table["name"] != info.name:
        other.append(f"{table['name']!r}, not {info.name!r}")
    mass = table.get("moving_mass")
    if mass and not np.isclose(mass, info.moving_mass, rtol=0.01):
        other.append(f"moving mass {mass:g} kg, not {info.moving_mass:g} kg")
    if table.get("limits") and table["limits"] != info.limits.as_dict():
        other.append("other limits")
    if other:
        warnings.warn(ShaketestWarning(
            f"{art.path}: identified on another table ({'; '.join(other)}); the first passes "
            "start from a wrong inverse: identify this table"), stacklevel=2)


# -- pretest --------------------------------------------------------------------------------

def pretest_stage(config, backend: str = "sim", plant: str = "paper",
                  controller: str = "backstepping", seed: int = 0, on_frame=None,
                  output=None):
    """Open the table, play the pretest noise (:func:`shaketest.pretest.run_pretest`), close it.

    With ``output`` the artifact is written there; if playback stops early (an interlock trip,
    a failure, Ctrl-C) it is written ``incomplete`` with what was measured and the trip
    (:mod:`shaketest.stopped`) before the error is raised.

    Returns
    -------
    (Pretest, Artifact)

    Raises
    ------
    BackendError
        If playback stopped early.
    """
    from .artifacts import write_artifact
    from .backends import make_backend
    from .backends.interface import PlaybackInterrupted
    from .pretest import Pretest, noise_drive, pretest_artifact, run_pretest
    from .stopped import mark_stopped, measured, stop_error

    table = make_backend(backend, plant=plant, controller=controller, seed=seed)
    extra = {"backend": backend, "plant": plant, "controller": controller}
    try:
        with table:
            pt = run_pretest(table, config, on_frame)
    except PlaybackInterrupted as exc:
        if output is None:
            raise
        drive = noise_drive(config, table.info.fs)
        art = pretest_artifact(Pretest(drive, measured(exc), table.info, config, {}), backend,
                               extra)
        mark_stopped(art, exc)
        write_artifact(output, art)
        raise stop_error(exc, output) from exc
    art = pretest_artifact(pt, backend, extra)
    if output is not None:
        write_artifact(output, art)
    return pt, art


# -- identify -------------------------------------------------------------------------------

def identify_pretest(path, band=None, method: str = "h1", nperseg: int | None = None,
                     coherence_min: float = COHERENCE_MIN) -> tuple[Impedance, Artifact]:
    """Identify the impedance from a ``pretest`` artifact; return it and the new artifact.

    ``band`` defaults to the pretest's own band.
    """
    pre = read_artifact(path, "pretest")
    drive = pre.trace("drive")
    acc = pre.trace("response/acceleration")
    params = pre.attrs.get("parameters", {})
    if band is None:
        if "band" not in params:
            raise ArtifactError(f"{path}: pretest has no parameters.band; give --band LO HI")
        band = tuple(params["band"])
    elif "band" in params and not (params["band"][0] <= band[0] < band[1] <= params["band"][1]):
        raise InputError(f"--band {band[0]:g} {band[1]:g}: the pretest {path} only excited "
                         f"{params['band'][0]:g}–{params['band'][1]:g} Hz; choose a band "
                         "inside it or re-run the pretest")
    imp = identify(drive, acc, band, method, SpectraConfig(nperseg=nperseg), coherence_min)
    art = impedance_artifact(imp, _source(Path(path), pre.attrs.get("source", {})),
                             _table(pre))
    return imp, art


def impedance_artifact(imp: Impedance, source: dict, table: dict) -> Artifact:
    """The ``impedance`` artifact of ``imp`` (frequency, H, H_inv, coherence, spectra...)."""
    if imp.spectra is None:
        raise ValueError("an impedance without spectra (merged) is not a pretest result")
    sp = imp.spectra
    o_u, i_u = sp.output_units, sp.input_units
    art = Artifact("impedance")
    art.add("frequency", imp.frequency, "Hz")
    art.add("H", imp.H, f"({o_u})/{i_u}")
    art.add("H_inv", imp.H_inv, f"{i_u}/({o_u})")
    art.add("H_inv_raw", imp.H_inv_raw, f"{i_u}/({o_u})")
    art.add("coherence", imp.coherence, "1")
    art.add("weight", imp.weight, "1")
    art.add("spectra/S_ii", sp.s_ii, f"{i_u}^2/Hz")
    art.add("spectra/S_oo", sp.s_oo, f"({o_u})^2/Hz")
    art.add("spectra/S_io", sp.s_io, f"{i_u}*({o_u})/Hz")
    art.attrs.update(fs=float(imp.fs), band=list(imp.band), method=imp.method,
                     coherence_min=float(imp.coherence_min))
    art.attrs["parameters"] = dict(sp.parameters(), method=imp.method, band=list(imp.band),
                                   coherence_min=imp.coherence_min)
    art.attrs["regularization"] = REGULARIZATION
    art.attrs["source"] = source
    art.attrs["table"] = table
    art.attrs["summary"] = imp.summary()
    return art


def read_impedance(path) -> tuple[Impedance, Artifact]:
    """An :class:`Impedance` back from an ``impedance`` artifact (NaN/inf refused on read)."""
    art = read_artifact(path, "impedance")
    a = art.array
    p = art.attrs.get("parameters", {})
    try:
        fs, band = float(art.attrs["fs"]), tuple(float(b) for b in art.attrs["band"])
        method, cmin = str(art.attrs["method"]), float(art.attrs["coherence_min"])
        sp = Spectra(a("frequency"), a("spectra/S_ii"), a("spectra/S_oo"), a("spectra/S_io"),
                     fs, int(p["nperseg"]), int(p["noverlap"]), int(p["n_segments"]),
                     str(p["window"]), p["detrend"], "m", "m/s^2", bool(p["prewhiten"]))
    except (KeyError, TypeError, ValueError) as exc:
        raise ArtifactError(f"{path}: impedance attribute {exc} is missing or malformed; "
                            "re-make it with `shaketest identify`") from None
    f = a("frequency")
    if f.ndim != 1 or any(a(k).shape != f.shape for k in ("H", "H_inv_raw", "coherence")):
        raise ArtifactError(f"{path}: datasets H, H_inv_raw, coherence and frequency differ in "
                            "shape; re-make it with `shaketest identify`")
    H_inv, w = regularize(a("H_inv_raw"), f, a("coherence"), band, cmin)
    imp = Impedance(f, a("H"), a("H_inv_raw"), a("H_inv"), a("coherence"), a("weight"), band,
                    method, cmin, sp, fs)
    if not np.array_equal(H_inv, imp.H_inv):
        raise ArtifactError(f"{path}: H_inv is not the regularised H_inv_raw; the file was "
                            "edited or is corrupt, re-make it with `shaketest identify`")
    return imp, art


#: datasets of an impedance stored inside another artifact (no spectra), and their units
IMPEDANCE_FIELDS = {"H": "(m/s^2)/m", "H_inv_raw": "m/(m/s^2)", "H_inv": "m/(m/s^2)",
                    "coherence": "1", "weight": "1"}


def add_impedance_group(art: Artifact, prefix: str, imp: Impedance) -> None:
    """Store ``imp`` (without its spectra) under ``prefix`` of another artifact."""
    art.add(f"{prefix}/frequency", imp.frequency, "Hz", band=list(imp.band), method=imp.method,
            coherence_min=float(imp.coherence_min), fs=float(imp.fs))
    for name, units in IMPEDANCE_FIELDS.items():
        art.add(f"{prefix}/{name}", getattr(imp, name), units)


def read_impedance_group(art: Artifact, prefix: str) -> Impedance:
    """The :class:`Impedance` stored under ``prefix`` (no spectra), regularised again."""
    ds = art.datasets.get(f"{prefix}/frequency")
    if ds is None:
        raise ArtifactError(f"{art.path}: no '{prefix}' impedance in this {art.kind} artifact; "
                            f"re-make it with `{KINDS[art.kind][1]}`")
    a = ds.attrs
    imp = Impedance(ds.data, art.array(f"{prefix}/H"), art.array(f"{prefix}/H_inv_raw"),
                    art.array(f"{prefix}/H_inv"), art.array(f"{prefix}/coherence"),
                    art.array(f"{prefix}/weight"), tuple(a["band"]), a["method"],
                    float(a["coherence_min"]), None, float(a["fs"]))
    H_inv, w = regularize(imp.H_inv_raw, imp.frequency, imp.coherence, imp.band,
                          imp.coherence_min)
    return replace(imp, H_inv=H_inv, weight=w)


# -- invert ---------------------------------------------------------------------------------

def invert_impedance(path, taps: int | None = None) -> tuple[InverseFilter, dict, Artifact]:
    """Eq. 33 on an ``impedance`` artifact; return the filter, its quality and the artifact.

    Quality is measured against the identified H at the grid frequencies where the inverse is
    not regularised (weight = 1, in band).
    """
    from .invert import design_inverse, frequency_response

    imp, src = read_impedance(path)
    inv = design_inverse(imp, taps=taps)
    q = inversion_quality(inv, imp.frequency, imp.H, mask=imp.weight >= 1.0)
    art = Artifact("inverse")
    art.add("h_inv", inv.h_inv, inv.units)
    art.add("frequency", imp.frequency, "Hz")
    art.add("H_inv_fir", frequency_response(inv, imp.frequency), inv.units)
    art.add("quality/frequency", q.frequency, "Hz")
    art.add("quality/error", q.error, "1")
    art.attrs.update(fs=inv.fs, delay_samples=inv.delay_samples, taps=inv.taps,
                     window=inv.window, band=list(inv.band), nfft=inv.nfft)
    art.attrs["parameters"] = {"taps": inv.taps, "delay_samples": inv.delay_samples,
                               "window": inv.window, "design_nfft": inv.nfft}
    art.attrs["quality"] = q.as_dict()
    add_impedance_group(art, "impedance", imp)  # so the inverse is usable on its own
    art.attrs["source"] = _source(Path(path), src.attrs.get("source", {}))
    art.attrs["table"] = _table(src)
    summary = dict(imp.summary(), **{f"inverse_{k}": v for k, v in q.as_dict().items()})
    return inv, summary, art


def read_inverse(path) -> tuple[InverseFilter, Artifact]:
    """An :class:`InverseFilter` back from an ``inverse`` artifact."""
    art = read_artifact(path, "inverse")
    try:
        inv = InverseFilter(art.array("h_inv"), float(art.attrs["fs"]),
                            int(art.attrs["delay_samples"]),
                            tuple(float(b) for b in art.attrs["band"]), int(art.attrs["nfft"]),
                            str(art.attrs["window"]))
    except (KeyError, TypeError, ValueError) as exc:
        raise ArtifactError(f"{path}: inverse attribute {exc} is missing or malformed; "
                            "re-make it with `shaketest invert`") from None
    if inv.h_inv.ndim != 1 or not 0 <= inv.delay_samples < inv.taps:
        raise ArtifactError(f"{path}: h_inv/delay_samples are inconsistent; re-make it with "
                            "`shaketest invert`")
    return inv, art


# -- first drive ----------------------------------------------------------------------------

@dataclass
class FirstDrive:
    """The first-frame drive d = r * h⁻¹ (Step 3), aligned sample by sample with ``reference``.

    Both traces are padded by the inverse's lead-in (``lead_in_samples`` before the reference's
    time 0) and tail, so the drive is whole; ``reference`` is zero there.
    """

    drive: Trace
    reference: Trace
    lead_in_samples: int
    conditioning: dict


def load_reference(record: str, fs: float, band, table: dict, pga_g: float | None = None,
                   units: str | None = None, dt: float | None = None) -> tuple[Trace, dict]:
    """A reference acceleration (m/s²) at ``fs`` from a record name or file.

    The record is read with :func:`shaketest.records.read_record` (AT2 or two-column files) and
    conditioned with :func:`shaketest.conditioning.condition` to ``band``, ``fs`` and the table's
    envelope, at ``pga_g`` (default: the record's own peak).
    """
    from .conditioning import condition_record

    cond = condition_record(record, pga_g, band, fs, TableLimits(**table["limits"]),
                            table["moving_mass"], table["friction_force"], units=units,
                            specimen=Specimen.from_dict(table.get("specimen")), dt=dt)
    ref = cond.acceleration
    return ref.with_data(ref.data, name="reference"), cond.as_dict()


def first_drive(reference: Trace, inverse: InverseFilter, table: dict,
                conditioning: dict | None = None) -> FirstDrive:
    """d = r * h⁻¹, delay-compensated and padded (:func:`apply_inverse`), within limits.

    Raises
    ------
    LimitError
        If the drive would exceed the table's stroke, velocity, acceleration or force.
    """
    d = apply_inverse(reference, inverse, pad=True)
    ref = pad_reference(reference, inverse)
    lim = TableLimits(**table["limits"])
    require_within_limits(d, lim, table["moving_mass"], table["friction_force"],
                          what=f"first drive for {reference.meta.get('record', 'reference')}",
                          specimen=Specimen.from_dict(table.get("specimen")))
    return FirstDrive(d, ref, inverse.delay_samples, conditioning or {})


def drive_artifact(fd: FirstDrive, record: str, inverse_path, inv_art: Artifact) -> Artifact:
    """The ``drive`` artifact: ``drive`` (m) and ``reference`` (m/s²) on one time axis."""
    art = Artifact("drive")
    art.add_trace("drive", fd.drive)
    art.add_trace("reference", fd.reference)
    art.attrs["lead_in_samples"] = fd.lead_in_samples
    art.attrs["parameters"] = {"record": record, "conditioning": fd.conditioning}
    src = _source(Path(inverse_path), inv_art.attrs.get("source", {}))
    src["record"] = fd.reference.meta.get("source_file", record)
    art.attrs["source"] = src
    art.attrs["table"] = _table(inv_art)
    art.attrs["peaks"] = drive_peaks(fd.drive)
    return art


def drive_peaks(drive: Trace) -> dict:
    """Peak displacement (mm), velocity (m/s), acceleration (g) of a drive (central diff.)."""
    v = np.gradient(drive.data, drive.dt)
    a = np.gradient(v, drive.dt)
    return {"displacement_mm": float(np.max(np.abs(drive.data)) * 1e3),
            "velocity_m_per_s": float(np.max(np.abs(v))), "acceleration_g":
            float(np.max(np.abs(a)) / G), "duration_s": drive.duration}


# -- diagnostics ----------------------------------------------------------------------------

def model_deviation(imp: Impedance, provenance: dict, split_hz: float = 8.0,
                    min_coherence: float = 0.0) -> dict | None:
    """Deviation of H from the simulator's friction-free analytic loop, or None off the sim.

    The model is :func:`shaketest.plant.linear.closed_loop_frf` of the same preset with friction
    disabled. Reported in band, at frequencies with coherence > ``min_coherence`` (default: all
    of them, so a friction-spoilt high band is seen): largest magnitude error
    |H/H_model| − 1 (fraction) and phase error (degrees), below and above ``split_hz`` (where
    the paper sees the friction, Figs. 10–11).
    """
    if provenance.get("backend") != "sim":
        return None
    try:
        from .plant.linear import closed_loop_frf
        from .plant.presets import load_preset

        plant = load_preset(provenance.get("plant_source") or provenance["plant"],
                            overrides={"friction.enabled": False})
        m = imp.in_band() & (imp.coherence > min_coherence) & (imp.frequency > 0)
        ratio = imp.H[m] / closed_loop_frf(plant, provenance["controller"], imp.frequency[m])
    except (KeyError, NotImplementedError, ValueError, ShaketestError):
        return None
    f = imp.frequency[m]
    out = {"model": f"{provenance['plant']} without friction, {provenance['controller']}",
           "n_frequencies": int(m.sum()), "min_coherence": min_coherence}
    for key, sel in (("below", f < split_hz), ("above", f >= split_hz)):
        if sel.any():
            out[f"max_magnitude_error_{key}_{split_hz:g}hz"] = float(
                np.max(np.abs(np.abs(ratio[sel]) - 1.0)))
            out[f"max_phase_error_deg_{key}_{split_hz:g}hz"] = float(
                np.degrees(np.max(np.abs(np.angle(ratio[sel])))))
    return out
