"""A second client, written from docs/rig-protocol.md alone (tests/spec_client.py), runs a session
against `shaketest rig serve`: handshake, declaration, frames checked by its own limit check,
a refusal, a ramp-down and `bye`; what it measures is bit for bit what the simulated table gives
in the process, and its limit check agrees with shaketest's."""

import numpy as np
import pytest
from rig_helpers import TOKEN
from serve_helpers import ANSWER, Rig
from spec_client import RigRefused, SpecClient, limit_check

from shaketest.backends import make_backend
from shaketest.plant.paper import paper_limits, paper_moving_mass
from shaketest.safety.limits import drive_exceedances
from shaketest.signals.trace import Trace

FS = 1000.0
LIMITS = paper_limits()
DECLARED = {"stroke": LIMITS.stroke, "velocity": LIMITS.velocity,
            "acceleration": LIMITS.acceleration, "force": LIMITS.force}


def _tapered_sine(seconds: float, hz: float, amplitude: float) -> np.ndarray:
    t = np.arange(int(seconds * FS)) / FS
    taper = np.sin(np.pi * t / seconds) ** 2
    return amplitude * taper * np.sin(2 * np.pi * hz * t)


def _drives():
    t = np.arange(2000) / FS
    zigzag = 0.004 * (-1.0) ** np.arange(400)  # Nyquist: refused for velocity, acceleration
    return {
        "a 5 Hz sine at 90 % of the stroke": (_tapered_sine(2.0, 5.0, 0.045), ()),
        "a 150 Hz sine over the acceleration limit": (_tapered_sine(1.0, 150.0, 0.0008), ()),
        "a Nyquist zigzag": (zigzag, ()),
        "a step from rest": (np.full(200, 0.002), np.zeros(64)),
        "a frame joined to held commands": (0.01 + 0.002 * np.sin(2 * np.pi * 3 * t),
                                            np.full(64, 0.01)),
    }


@pytest.mark.parametrize("name", list(_drives()))
def test_the_spec_clients_limit_check_agrees_with_shaketests(name):
    x, held = _drives()[name]
    mine = limit_check(x, FS, DECLARED, paper_moving_mass(), 0.0, held)
    theirs = drive_exceedances(Trace(x, FS, "m", "drive"), LIMITS, paper_moving_mass(), 0.0,
                               held=held if len(held) else ())
    assert set(mine) == {e.quantity for e in theirs}, (mine, theirs)
    for e in theirs:  # where a limit is exceeded both looked finely: the same peak and time
        assert mine[e.quantity][0] == pytest.approx(e.peak, rel=1e-9)
        assert mine[e.quantity][1] == pytest.approx(e.time, abs=1e-9)


def test_the_spec_client_runs_a_session_against_rig_serve(tmp_path):
    rig = Rig(tmp_path, plant="paper")
    try:
        spec = SpecClient("127.0.0.1", rig.port, TOKEN, timeout=ANSWER)
        decl = spec.open()
        assert decl["fs"] == FS and decl["limits"]["stroke"] == LIMITS.stroke
        drive = _tapered_sine(3.0, 5.0, 0.005)
        frames = [drive[:1500], drive[1500:]]
        responses = [spec.play(f) for f in frames]
        too_fast = _tapered_sine(0.2, 150.0, 0.002)
        with pytest.raises(ValueError, match="client's own limit check"):
            spec.play(too_fast)  # refused before it is sent
        with pytest.raises(RigRefused) as refused:
            spec.play(too_fast, checked=False)  # sent anyway: the rig refuses it too
        assert refused.value.code == 9 and refused.value.fatal is False and refused.value.sealed
        assert spec.play(np.zeros(100)).shape[1] == 100  # seq 3: the refused one used none
        assert spec.ramp_down() == 3
        assert spec.bye() == 3
    finally:
        rig.stop()
    assert rig.proc.returncode == 0

    table = make_backend("sim", plant="paper", controller="backstepping",
                         seed=0)  # the table `rig serve` serves
    table.open()
    try:
        names = [n for n, _ in decl["response_channels"]]
        for frame, rows in zip(frames, responses, strict=True):
            local = table.play(frame)
            for name, row in zip(names, rows, strict=True):
                assert np.array_equal(row, local.channels[name]), name
    finally:
        table.close()
