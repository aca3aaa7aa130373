"""The rig's declaration (``welcome``) in both directions: built from a backend's
:class:`~.interface.BackendInfo` by the rig, turned back into one by the client
(docs/rig-protocol.md, "The declaration"; several drive channels: "Multi-channel tables,
version 3")."""

from __future__ import annotations

import json
import math

import numpy as np

from ..safety.interlocks import Interlocks
from ..safety.limits import Specimen, TableLimits
from .codes import (
    MAX_QUANTITY,
    MULTI_CHANNEL_VERSION,
    PROTOCOL_VERSION,
    ErrorCode,
    ProtocolError,
)
from .interface import REQUIRED_CHANNELS, BackendInfo

#: what a drive frame's rows are in protocol 2: one axis, the displacement command
DRIVE_CHANNELS = (("displacement", "m"),)
#: units a protocol-3 drive channel may have (a displacement or an angle command)
DRIVE_UNITS = ("m", "rad")
#: fields declared once for every drive channel or, in protocol 3, once per drive channel
PER_CHANNEL = ("moving_mass", "friction_force")


def axis_channels(name: str, units: str) -> dict:
    """Response channels a protocol-3 rig must measure for drive channel ``name`` (units
    ``m`` or ``rad``): ``<name>.displacement`` and ``<name>.acceleration``."""
    return {f"{name}.displacement": units, f"{name}.acceleration": f"{units}/s^2"}


def drive_channels(info: BackendInfo) -> list[list[str]]:
    """``[name, units]`` of each drive channel: the v2 displacement for one, else each
    channel's name with the units of its measured ``<name>.displacement``."""
    if len(info.drive_channels) == 1:
        return [list(c) for c in DRIVE_CHANNELS]
    return [[n, str(info.channels.get(f"{n}.displacement", "m"))] for n in info.drive_channels]


def _number_or_list(value):
    return [float(v) for v in value] if np.ndim(value) == 1 else float(value)


def declare(info: BackendInfo, session: str, *, heartbeat_timeout: float,
            ramp_down_seconds: float, max_frame_samples: int,
            settings: dict | None = None) -> dict:
    """The ``welcome`` fields for a table that declared ``info`` (interlocks defaulting to
    :meth:`Interlocks.for_limits`). Limits, moving mass and friction per channel (tuples in
    ``info``) are sent as lists, one value per drive channel (protocol 3). The optional
    fields of section 25: ``x_piston_area`` when ``info`` has one, ``x_settings`` when the
    table takes inner-loop settings (``settings``: its controllers, the active one, its id)."""
    interlocks = info.interlocks or Interlocks.for_limits(info.limits)
    optional = {}
    if getattr(info, "piston_area", None):
        optional["x_piston_area"] = float(info.piston_area)
    if settings is not None:
        optional["x_settings"] = {"controllers": list(settings["controllers"]),
                                  "active": settings["active"], "id": settings["id"]}
    return {**optional,
        "session": session, "name": info.name, "fs": float(info.fs),
        "drive_channels": drive_channels(info),
        "response_channels": [[str(k), str(v)] for k, v in info.channels.items()],
        "limits": {k: _number_or_list(v) for k, v in info.limits.as_dict().items()},
        "moving_mass": _number_or_list(info.moving_mass),
        "friction_force": _number_or_list(info.friction_force),
        "specimen": info.specimen.as_dict() if info.specimen else None,
        "interlocks": {k: float(v) for k, v in interlocks.as_dict().items()},
        "acceleration_noise": float(info.acceleration_noise),
        "heartbeat_timeout": float(heartbeat_timeout),
        "ramp_down_seconds": float(ramp_down_seconds),
        "max_frame_samples": int(max_frame_samples),
        "provenance": json.loads(json.dumps(info.provenance, default=str)),
    }


def _refuse(url: str, why: str) -> ProtocolError:
    return ProtocolError(ErrorCode.BAD_VALUE, f"{url}: {why}")


def _per_channel_values(decl: dict) -> dict:
    """name -> value of every field that may be given per channel (limits included)."""
    return {**{f"limits.{k}": v for k, v in decl["limits"].items()},
            **{k: decl[k] for k in PER_CHANNEL}}


