"""Parameters of the simulated servo-hydraulic shaking table (paper Eqs. 4–8, section 4).

The model (docs/theory.md §1, §7 C3): linearised valve q = K_q x_v − K_c p_L, compressibility and
optional leakage C_tc, one viscous term, LuGre friction, ±u_max valve saturation, optional
valve dynamics, a rigid payload or a single-degree-of-freedom specimen, optional sensor noise and
one-sample computation delay. All values SI. No field has a default: every value comes from a
preset (:mod:`shaketest.plant.presets`), the paper's table from ``presets/paper.toml`` only.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

from ..safety.interlocks import Interlocks
from ..safety.limits import TableLimits
from ..safety.specimen import SpecimenLimits


@dataclass(frozen=True)
class Hydraulics:
    """Valve-controlled cylinder (paper section 4)."""

    bulk_modulus: float              # Pa, β_e
    piston_area: float               # m², A_p
    volume: float                    # m³, V_t (total compressed volume)
    flow_pressure_coeff: float       # m³/(Pa·s), K_c
    leakage: float                   # m³/(Pa·s), C_tc
    valve_flow_gain: float           # m³/(s·A), K_sv
    amplifier_gain: float            # A/V, K_a
    viscous_damping: float           # N·s/m, B_p
    max_voltage: float               # V, valve command saturation
    supply_pressure: float           # Pa (stall force only; the valve is linearised)

    @property
    def flow_gain(self) -> float:
        """K_q = K_sv K_a, m³/(s·V)."""
        return self.valve_flow_gain * self.amplifier_gain


@dataclass(frozen=True)
class Valve:
    """Servo-valve spool dynamics between command and flow."""

    model: str                       # ideal | first-order | second-order
    bandwidth: float                 # Hz (−3 dB for first order, natural frequency for second)
    damping: float                   # second order only


@dataclass(frozen=True)
class Friction:
    """LuGre parameters (Eqs. 1–3; docs/theory.md §2, §7 C2, C18)."""

    enabled: bool
    sigma0: float                    # N/m, bristle stiffness
    sigma1: float                    # N·s/m, bristle damping
    sigma2: float                    # N·s/m, viscous
    coulomb: float                   # N, F_c
    static: float                    # N, F_s
    stribeck_velocity: float         # m/s, v_s


@dataclass(frozen=True)
class Payload:
    """Rigid mass, or a table carrying an SDOF specimen."""

    type: str                        # rigid | sdof
    mass: float                      # kg, total moving mass when rigid (table + piston + load)
    table_mass: float                # kg, sdof: table + piston
    specimen_mass: float             # kg, sdof
    specimen_frequency: float        # Hz, sdof (fixed-base)
    specimen_damping: float          # sdof, ratio of critical

    @property
    def total_mass(self) -> float:
        return self.mass if self.type == "rigid" else self.table_mass + self.specimen_mass


@dataclass(frozen=True)
class Hysteresis:
    """A yielding, degrading specimen: a shear building of Bouc–Wen–Baber–Noori storeys with
    Foliente pinching (docs/theory.md §8), ``[specimen]`` of a plant file.

    The payload's ``specimen_mass`` (total, shared equally by the storeys),
    ``specimen_frequency`` (fixed-base first mode at small amplitude) and ``specimen_damping``
    (first mode, stiffness-proportional) give the storeys' masses, initial stiffnesses and
    dampers; these keys give what happens past yield.
    """

    storeys: int                     # 1 (an SDOF) .. 3
    yield_drift: float               # m, storey drift at the knee of the undegraded loop
    post_yield_ratio: float          # α, post-yield over initial stiffness
    sharpness: float                 # n >= 1, smoothness of the knee
    beta_fraction: float             # β/(β+γ), 0.5 unloads at the initial stiffness
    strength_degradation: float      # δν, per unit of normalised energy ε̄
    stiffness_degradation: float     # δη, per unit of ε̄
    pinching: float                  # ζs in [0, 1): 0 switches pinching off
    pinching_rate: float             # p, how fast pinching develops with ε̄
    pinching_level: float            # q, centre of the pinched zone, fraction of z_u
    pinching_width: float            # ψ0, width of the pinched zone, fraction of the yield drift
    pinching_width_growth: float     # δψ, growth of ψ per unit of ε̄
    pinching_lambda: float           # λ, couples the width to the pinching severity
    storey_drift_limit: float        # m, the storey drift the specimen is declared to take


@dataclass(frozen=True)
class Sensors:
    """Measurement noise (RMS, SI) and the controller's computation delay."""

    displacement_noise: float        # m
    velocity_noise: float            # m/s
    pressure_noise: float            # Pa
    acceleration_noise: float        # m/s²
    computation_delay: bool          # u applied one control sample late


@dataclass(frozen=True)
class Timing:
    """Rates of the simulated controller."""

    control_rate: float              # Hz
    data_rate: float                 # Hz, drive and response frames
    substeps: int                    # plant integration steps per control sample
    reference_filter: float          # Hz, pole of the 4th-order command filter (gives y*…y*''')


