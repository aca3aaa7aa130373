"""Inner-loop settings on a rig whose own controller closes the loop: sent over the protocol
where the rig declares that it takes them (docs/rig-protocol.md §25), else left to the operator.

On the simulator the commissioning builds each session from the settings it needs (the
first-contact loop, the verification loop). A rig that declares ``x_settings`` is given the
same settings the same way: sent in a session of their own, confirmed by the next session's
declaration, before the session that plays with them. A rig that does not declare it runs
as its operator set it; the CLI prints the designed settings for the operator to enter.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import BackendError
from ..plant.settings import ControllerSettings

#: what became of settings meant for a rig
IN_EFFECT, REFUSED, NOT_DECLARED, NOT_OFFERED = ("in effect", "refused", "not declared",
                                                 "not offered")


@dataclass(frozen=True)
class SettingsOutcome:
    """What a rig did with one controller's settings."""

    controller: str
    id: str
    status: str  # IN_EFFECT, REFUSED, NOT_DECLARED or NOT_OFFERED
    message: str
    active_before: str | None = None  # the controller the rig ran before (None: not declared)

    @property
    def in_effect(self) -> bool:
        return self.status == IN_EFFECT

    def as_dict(self) -> dict:
        return {"controller": self.controller, "id": self.id, "status": self.status,
                "message": self.message, "active_before": self.active_before or ""}


def _declared(backend) -> dict | None:
    with backend:
        return backend.settings_capability()


def set_on_rig(backend, settings: ControllerSettings) -> SettingsOutcome:
    """Make the rig behind ``backend`` (not open) run ``settings`` from its next session, if
    it declares that it takes them; the backend is left closed.

    Raises
    ------
    BackendError
        The rig accepted the settings but its next session does not declare them (it says
        one thing and does another: nothing is played on it).
    """
    cap = _declared(backend)
    sid = settings.id
    if cap is None or not hasattr(backend, "send_settings"):
        return SettingsOutcome(settings.controller, sid, NOT_DECLARED, "the rig does not "
                               "declare that it takes settings: set them at its console")
    before = cap["active"]
    if cap["active"] == settings.controller and cap["id"] == sid:
        return SettingsOutcome(settings.controller, sid, IN_EFFECT, "already in effect", before)
    if settings.controller not in cap["controllers"]:
        return SettingsOutcome(settings.controller, sid, NOT_OFFERED, f"the rig runs "
                               f"{', '.join(cap['controllers'])} only", before)
    with backend:
        result = backend.send_settings(settings)
    if not result.accepted:
        return SettingsOutcome(settings.controller, sid, REFUSED, result.message, before)
    now = _declared(backend)
    if now is None or now["active"] != settings.controller or now["id"] != sid:
        raise BackendError(f"the rig accepted settings {sid} for {settings.controller} but "
                           f"its next session declares {now}; not playing on it")
    return SettingsOutcome(settings.controller, sid, IN_EFFECT, result.message, before)


def rig_opener(make, outcomes: list):
    """``open_table`` for :func:`shaketest.commission.run.commission` on a rig: ``make()``
    a backend, set ``settings``' ``controller`` on it where the rig takes settings, append
    the outcome to ``outcomes`` (one per session the commissioning opens, in order: the first
    contact, the friction runs, the verification) and return it."""
    def open_table(settings, controller):
        backend = make()
        outcomes.append(set_on_rig(backend, ControllerSettings.of(settings, controller)))
        return backend
    return open_table
