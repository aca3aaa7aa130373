"""``shaketest commission``: measure the table, fit it, design its loops, write TABLE.toml.

The commissioner is given two things only: a way to open the table with given controller
settings (``open_table(settings, controller)``: the simulator builds its session from them, a
rig ignores them, its own controller being set by the operator) and the data sheet (a plant
whose controller model is what the lab knows). It reads nothing else of the table: every
number it writes is measured through the Backend interface (docs/commissioning.md).
"""

from __future__ import annotations

import dataclasses
import datetime
import hashlib
import math
from dataclasses import dataclass

from ..defaults import (
    COMMISSION_CORNER_FLOOR,
    COMMISSION_CORNER_SIGMAS,
    COMMISSION_FIT_TOP_HZ,
    COMMISSION_FRICTION_TRACKING_SHARE,
    COMMISSION_LOW_TOP_HZ,
    COMMISSION_REFIT_PASSES,
    COMMISSION_RIGID_BAND_HZ,
    COMMISSION_SPECIMEN_DAMPING_MAX,
    COMMISSION_SPECIMEN_MASS_MAX,
    FRICTION_CONTROLLER,
    SEED,
)
from . import fit as F
from .design import Margins, design
from .friction import friction_corrected
from .probe import PROBE_CONTROLLER, Measurements, ProbeConfig, measure, probe_settings, scalar
from .twin import twin_plant
from .twin_check import checked_design

CONTROLLERS = ("pid", "tvc", "backstepping")
#: the uncertainty corners the designs must also hold on: ± this many standard errors of the
#: valve bandwidth and the oil compliance, and at least the floor share
CORNER_SIGMAS = COMMISSION_CORNER_SIGMAS
CORNER_FLOOR = COMMISSION_CORNER_FLOOR
#: a specimen fit is believed only within these bounds (else the rigid fit above the
#: specimens' band gives the moving mass): damping below the search's edge, a mass up to ten
#: times the table's
SPECIMEN_DAMPING_MAX = COMMISSION_SPECIMEN_DAMPING_MAX
SPECIMEN_MASS_MAX = COMMISSION_SPECIMEN_MASS_MAX
#: a rigid table's mass is fitted from here up, where inertia outweighs friction
RIGID_BAND_HZ = COMMISSION_RIGID_BAND_HZ
#: how often the masses and the friction are refitted in turn from the same runs (§3.3); the
#: identification's loop is friction identify's own default, PID (it needs no friction model)
FRICTION_PASSES = COMMISSION_REFIT_PASSES
#: share of the tracking-error interlock the identification's following error may reach
FRICTION_TRACKING_SHARE = COMMISSION_FRICTION_TRACKING_SHARE


