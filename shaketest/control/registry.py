"""Every inner-loop controller, in one place: what the kernel, presets, CLI and campaigns use.

A controller is one module in ``control/`` plus one :class:`Controller` entry here (or one
:func:`register` call). The entry names the module and the objects in it; nothing else in
shaketest lists controllers (docs/control-design.md §7):

* the simulation kernel calls ``step`` (the uniform signature of :mod:`.step`);
* ``SimBackend`` packs ``parameter_vector(gains, plant)`` and sizes the state by ``state_size``;
* a plant preset's ``[controllers.<name>]`` table fills the ``gains`` dataclass;
* ``plant.linear`` evaluates ``linear_law`` for the analytic friction-free FRF and margins;
* ``--controller`` and a campaign's ``controller`` key accept :func:`names`.

The entries hold dotted names, not the objects, so that listing controllers (the CLI's help)
imports neither numba nor numpy; :meth:`Controller.code` imports the module when the
controller is used.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from functools import cache
from typing import Any

from ..errors import InputError


@dataclass(frozen=True)
class ControllerCode:
    """The objects of a :class:`Controller`, imported."""

    gains: type
    parameter_vector: Any
    step: Any
    state_size: int
    linear_law: Any
    #: slots of ``cs`` recorded as ``observer_z0``, ``observer_z1`` ((-1, -1): none)
    observer_slots: tuple = (-1, -1)


@dataclass(frozen=True)
class Controller:
    """One inner-loop controller.

    Parameters
    ----------
    name : str
        The ``--controller`` value, the campaign ``controller`` value and the preset table
        ``[controllers.<name>]``.
    help : str
        One line for the CLI's help.
    module : str
        Dotted module holding the objects named below.
    gains : str
        Frozen dataclass of the gains (its fields are the preset table's keys).
    step : str
        numba ``@njit`` step function with the signature of :mod:`shaketest.control.step`.
    parameter_vector : str
        ``(gains, plant) -> ndarray``: the ``cp`` the step reads.
    state_size : str
        Integer: length of the controller state ``cs`` the step advances.
    linear_law : str or None
        ``"module:function"`` of the friction-free law on phasors
        ``(plant, gains, meas, u_prev, r, s) -> U`` (see ``plant.linear.control_law``), or None
        if the controller has no analytic FRF.
    observers : (str, str) or ()
        Names of the module's integer constants giving the slots of ``cs`` recorded as
        ``observer_z0``, ``observer_z1`` (the LuGre observers' ẑ0, ẑ1, m); () for none.
    may_be_zero : tuple of str
        Gain keys a preset may set to 0 (every other numeric key must be > 0).
    source_file, source_sha256 : str or None
        A law loaded from a user's file or an installed package (:mod:`.law_file`): the file
        and the SHA-256 of its bytes, recorded in the artifacts' provenance; None when shipped.
    """

    name: str
    help: str
    module: str
    gains: str
    step: str
    parameter_vector: str = "parameter_vector"
    state_size: str = "STATE_SIZE"
    linear_law: str | None = None
    observers: tuple = ()
    may_be_zero: tuple = ()
    source_file: str | None = None
    source_sha256: str | None = None

    def provenance(self) -> dict:
        """``controller_file`` and ``controller_sha256`` of a law from a file; {} if shipped
        (the shipped laws' artifacts keep the keys they always had)."""
        if self.source_file is None:
            return {}
        return {"controller_file": self.source_file, "controller_sha256": self.source_sha256}

    def code(self) -> ControllerCode:
        """Import the controller's module and return its objects."""
        return _load(self)


@cache
def _load(c: Controller) -> ControllerCode:
    mod = importlib.import_module(c.module)
    law = None
    if c.linear_law is not None:
        law_module, _, law_name = c.linear_law.partition(":")
        law = getattr(importlib.import_module(law_module), law_name)
    return ControllerCode(gains=getattr(mod, c.gains),
                          parameter_vector=getattr(mod, c.parameter_vector),
                          step=getattr(mod, c.step), state_size=int(getattr(mod, c.state_size)),
                          linear_law=law,
                          observer_slots=tuple(int(getattr(mod, o)) for o in c.observers)
                          or (-1, -1))


_LAWS = "shaketest.control.linear_laws"
_REGISTRY: dict[str, Controller] = {}


def register(controller: Controller) -> Controller:
    """Add ``controller`` (its name must be new); returns it."""
    if controller.name in _REGISTRY:
        raise ValueError(f"controller {controller.name!r} is already registered")
    _REGISTRY[controller.name] = controller
    return controller


def unregister(name: str) -> None:
    """Remove a controller added by :func:`register` (tests use it to clean up)."""
    _REGISTRY.pop(name, None)


def names() -> tuple[str, ...]:
    """Registered controller names, in registration order."""
    return tuple(_REGISTRY)


def choices_text() -> str:
    """``"pid, backstepping or tvc"``: the names for a help text or an error message."""
    n = names()
    return n[0] if len(n) == 1 else f"{', '.join(n[:-1])} or {n[-1]}"


def get(name: str, option: str = "--controller") -> Controller:
    """The entry of ``name``.

    Raises
    ------
    InputError
        If no controller of that name is registered, naming the option and the choices.
    """
    try:
        return _REGISTRY[name]
    except (KeyError, TypeError):
        raise InputError(f"{option} {name}: unknown controller (choose {choices_text()})"
                         ) from None


def all_controllers() -> tuple[Controller, ...]:
    return tuple(_REGISTRY.values())


def shipped() -> tuple[Controller, ...]:
    """The controllers of the package itself (not loaded from a user's file)."""
    return tuple(c for c in _REGISTRY.values() if c.source_file is None)


register(Controller(
    name="pid", help="PID displacement loop, no friction compensation",
    module="shaketest.control.pid", gains="PIDGains", step="pid_kernel_step",
    linear_law=f"{_LAWS}:pid_law", may_be_zero=("ki", "kd")))
register(Controller(
    name="backstepping", help="backstepping integral control with LuGre observers",
    module="shaketest.control.backstepping", gains="BacksteppingGains",
    step="backstepping_step", linear_law=f"{_LAWS}:backstepping_law", observers=("ZH0", "ZH1")))
register(Controller(
    name="tvc", help="three-variable control (displacement, velocity, acceleration)",
    module="shaketest.control.tvc", gains="TVCGains", step="tvc_kernel_step",
    linear_law=f"{_LAWS}:tvc_law", may_be_zero=("kd", "kv", "ka")))
