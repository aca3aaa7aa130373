"""A table's controller settings carried from one plant to another (``--table TABLE.toml``).

A plant file holds two things: the table as it is (``[hydraulics]``, ``[valve]``, ... the truth
the simulator plays) and what the controllers know and do (``[controllers.*]`` and
``[controller_model]``). A commissioned ``TABLE.toml`` (docs/commissioning.md) is a plant file
whose truth is the fitted model. :func:`with_controller_of` gives a plant the controllers of
another, so the same simulated table can be run with the settings a commissioning designed;
the spec ``PLANT@TABLE.toml`` (:func:`split_spec`) names that combination wherever a plant name
goes (``--plant`` with ``--table``, a campaign's ``table`` key).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from .model import PlantParams

#: separates a plant from the table whose controller settings it runs with
TABLE_SEPARATOR = "@"


def controller_view(plant: PlantParams) -> dict:
    """Everything the controllers of ``plant`` know and use, as PlantParams fields."""
    return {"gains": dict(plant.gains), "model_hydraulics": plant.controller_hydraulics,
            "model_payload": plant.controller_payload,
            "model_sensors": plant.controller_sensors,
            "model_friction": plant.controller_friction, "model_mass": plant.controller_mass,
            "model_valve": plant.model_valve, "model_valve_lag": plant.model_valve_lag}


def with_controller_of(truth: PlantParams, knower: PlantParams,
                       name: str | None = None) -> PlantParams:
    """``truth`` played with the controllers of ``knower``: its gains and every quantity of
    its controller model (stated explicitly, so nothing of the truth leaks into them)."""
    return dataclasses.replace(truth, **controller_view(knower),
                               name=name or f"{truth.name}{TABLE_SEPARATOR}{knower.name}")


def join_spec(plant: str, table: str | None) -> str:
    """The plant spec that runs ``plant`` with the controllers of ``table`` (None: unchanged)."""
    return plant if table is None else f"{plant}{TABLE_SEPARATOR}{table}"


def split_spec(spec: str) -> tuple[str, str | None]:
    """(plant, table or None) of a spec from :func:`join_spec`: split at the last separator
    followed by a ``.toml`` path, so a path that merely contains one is left whole."""
    head, sep, tail = str(spec).rpartition(TABLE_SEPARATOR)
    if sep and head and tail.endswith(".toml"):
        return head, tail
    return str(spec), None


def knowledge_of(plant: PlantParams) -> PlantParams:
    """What the controllers of ``plant`` know, as a plant of its own (a data sheet): its
    controller model in place of its truth. A preset without ``[controller_model]`` knows its
    truth; one with it knows only what it states."""
    from .model import Valve

    valve = plant.model_valve
    if valve is None:
        tau = plant.model_valve_lag
        valve = (Valve("first-order", 1.0 / (2 * 3.141592653589793 * tau), 1.0) if tau > 0
                 else Valve("ideal", plant.valve.bandwidth, plant.valve.damping))
    payload = plant.controller_payload
    if plant.model_mass is not None and payload.type == "rigid":
        payload = dataclasses.replace(payload, mass=plant.model_mass)
    return dataclasses.replace(plant, hydraulics=plant.controller_hydraulics, valve=valve,
                               payload=payload, sensors=plant.controller_sensors,
                               friction=plant.controller_friction, model_hydraulics=None,
                               model_payload=None, model_sensors=None, model_friction=None,
                               model_mass=None, name=f"{plant.name} (data sheet)")


@dataclass(frozen=True)
class NotDesigned:
    """A controller that a commissioned TABLE.toml marks not designed
    (``[commissioning.margins.NAME] met = false``, docs/commissioning.md §6, §6.3)."""

    table: str                # the TABLE.toml
    controller: str
    limiting: str             # the part of the table the commissioning names
    designed: tuple           # the controllers the same file marks designed

    def message(self, override: str) -> str:
        """One line: the file, the controller, the limiting part and the two fixes."""
        other = (f"run a controller designed there ({' or '.join(self.designed)})"
                 if self.designed else "no controller is designed there")
        return (f"{self.table}: [commissioning.margins.{self.controller}] marks "
                f"{self.controller} not designed (limiting: {self.limiting}); {other}, or "
                f"play its gains anyway with {override}")


def commissioned_file(spec: str) -> str | None:
    """The TABLE.toml whose controllers ``spec`` runs with: the table of ``PLANT@TABLE.toml``,
    or a plant file that is itself a commissioned table (its twin); else None."""
    plant, table = split_spec(str(spec))
    return table if table is not None else (plant if plant.endswith(".toml") else None)


def not_designed(spec: str, controller: str) -> NotDesigned | None:
    """What refuses ``controller`` on ``spec``, or None (designed, or not commissioned)."""
    import tomllib

    path = commissioned_file(spec)
    if path is None:
        return None
    try:
        with open(path, "rb") as f:
            margins = tomllib.load(f).get("commissioning", {}).get("margins", {})
    except (OSError, tomllib.TOMLDecodeError):
        return None  # the plant's own loader names an unreadable file
    verdict = margins.get(controller) if isinstance(margins, dict) else None
    if not isinstance(verdict, dict) or verdict.get("met", True) is not False:
        return None
    designed = tuple(k for k, v in margins.items()
                     if isinstance(v, dict) and v.get("met") is True)
    return NotDesigned(str(path), controller, str(verdict.get("limiting") or "unknown"),
                       designed)


def refuse_not_designed(spec: str, controller: str, allow: bool = False,
                        override: str = "--allow-undesigned") -> None:
    """Raise InputError when ``spec``'s TABLE.toml marks ``controller`` not designed and
    ``allow`` is False; ``override`` names the flag or key that allows it."""
    from ..errors import InputError

    found = None if allow else not_designed(spec, controller)
    if found is not None:
        raise InputError(found.message(override))