@dataclass
class Commissioning:
    """Everything a commissioning measured, fitted and designed."""

    measurements: Measurements
    mechanics: F.MechanicsFit
    hydraulics: F.HydraulicsFit
    oil_column: tuple
    twin: object
    designs: dict
    info: object
    config: ProbeConfig
    verification: dict | None = None
    friction: object = None      # FrictionIdentification

    def summary(self, table_path: str | None = None) -> dict:
        """The ``--json`` object (docs/commissioning.md §7)."""
        hyd, mech = self.hydraulics, self.mechanics
        spec = None
        if mech.specimen_mass is not None:
            spec = {"mass_kg": mech.specimen_mass.value,
                    "mass_error_kg": mech.specimen_mass.error,
                    "frequency_hz": mech.specimen_frequency.value,
                    "frequency_error_hz": mech.specimen_frequency.error,
                    "damping": mech.specimen_damping.value}
        return {
            "backend": self.info.name,
            "valve": {"order": hyd.valve_order, "bandwidth_hz": hyd.valve_bandwidth.value,
                      "bandwidth_error_hz": hyd.valve_bandwidth.error,
                      "damping": hyd.valve_damping.value if hyd.valve_damping else None},
            "oil_column": {"frequency_hz": self.oil_column[0], "damping": self.oil_column[1]},
            "flow_gain_m3_per_s_v": hyd.flow_gain.value,
            "oil_compliance_m3_per_pa": hyd.compliance.value,
            "moving_mass_kg": mech.total_mass, "moving_mass_error_kg": mech.total_mass_error,
            "specimen": spec,
            "friction": self.friction.summary(),
            "noise": dict(self.measurements.noise),
            "levels": dict(self.measurements.levels),
            "headroom": self.headroom(),
            "margins": {k: d.as_dict() for k, d in self.designs.items()},
            "verification": self.verification,
            "table": table_path}

    def headroom(self) -> dict:
        """How far the table's envelope is from what its hydraulics can give, and how much of
        it the commissioning used: flow-limited velocity K_q u_max/A and stall force A p_s
        over the limits (> 1: the limit binds before the hydraulics), peak used over limit."""
        h, lim, peaks = self.twin.hydraulics, self.info.limits, self.measurements.peaks
        return {"velocity": h.flow_gain * h.max_voltage / h.piston_area / scalar(lim.velocity),
                "force": h.piston_area * h.supply_pressure / scalar(lim.force),
                "stroke_used": peaks["displacement"] / scalar(lim.stroke),
                "velocity_used": peaks["velocity"] / scalar(lim.velocity),
                "acceleration_used": peaks["acceleration"] / scalar(lim.acceleration)}


def fit_mechanics(m: Measurements, area: float) -> F.MechanicsFit:
    """Newton's equation in three steps (docs/commissioning.md §3.1): is there a specimen, and
    at what (ω_s, ζ_s) (the specimen drive, up to COMMISSION_LOW_TOP_HZ); the table's own mass
    from the broadband drive above RIGID_BAND_HZ, where inertia outweighs friction; the
    specimen's mass from the specimen drive with that table mass given. Without a believable
    specimen, the rigid mass above RIGID_BAND_HZ."""
    low = F.fit_mechanics(m.low_frequency, m.low_spectra, m.low_coherence, area, low=1.0,
                          high=COMMISSION_LOW_TOP_HZ)
    if low.specimen_mass is not None and low.specimen_damping.value <= SPECIMEN_DAMPING_MAX:
        fn, zeta = low.specimen_frequency.value, low.specimen_damping.value
        upper = F.fit_specimen_masses(m.frequency, m.spectra, m.coherence, area, fn, zeta,
                                      low=RIGID_BAND_HZ, high=COMMISSION_FIT_TOP_HZ)
        spec = F.fit_specimen(m.low_frequency, m.low_spectra, m.low_coherence, area,
                              upper.table_mass.value, high=COMMISSION_LOW_TOP_HZ)
        if (0 < spec.specimen_mass.value <= SPECIMEN_MASS_MAX * upper.table_mass.value
                and spec.specimen_damping.value <= SPECIMEN_DAMPING_MAX):
            return dataclasses.replace(spec, table_mass=upper.table_mass)
    rigid = F.fit_mechanics(m.frequency, m.spectra, m.coherence, area, low=RIGID_BAND_HZ,
                            high=COMMISSION_FIT_TOP_HZ)
    return dataclasses.replace(rigid, specimen_mass=None, specimen_frequency=None,
                               specimen_damping=None)


def corners(twin, hyd: F.HydraulicsFit) -> list:
    """The twin at the uncertainty corners: a slower valve with softer oil, and the reverse."""
    dv = max(CORNER_SIGMAS * hyd.valve_bandwidth.error / hyd.valve_bandwidth.value,
             CORNER_FLOOR)
    dc = max(CORNER_SIGMAS * hyd.compliance.error / hyd.compliance.value, CORNER_FLOOR)
    out = []
    for sv, sc in ((-1, +1), (+1, -1)):
        valve = dataclasses.replace(twin.valve, bandwidth=twin.valve.bandwidth * (1 + sv * dv))
        h = dataclasses.replace(twin.hydraulics,
                                bulk_modulus=twin.hydraulics.bulk_modulus / (1 + sc * dc))
        out.append(dataclasses.replace(twin, valve=valve, hydraulics=h))  # lead stays nominal
    return out