@dataclass(frozen=True)
class PlantParams:
    """Everything the simulator needs to know about the table."""

    name: str
    #: the sections of a preset; all required (plant/presets/*.toml), none assumed
    hydraulics: Hydraulics = field(kw_only=True)
    valve: Valve = field(kw_only=True)
    friction: Friction = field(kw_only=True)
    payload: Payload = field(kw_only=True)
    sensors: Sensors = field(kw_only=True)
    timing: Timing = field(kw_only=True)
    #: the table's envelope; required (a preset's ``[limits]``), never assumed
    limits: TableLimits = field(kw_only=True)
    #: what the controllers believe (their own model); defaults to the plant itself
    model_friction: Friction | None = None
    model_mass: float | None = None
    #: valve lag the controllers cancel with a lead–lag, s (0 = none)
    model_valve_lag: float = 0.0
    #: the valve the controllers are told of (``[controller_model.valve]``), cancelled by their
    #: lead (plant/valve_lead.py); None = only ``model_valve_lag``
    model_valve: Valve | None = None
    #: the hydraulics, payload and sensors the controllers are told of
    #: (``[controller_model.hydraulics]``, ``.payload``, ``.sensors``); None = the plant's own
    model_hydraulics: Hydraulics | None = None
    model_payload: Payload | None = None
    model_sensors: Sensors | None = None
    #: tuned gains of each inner-loop controller, by name (pid, backstepping, tvc)
    gains: dict = field(default_factory=dict)
    source: str = ""
    #: detector thresholds (the preset's ``[interlocks]`` over the defaults for ``limits``)
    interlocks: Interlocks | None = None
    #: what the specimen may take (``[specimen.limits]``); None = the documented defaults
    specimen_limits: SpecimenLimits | None = None
    #: the specimen yields and degrades (``[specimen] model = "bouc-wen"``); None = linear
    hysteresis: Hysteresis | None = None

    @property
    def interlock_thresholds(self) -> Interlocks:
        """The declared interlocks, else the documented defaults for the limits (safety.md)."""
        return self.interlocks if self.interlocks is not None else Interlocks.for_limits(
            self.limits)

    @property
    def controller_friction(self) -> Friction:
        return self.model_friction if self.model_friction is not None else self.friction

    @property
    def controller_hydraulics(self) -> Hydraulics:
        """The hydraulics the controllers compute with (their model, else the plant's)."""
        return self.model_hydraulics if self.model_hydraulics is not None else self.hydraulics

    @property
    def controller_payload(self) -> Payload:
        """The payload (and specimen) the controllers are told of, else the plant's."""
        return self.model_payload if self.model_payload is not None else self.payload

    @property
    def controller_sensors(self) -> Sensors:
        """The sensor noise the controllers' design assumes, else the plant's."""
        return self.model_sensors if self.model_sensors is not None else self.sensors

    @property
    def controller_mass(self) -> float:
        """``controller_model.mass``, else the model payload's total mass, else the plant's."""
        if self.model_mass is not None:
            return self.model_mass
        return self.controller_payload.total_mass

    def controller_k_coefficients(self) -> dict:
        """k1..k6 of Eq. 8 as the controllers know them: their hydraulics and their mass."""
        return self.k_coefficients(mass=self.controller_mass,
                                   hydraulics=self.controller_hydraulics)

    def k_coefficients(self, mass: float | None = None,
                       hydraulics: Hydraulics | None = None) -> dict:
        """k1..k6 of Eq. 8 (k5 includes leakage C_tc), of the plant's hydraulics and moving
        mass unless ``hydraulics`` (a model's) and ``mass`` (kg) are given."""
        h = self.hydraulics if hydraulics is None else hydraulics
        m = self.payload.total_mass if mass is None else mass
        c = 4.0 * h.bulk_modulus / h.volume
        return {"k1": 0.0 - h.viscous_damping / m, "k2": h.piston_area / m, "k3": -1.0 / m,
                "k4": -c * h.piston_area, "k5": -c * (h.flow_pressure_coeff + h.leakage),
                "k6": c * h.flow_gain}

    def derived(self) -> dict:
        """Derived physical quantities, SI (see :meth:`derived_table` for units)."""
        return {k: v for k, (v, _) in self.derived_table().items()}

    def derived_table(self) -> dict:
        h, m = self.hydraulics, self.payload.total_mass
        k = self.k_coefficients()
        omega_h = math.sqrt(4 * h.bulk_modulus * h.piston_area**2 / (h.volume * m))
        kce = h.flow_pressure_coeff + h.leakage
        zeta_h = kce / h.piston_area * math.sqrt(h.bulk_modulus * m / h.volume)
        units = {"k1": "1/s", "k2": "m²/kg", "k3": "1/kg", "k4": "Pa/m", "k5": "1/s",
                 "k6": "Pa/(s·V)"}
        out = {name: (value, units[name]) for name, value in k.items()}
        out["oil-column frequency"] = (omega_h / (2 * math.pi), "Hz")
        out["oil-column damping ratio"] = (zeta_h, "-")
        out["max velocity at u_max"] = (h.flow_gain * h.max_voltage / h.piston_area, "m/s")
        out["stall force at supply pressure"] = (h.piston_area * h.supply_pressure, "N")
        out["moving mass"] = (m, "kg")
        return out

    def as_dict(self) -> dict:
        """Plain dict for provenance in artifacts."""
        return asdict(self)