def _check_channels(decl: dict, url: str, version: int) -> None:
    """The drive channels and per-channel fields the negotiated ``version`` allows."""
    drive = [tuple(c) for c in decl["drive_channels"]]
    lists = {k: v for k, v in _per_channel_values(decl).items() if isinstance(v, tuple)}
    if version == PROTOCOL_VERSION:
        if tuple(drive) != DRIVE_CHANNELS:
            raise _refuse(url, f"the rig expects drive channels {decl['drive_channels']}; "
                          f"protocol {version} drives one axis, "
                          f"{list(map(list, DRIVE_CHANNELS))}")
        if lists:
            raise _refuse(url, f"'{next(iter(lists))}' is given per channel; protocol "
                          f"{version} has one value (per-channel values are protocol "
                          f"{MULTI_CHANNEL_VERSION})")
        return
    if len(drive) < 2:
        raise _refuse(url, f"protocol {version} declares several drive channels, the rig "
                      f"declares {len(drive)} (one channel is protocol {PROTOCOL_VERSION})")
    for name, units in drive:
        if units not in DRIVE_UNITS:
            raise _refuse(url, f"drive channel '{name}' in {units!r}: a drive channel is a "
                          f"displacement command in {' or '.join(DRIVE_UNITS)}")
    for key, value in lists.items():
        if len(value) != len(drive):
            raise _refuse(url, f"'{key}' has {len(value)} values for {len(drive)} drive "
                          "channels; give one per drive channel")
    if decl["specimen"] is not None:
        raise _refuse(url, "a specimen is declared for one axis (protocol "
                      f"{PROTOCOL_VERSION}); a table of several drive channels declares none")


def _required(decl: dict, version: int) -> dict:
    if version == PROTOCOL_VERSION:
        return REQUIRED_CHANNELS
    out = {}
    for name, units in decl["drive_channels"]:
        out.update(axis_channels(name, units))
    return out


def adopt(decl: dict, url: str, version: int = PROTOCOL_VERSION) -> BackendInfo:
    """The client's :class:`BackendInfo` for a validated declaration of protocol ``version``.

    Raises
    ------
    ProtocolError
        ``BAD_VALUE`` for a declaration this client cannot drive safely: a required channel
        missing (v2: ``acceleration`` and ``displacement``; v3: ``<axis>.acceleration`` and
        ``<axis>.displacement`` of each drive channel), drive channels or per-channel values
        the version does not allow (v2: one displacement axis and single values; v3: several
        channels in m or rad, lists of one value per channel, no specimen), or a specimen
        heavier than the moving mass.
    """
    _check_channels(decl, url, version)
    channels = dict(decl["response_channels"])
    for name, units in _required(decl, version).items():
        if channels.get(name) != units:
            raise _refuse(url, f"the rig declares no '{name}' channel in {units} (it has "
                          f"{channels})")
    specimen = Specimen.from_dict(decl["specimen"])
    if specimen is not None and specimen.mass >= decl["moving_mass"]:
        raise _refuse(url, f"the rig declares a {specimen.mass:g} kg specimen on a "
                      f"{decl['moving_mass']:g} kg moving mass; the specimen is part of the "
                      "moving mass")
    # what the rig says measured the data stays as declared (e.g. backend "sim" behind
    # the emulator, so stages treat it exactly as in-process); the link is under "via"
    provenance = {"backend": "rig", **decl["provenance"], "via": "rig", "url": url,
                  "protocol": version, "rig_session": decl["session"],
                  "rig_name": decl["name"]}
    drive = ("drive",) if version == PROTOCOL_VERSION else tuple(
        n for n, _ in decl["drive_channels"])
    return BackendInfo(name=f"{url} ({decl['name']})", fs=decl["fs"], channels=channels,
                       limits=TableLimits(**decl["limits"]), moving_mass=decl["moving_mass"],
                       friction_force=decl["friction_force"], provenance=provenance,
                       specimen=specimen, interlocks=Interlocks.from_dict(decl["interlocks"]),
                       acceleration_noise=decl["acceleration_noise"], drive_channels=drive,
                       piston_area=decl.get("x_piston_area"))


def trip_fields(trip) -> dict:
    """An :class:`~shaketest.safety.interlocks.InterlockTrip` as the ``trip`` object of an error; a
    non-finite measured value (a diverged loop) is sent as ±:data:`MAX_QUANTITY`."""
    value = float(trip.value)
    if not math.isfinite(value) or abs(value) > MAX_QUANTITY:
        value = math.copysign(MAX_QUANTITY, value) if not math.isnan(value) else MAX_QUANTITY
    return {"detector": str(trip.detector)[:64], "value": value,
            "limit": min(abs(float(trip.limit)), MAX_QUANTITY), "units": str(trip.units)[:64],
            "time": min(max(float(trip.time), 0.0), 3600.0)}