def _parts(twin, oil_hz: float) -> dict:
    pl = twin.payload
    return {"valve": twin.valve.bandwidth, "oil column": oil_hz,
            "specimen": pl.specimen_frequency if pl.type == "sdof" else None}


def commission(open_table, datasheet, config: ProbeConfig = ProbeConfig(),
               margins: Margins = Margins(), check: bool = True,
               twin_check: bool = True) -> Commissioning:
    """Measure, fit and design (docs/commissioning.md §1–6).

    Parameters
    ----------
    open_table : callable
        ``open_table(settings, controller) -> Backend``: a session of the table whose inner
        loop runs ``controller`` with the gains and controller model of ``settings`` (a plant).
    datasheet : PlantParams
        What the lab knows: its controller model is the nominal table (A_p, V_t, β_e, K_q,
        mass, friction, limits, timing); nothing else of the table is read.
    twin_check : bool
        Play each designed loop on the twin before it is written, backing it off where it
        trips or diverges there (§6.3).
    """
    ds = datasheet
    table = open_table(probe_settings(ds, config.probe_hz), PROBE_CONTROLLER)
    with table:
        m = measure(table, ds.controller_mass, config)
        info = table.describe()
    area = ds.controller_hydraulics.piston_area
    h = ds.controller_hydraulics
    hyd = F.fit_hydraulics(m.frequency, m.spectra, m.coherence, area,
                           1.0 / ds.timing.control_rate, high=COMMISSION_FIT_TOP_HZ,
                           compliance=h.volume / (4 * h.bulk_modulus))
    ds = dataclasses.replace(ds, limits=info.limits)  # the table's declared envelope
    # the first fit takes out the friction the lab expects (its data sheet's): the friction
    # runs form their force with this fit's specimen, and a specimen missed here spoils them
    mech = fit_mechanics(friction_corrected(m, ds.controller_friction, area), area)
    friction = identify_friction_of(open_table, ds, mech, hyd, m, area, margins)
    if friction.result is not None:
        ds = dataclasses.replace(ds, model_friction=friction.model)
    oil = F.oil_column(hyd, area, friction.mechanics.total_mass)
    twin = twin_plant(ds, friction.mechanics, hyd, m.noise)
    designs = design_all(twin, hyd, oil[0], margins, twin_check=twin_check)
    twin = dataclasses.replace(twin, gains={**twin.gains,
                                            **{k: d.gains for k, d in designs.items()}})
    checked = None
    if check and designs["backstepping"].met:
        from .verify import verify

        checked = verify(open_table, twin, config)
    return Commissioning(m, friction.mechanics, hyd, oil, twin, designs, info, config, checked,
                         friction)


def design_all(twin, hyd: F.HydraulicsFit, oil_hz: float, margins: Margins,
               controllers=CONTROLLERS, twin_check: bool = False) -> dict:
    """The designs of ``controllers`` on the twin's friction-free loop and its corners; with
    ``twin_check``, each then played on the (nonlinear) twin and backed off along its family
    until it plays (twin_check.py, docs/commissioning.md §6.3)."""
    linear = dataclasses.replace(twin, friction=dataclasses.replace(twin.friction,
                                                                    enabled=False))
    out = {}
    for name in controllers:
        at, parts = corners(linear, hyd), _parts(twin, oil_hz)
        d = design(name, linear, at, parts, margins)
        out[name] = checked_design(d, twin, linear, at, parts, margins) if twin_check else d
    return out


