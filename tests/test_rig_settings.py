"""Inner-loop settings over the rig protocol and the declared piston area (docs/rig-protocol.md
§25): declared, sent, checked, refused, in effect from the next session; a rig without the
capability is the rig it was, for new clients and old."""

import dataclasses
import re

import numpy as np
import pytest
from fake_backend import FakeBackend, smooth_drive
from rig_helpers import client, running_emulator

from shaketest.backends import schema
from shaketest.backends.codes import ErrorCode, MsgType, ProtocolError
from shaketest.backends.protocol import decode, encode
from shaketest.backends.sim import SimBackend
from shaketest.commission.rig_settings import IN_EFFECT, NOT_DECLARED, REFUSED, set_on_rig
from shaketest.control import registry
from shaketest.errors import BackendError
from shaketest.plant.presets import load_preset
from shaketest.plant.settings import ControllerSettings
from shaketest.plant.table import with_controller_of

#: a simulated table's first frame may compile its kernel on a loaded machine: bounds on the
#: rig's play and the client's wait well above that (nothing here is timed)
SLOW = {"ramp_down_seconds": 60.0}
PATIENT = 60.0


def designed(plant="lab"):
    """Settings unlike the rig's own: backstepping's λ² halved, a known valve to cancel."""
    p = load_preset(plant)
    gains = dataclasses.replace(p.gains["backstepping"], lambda2=0.5 * p.gains[
        "backstepping"].lambda2)
    knower = dataclasses.replace(p, gains={**p.gains, "backstepping": gains},
                                 model_valve=p.valve, model_valve_lag=0.0)
    return knower, ControllerSettings.of(knower, "backstepping")


def test_a_settings_message_round_trips_and_bad_values_are_refused():
    _, s = designed()
    fields = {"id": s.id, **s.as_dict()}
    msg = decode(encode(MsgType.SETTINGS, fields))
    assert msg.fields["gains"] == s.gains and msg.fields["model"]["hydraulics"] == s.model[
        "hydraulics"]
    for bad in ({"gains": {"kp": [1.0]}}, {"gains": {}}, {"gains": {"../x": 1.0}},
                {"model": {"hydraulics": {"volume": 2e9}}},
                {"model": {"a": {"b": {"c": 1.0}}}}):
        with pytest.raises(ProtocolError) as err:
            encode(MsgType.SETTINGS, {**fields, **bad})
        assert err.value.code is ErrorCode.BAD_VALUE


def test_the_sim_rig_declares_its_piston_area_and_settings_and_runs_them_next_session():
    plant = load_preset("lab")
    knower, settings = designed()
    with running_emulator(SimBackend(plant, "backstepping", 0), **SLOW) as emu:
        rig = client(emu, timeout=PATIENT)
        with rig:
            cap = rig.settings_capability()
            assert rig.info.piston_area == plant.controller_hydraulics.piston_area
            assert cap == {"controllers": list(registry.names()),
                           "active": "backstepping", "id": ""}
            result = rig.send_settings(settings)
            assert result.accepted and result.id == settings.id
            # the session goes on with the loop it declared
            assert emu.backend.plant.gains["backstepping"] == plant.gains["backstepping"]
            rig.play(np.zeros(50))
        with rig:
            assert rig.settings_capability()["id"] == settings.id
        # the table now runs what the same simulated table with those settings runs
        same = SimBackend(with_controller_of(plant, knower), "backstepping", 0)
        assert np.array_equal(emu.backend._cp, same._cp)
        assert np.array_equal(emu.backend._pp, same._pp)
        assert emu.backend.plant.hydraulics == plant.hydraulics  # the truth is untouched


def test_settings_the_rig_will_not_take_are_refused_and_the_session_goes_on():
    with running_emulator(SimBackend("lab", "backstepping", 0), **SLOW) as emu:
        _, good = designed()
        unknown = dataclasses.replace(good, gains={**good.gains, "kx": 1.0})
        negative = dataclasses.replace(good, model={**good.model, "hydraulics": {
            **good.model["hydraulics"], "volume": -1.0}})
        rig = client(emu, timeout=PATIENT)
        with rig:
            for bad, why in ((unknown, "kx"), (negative, "volume")):
                result = rig.send_settings(bad)
                assert not result.accepted and why in result.message
            frame = smooth_drive(0.2, 1e-4).data
            assert rig.play(frame).channels["acceleration"].size == frame.size
            with pytest.raises(BackendError, match=re.escape(
                    f"runs {', '.join(registry.names())}")):
                rig.send_settings(dataclasses.replace(good, controller="fuzzy"))
        assert emu.settings_id == "" and emu.backend.controller == "backstepping"


