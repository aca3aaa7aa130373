"""An inner loop's settings as data: what a commissioning designed for one controller, in the
form a rig takes them over the protocol (docs/rig-protocol.md §25), and applied to a table.

The settings of ``controller`` are two tables of a plant file: its ``[controllers.NAME]``
gains and the ``[controller_model]`` the controllers compute with (docs/commissioning.md §0,
§7), with the plant file's key names and SI units. :func:`with_settings` checks them by the
plant file's own rules, so a table takes exactly what ``--table TABLE.toml`` would give it.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

from .model import PlantParams
from .presets import PresetError, plant_from_raw
from .table import with_controller_of

#: hex digits of a settings id
SETTINGS_ID_HEX = 16
#: the truth's sections a plant file states (the rest of a settings plant is the truth's)
TRUTH_SECTIONS = ("hydraulics", "valve", "friction", "payload", "sensors", "timing")


@dataclass(frozen=True)
class ControllerSettings:
    """One controller's gains and the model it computes with.

    Parameters
    ----------
    controller : str
        A registered controller's name (``pid``, ``tvc``, ``backstepping``).
    gains : dict
        Its ``[controllers.NAME]`` table: gain name → number or bool (SI, the units of
        :mod:`shaketest.control`'s gains dataclasses).
    model : dict
        The ``[controller_model]`` table: ``valve_lag`` (s), ``mass`` (kg), and the sections
        ``valve``, ``hydraulics``, ``payload``, ``sensors``, ``friction`` (plant-file keys).
    """

    controller: str
    gains: dict
    model: dict

    @classmethod
    def of(cls, plant: PlantParams, controller: str) -> ControllerSettings:
        """The settings ``plant``'s ``controller`` runs with (a commissioned twin's: the
        designed gains and the fitted model)."""
        asdict = dataclasses.asdict
        model = {"valve_lag": float(plant.model_valve_lag),
                 "hydraulics": asdict(plant.controller_hydraulics),
                 "payload": asdict(plant.controller_payload),
                 "sensors": asdict(plant.controller_sensors),
                 "friction": asdict(plant.controller_friction)}
        if plant.model_valve is not None:
            model["valve"] = asdict(plant.model_valve)
        if plant.model_mass is not None:
            model["mass"] = float(plant.model_mass)
        gains = {k: v for k, v in asdict(plant.gains[controller]).items()}
        return cls(controller, gains, model)

    @property
    def id(self) -> str:
        """First 16 hex digits of the SHA-256 of their canonical JSON (keys sorted, no spaces):
        the ``id`` a rig echoes in its next declaration (docs/rig-protocol.md §25)."""
        text = json.dumps(self.as_dict(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()[:SETTINGS_ID_HEX]

    def as_dict(self) -> dict:
        return {"controller": self.controller, "gains": dict(self.gains),
                "model": {k: dict(v) if isinstance(v, dict) else v
                          for k, v in self.model.items()}}


def with_settings(truth: PlantParams, settings: ControllerSettings,
                  where: str = "settings") -> PlantParams:
    """``truth`` whose ``settings.controller`` runs with ``settings`` (the other controllers
    keep ``truth``'s gains).

    Raises
    ------
    PresetError
        An unknown controller, gain or model key, or a value the plant file would refuse,
        named as ``where: ...``.
    """
    asdict = dataclasses.asdict
    raw = {name: asdict(getattr(truth, name)) for name in TRUTH_SECTIONS}
    raw["limits"] = truth.limits.as_dict()
    raw["controllers"] = {settings.controller: dict(settings.gains)}
    raw["controller_model"] = {k: dict(v) if isinstance(v, dict) else v
                               for k, v in settings.model.items()}
    knower = plant_from_raw(raw, Path(where))
    if settings.controller not in knower.gains:  # plant_from_raw refuses it first
        raise PresetError(f"{where}: unknown controller '{settings.controller}'")
    knower = dataclasses.replace(knower, gains={**truth.gains, settings.controller:
                                                knower.gains[settings.controller]})
    return with_controller_of(truth, knower, name=truth.name)
