"""The ``[specimen]`` table of a plant file: its limits and, for a yielding specimen, its
hysteresis (``model = "bouc-wen"``, docs/theory.md §8).

Every key is checked and a wrong one refused in one line naming the file, the key and what
to write instead.
"""

from __future__ import annotations

import math
from pathlib import Path

from ..defaults import HYSTERESIS_DEFAULTS
from ..errors import PresetError
from .model import Hysteresis, Payload

MODELS = ("linear", "bouc-wen")
MAX_STOREYS = 3
#: key -> (lowest, lowest allowed, highest, highest allowed, what it is): the range of each
#: number; None = unbounded
RANGES = {
    "yield_drift": (0.0, False, None, False, "a storey drift in m"),
    "yield_force": (0.0, False, None, False, "a storey force in N"),
    "post_yield_ratio": (0.0, True, 1.0, False, "a ratio of stiffnesses, 0 <= alpha < 1"),
    "sharpness": (1.0, True, 20.0, True, "the Bouc-Wen exponent n, 1 <= n <= 20"),
    "beta_fraction": (0.0, False, 1.0, True, "beta/(beta+gamma), 0 < value <= 1"),
    "strength_degradation": (0.0, True, None, False, "delta_nu >= 0 (0: none)"),
    "stiffness_degradation": (0.0, True, None, False, "delta_eta >= 0 (0: none)"),
    "pinching": (0.0, True, 1.0, False, "zeta_s, 0 <= value < 1 (0: no pinching)"),
    "pinching_rate": (0.0, True, None, False, "p >= 0"),
    "pinching_level": (0.0, True, 1.0, True, "q, a fraction of z_u in [0, 1]"),
    "pinching_width": (0.0, False, None, False, "psi0 > 0, a fraction of the yield drift"),
    "pinching_width_growth": (0.0, True, None, False, "delta_psi >= 0"),
    "pinching_lambda": (0.0, False, None, False, "lambda > 0"),
    "storey_drift_limit": (0.0, False, None, False, "a storey drift in m"),
}
KEYS = ("model", "storeys", "limits", *RANGES)


def _number(table: dict, key: str, path: Path) -> float:
    lo, lo_ok, hi, hi_ok, what = RANGES[key]
    value = table[key]
    full = f"specimen.{key}"
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise PresetError(f"{path}: '{full}' must be a finite number ({what}), got {value!r}")
    low = value < lo or (value == lo and not lo_ok)
    high = hi is not None and (value > hi or (value == hi and not hi_ok))
    if low or high:
        raise PresetError(f"{path}: '{full}' = {value!r} is out of range: give {what}")
    return float(value)


def _storeys(table: dict, path: Path) -> int:
    if "storeys" not in table:
        raise PresetError(f"{path}: 'specimen.storeys' is required with model = \"bouc-wen\" "
                          f"(1 for an SDOF, up to {MAX_STOREYS})")
    n = table["storeys"]
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= MAX_STOREYS:
        raise PresetError(f"{path}: 'specimen.storeys' must be a whole number from 1 to "
                          f"{MAX_STOREYS}, got {n!r}")
    return n


def _yield_drift(table: dict, payload: Payload, storeys: int, path: Path) -> float:
    given = [k for k in ("yield_drift", "yield_force") if k in table]
    if len(given) != 1:
        raise PresetError(f"{path}: give exactly one of 'specimen.yield_drift' (m) and "
                          f"'specimen.yield_force' (N) with model = \"bouc-wen\""
                          + (" (both given)" if len(given) == 2 else ""))
    value = _number(table, given[0], path)
    if given[0] == "yield_drift":
        return value
    from .shear_building import uniform_storey_stiffness

    return value / uniform_storey_stiffness(payload, storeys)


def hysteresis_of(table: dict, payload: Payload, path: Path) -> Hysteresis | None:
    """The specimen's hysteresis from ``[specimen]`` (None for a linear one), checked.

    Raises
    ------
    PresetError
        An unknown key or model, a key out of its range, a missing required key, or a
        yielding specimen without an SDOF payload, naming ``path`` and the key.
    """
    unknown = sorted(set(table) - set(KEYS))
    if unknown:
        raise PresetError(f"{path}: unknown key 'specimen.{unknown[0]}' (known: "
                          f"{', '.join(KEYS)})")
    model = table.get("model", "linear")
    if model not in MODELS:
        raise PresetError(f"{path}: 'specimen.model' must be one of {MODELS}, got {model!r}")
    given = sorted(set(table) - {"model", "limits"})
    if model == "linear":
        if given:
            raise PresetError(f"{path}: 'specimen.{given[0]}' describes a yielding specimen: "
                              f"set specimen.model = \"bouc-wen\" or remove the key")
        return None
    if payload.type != "sdof":
        raise PresetError(f"{path}: 'specimen.model' = \"bouc-wen\" needs a specimen on the "
                          f"table: set payload.type = \"sdof\" (its specimen_mass, "
                          f"specimen_frequency and specimen_damping give the storeys)")
    if "post_yield_ratio" not in table:
        raise PresetError(f"{path}: 'specimen.post_yield_ratio' is required with model = "
                          f"\"bouc-wen\" (post-yield over initial stiffness, 0 <= alpha < 1)")
    storeys = _storeys(table, path)
    values = {k: _number({**HYSTERESIS_DEFAULTS, **table}, k, path)
              for k in RANGES if k not in ("yield_drift", "yield_force")}
    return Hysteresis(storeys=storeys, yield_drift=_yield_drift(table, payload, storeys, path),
                      **values)