def identify_friction_of(open_table, datasheet, mech: F.MechanicsFit, hyd: F.HydraulicsFit,
                         m: Measurements, area: float, margins: Margins):
    """Friction identified on the table, and the masses refitted without it (§3.3).

    The identification runs under the PID designed on the friction-free fit (PID needs no
    friction model); its force is A p − (M − m_s) a − m_s a_s with the commissioned A, M and
    specimen. The masses are then fitted to the spectra of A p − F̂_f, and the friction is
    refitted from the same runs with those masses, FRICTION_PASSES times (nothing more is
    played). A trip or a failed fit leaves the data sheet's friction, with the reason.
    """
    from ..errors import ShaketestError
    from ..friction.identify import identify_friction, refit

    twin = twin_plant(datasheet, mech, hyd, m.noise)
    oil = F.oil_column(hyd, area, mech.total_mass)
    pid = design_all(twin, hyd, oil[0], margins, ("pid",))["pid"]
    settings = dataclasses.replace(twin, gains={**twin.gains, "pid": pid.gains})
    try:
        with open_table(settings, FRICTION_CONTROLLER) as table:
            config = friction_config(table.describe(), pid.gains.kp * hyd.flow_gain.value / area)
            result = identify_friction(table, config, source=force_source_of(mech, area))
        for _ in range(FRICTION_PASSES):
            model = friction_model(result)
            mech = fit_mechanics(friction_corrected(m, model, area), area)
            result = refit(result, force_source_of(mech, area))
    except ShaketestError as exc:
        return FrictionIdentification(None, datasheet.controller_friction, mech, str(exc))
    return FrictionIdentification(result, friction_model(result), mech, None)


def friction_config(info, velocity_constant: float):
    """The identification's runs on this table: the top velocity no more than what keeps the
    designed PID's following error v/K_v (K_v = k_p K_q/A, 1/s; the integral is too slow to
    matter over a run) within FRICTION_TRACKING_SHARE of the tracking-error interlock, and
    0.8 of the velocity limit (friction identify's own default)."""
    from ..friction.drives import FrictionTestConfig

    top = 0.8 * scalar(info.limits.velocity)
    if info.interlocks is not None and math.isfinite(info.interlocks.tracking_error):
        top = min(top, FRICTION_TRACKING_SHARE * velocity_constant
                  * info.interlocks.tracking_error)
    return FrictionTestConfig(v_max=top)


def force_source_of(mech: F.MechanicsFit, area: float):
    """How friction identify forms the force on this table: the commissioned A, M, specimen."""
    from ..friction.measure import ForceSource
    from ..safety.limits import Specimen

    spec = None
    if mech.specimen_mass is not None:
        spec = Specimen(mech.specimen_mass.value, mech.specimen_frequency.value,
                        mech.specimen_damping.value)
    return ForceSource("pressure", area, mech.total_mass, spec)


def friction_model(result):
    """The identified LuGre model as the plant's Friction (σ1 at least 0: an unresolved
    bristle damping is no negative one)."""
    from ..plant.model import Friction

    v = result.model()
    return Friction(True, v["sigma0"], max(v["sigma1"], 0.0), max(v["sigma2"], 0.0),
                    v["coulomb"], max(v["static"], v["coulomb"]), v["stribeck_velocity"])


@dataclass
class FrictionIdentification:
    """What the commissioning's friction identification gave (§3.3)."""

    result: object               # FrictionResult, or None when it failed
    model: object                # Friction: identified, else the data sheet's
    mechanics: F.MechanicsFit    # the masses fitted with that friction taken out
    failed: str | None           # why the data sheet's friction was kept

    def summary(self) -> dict:
        fr = self.model
        out = {"source": "identified" if self.result is not None else
               f"data sheet (identification failed: {self.failed})",
               "coulomb_n": fr.coulomb, "static_n": fr.static,
               "stribeck_velocity_m_s": fr.stribeck_velocity, "sigma0_n_m": fr.sigma0,
               "sigma1_n_s_m": fr.sigma1, "sigma2_n_s_m": fr.sigma2}
        if self.result is not None:
            out["errors"] = dict(self.result.errors())
            out["force"] = self.result.source.describe()
        return out