def test_a_rig_without_the_capability_is_told_nothing_and_the_settings_are_left_printed():
    _, settings = designed()
    with running_emulator(FakeBackend()) as emu:
        rig = client(emu)
        with rig:
            assert rig.settings_capability() is None and rig.info.piston_area is None
            assert "x_settings" not in rig.declaration
            with pytest.raises(BackendError, match="does not declare"):
                rig.send_settings(settings)
            rig.play(np.zeros(10))  # nothing was sent: the session is as before
        outcome = set_on_rig(client(emu), settings)
        assert outcome.status == NOT_DECLARED and emu.frames_played == 1


def test_an_older_client_that_ignores_x_fields_reads_the_new_declaration(monkeypatch):
    with running_emulator(SimBackend("lab", "backstepping", 0)) as emu:
        rig = client(emu)
        with rig:
            decl = {k: v for k, v in rig.declaration.items()}
    assert {"x_piston_area", "x_settings"} <= set(decl)
    raw = {**decl, "drive_channels": [list(c) for c in decl["drive_channels"]],
           "response_channels": [list(c) for c in decl["response_channels"]]}
    monkeypatch.delitem(schema.OPTIONAL, MsgType.WELCOME)  # a client from before §25
    old = schema.validate_fields(MsgType.WELCOME, raw)
    assert "x_settings" not in old and old["fs"] == decl["fs"]


def test_set_on_rig_sends_confirms_and_reports_a_refusal():
    _, settings = designed()
    with running_emulator(SimBackend("lab", "backstepping", 0)) as emu:
        first = set_on_rig(client(emu), settings)
        assert first.status == IN_EFFECT and first.active_before == "backstepping"
        assert set_on_rig(client(emu), settings).message == "already in effect"
        bad = dataclasses.replace(settings, gains={**settings.gains, "lambda2": -1.0})
        refused = set_on_rig(client(emu), bad)
        assert refused.status == REFUSED and "lambda2" in refused.message
        assert emu.settings_id == settings.id  # what was in effect stays


def test_commission_over_the_protocol_sets_the_rig_and_fits_what_the_simulator_fits(
        tmp_path, monkeypatch, capsys):
    """`commission --backend rig://` against `rig serve`: the first-contact loop, the
    verification loop and the designed settings are sent, each in effect in the next session;
    every number measured through the rig is bit for bit the in-process commissioning's."""
    import json

    from cli_helpers import run_cli
    from rig_helpers import TOKEN
    from serve_helpers import Rig

    from shaketest.backends.auth import TOKEN_ENV

    rig = Rig(tmp_path, plant="lab-specimen-heavy")
    try:
        monkeypatch.setenv(TOKEN_ENV, TOKEN.decode())
        table = tmp_path / "TABLE.toml"
        code, out, err = run_cli(["commission", "--backend", f"rig://127.0.0.1:{rig.port}",
                                  "--datasheet", "lab", "-o", table, "--json"], capsys)
        assert code == 0, err
        over_rig = json.loads(out)
        with client(("127.0.0.1", rig.port), timeout=5.0) as after:
            declared = after.settings_capability()
    finally:
        rig.stop()
    steps = over_rig["rig_settings"]
    # the first contact, the friction runs, the verification (FRF, sines), the design
    assert [s["controller"] for s in steps.values()] == ["tvc", "pid", "backstepping",
                                                         "backstepping", "backstepping"]
    assert all(s["status"] == IN_EFFECT for s in steps.values())
    assert steps["session_1"]["active_before"] == "backstepping"
    assert declared == {"controllers": list(registry.names()),
                        "active": "backstepping", "id": steps["designed"]["id"]}
    assert steps["designed"]["id"] == ControllerSettings.of(load_preset(str(table)),
                                                            "backstepping").id
    assert "[commissioning.rig_settings.designed]" in table.read_text()
    code, out, err = run_cli(["commission", "--plant", "lab-specimen-heavy", "--datasheet",
                              "lab", "-o", tmp_path / "SIM.toml", "--json"], capsys)
    assert code == 0, err
    in_process = json.loads(out)
    for key in ("valve", "oil_column", "moving_mass_kg", "specimen", "noise", "margins",
                "verification"):
        assert over_rig[key] == in_process[key], key