def provenance(result: Commissioning, datasheet_source: str) -> dict:
    """The ``[commissioning]`` table of TABLE.toml: fit, errors, margins, provenance."""
    def digest(path):
        try:
            with open(path, "rb") as f:
                return hashlib.sha256(f.read()).hexdigest()
        except OSError:
            return ""

    s = result.summary()
    mech, hyd = result.mechanics, result.hydraulics
    fit = {"moving_mass_kg": mech.total_mass, "moving_mass_error_kg": mech.total_mass_error,
           "table_mass_kg": mech.table_mass.value,
           "valve_order": hyd.valve_order, "valve_bandwidth_hz": hyd.valve_bandwidth.value,
           "valve_bandwidth_error_hz": hyd.valve_bandwidth.error,
           "valve_damping": hyd.valve_damping.value if hyd.valve_damping else None,
           "flow_gain_m3_per_s_v": hyd.flow_gain.value,
           "flow_gain_error": hyd.flow_gain.error,
           "oil_compliance_m3_per_pa": hyd.compliance.value,
           "oil_compliance_error": hyd.compliance.error,
           "oil_column_hz": result.oil_column[0], "oil_column_damping": result.oil_column[1],
           "newton_residual": mech.residual, "continuity_residual": hyd.residual}
    if mech.specimen_mass is not None:
        fit.update(specimen_mass_kg=mech.specimen_mass.value,
                   specimen_mass_error_kg=mech.specimen_mass.error,
                   specimen_frequency_hz=mech.specimen_frequency.value,
                   specimen_frequency_error_hz=mech.specimen_frequency.error,
                   specimen_damping=mech.specimen_damping.value)
    margins = {}
    for k, d in result.designs.items():
        margins[k] = {key: v for key, v in d.as_dict().items()
                      if key != "gains" and v is not None and not isinstance(v, dict)}
    return {"backend": result.info.name,
            "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
            "datasheet": datasheet_source, "datasheet_sha256": digest(datasheet_source),
            "probe": result.config.as_dict(), "fit": fit,
            "noise": s["noise"], "levels": s["levels"], "headroom": s["headroom"],
            "margins": margins, "twin_check": twin_checks(result.designs),
            "friction": _friction_provenance(s["friction"]),
            "verification": _verification_provenance(result.verification)}


def twin_checks(designs: dict) -> dict:
    """The twin checks as TOML: one table per controller that was played on the twin."""
    return {k: d.twin_check for k, d in designs.items() if d.twin_check is not None}


def _friction_provenance(summary: dict) -> dict:
    out = {k: v for k, v in summary.items() if k != "errors"}
    if "errors" in summary:
        out["errors"] = dict(summary["errors"])
    return out


def _verification_provenance(verification: dict | None) -> dict:
    """The verification as TOML: the sines as one array per quantity."""
    out = {k: v for k, v in (verification or {}).items() if v is not None and k != "sines"}
    rows = (verification or {}).get("sines")
    if rows:
        out["sines"] = {k: [r[k] for r in rows] for k in rows[0]}
    return out



def table_opener(backend: str, plant=None, seed: int = SEED, outcomes: list | None = None):
    """``open_table`` for :func:`commission`: the simulator of ``plant`` with the given
    settings; a rig given them over the protocol where it declares that it takes them, else
    as it is (its own controller is the operator's), each outcome put in ``outcomes``
    (:func:`shaketest.commission.rig_settings.rig_opener`)."""
    from ..backends import make_backend, parse_backend_url

    if parse_backend_url(backend).kind == "sim":
        from ..backends.sim import SimBackend
        from ..plant.table import with_controller_of

        return lambda settings, controller: SimBackend(with_controller_of(plant, settings),
                                                       controller, seed)
    if outcomes is not None:
        from .rig_settings import rig_opener

        return rig_opener(lambda: make_backend(backend), outcomes)
    return lambda settings, controller: make_backend(backend)
