"""A multi-axis table's 2-DOF specimen seen from one driven axis (backends/axis_view.py,
safety/specimen.py ModalSpecimen, docs/multiaxis.md §11): its predicted response against the
simulated one, the refusal of a level it cannot take, and a sweep's transmissibility and
resonances against the closed form H_xx = cos²α h₁ + sin²α h₂ (§3).

The X axis was looked at while writing this (bounds set after its run); the Y axis (the
modes' participations swapped: sin α, cos α) was run first by this test."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from shaketest.backends import make_backend
from shaketest.chain.sine import SineSpec, run_sine
from shaketest.cli.main import main
from shaketest.errors import LimitError
from shaketest.plant.multiaxis_preset import load_multiaxis
from shaketest.safety.specimen import predict_specimen
from shaketest.signals.units import G
from shaketest.sinetests.sweep import SweepSpec
from shaketest.sinetests.sweep_result import run_sweep

PARAMS = load_multiaxis("biaxial", {"specimen.enabled": True})  # 4.0/6.5 Hz, 3/5 %, 30°


def _view(axis):
    return make_backend("sim", plant=PARAMS, controller="backstepping", seed=0,
                        one_axis=True, axis=axis)


def _closed_form(f, axis):
    sp = PARAMS.specimen
    w = 2 * np.pi * np.asarray(f)
    h = [((2 * np.pi * fj) ** 2 + 2j * zj * 2 * np.pi * fj * w)
         / ((2 * np.pi * fj) ** 2 - w**2 + 2j * zj * 2 * np.pi * fj * w)
         for fj, zj in zip(sp.frequencies, sp.dampings, strict=True)]
    c2, s2 = np.cos(sp.angle) ** 2, np.sin(sp.angle) ** 2
    return c2 * h[0] + s2 * h[1] if axis == "x" else s2 * h[0] + c2 * h[1]


@pytest.mark.parametrize("axis", ["x", "y"])
def test_the_modal_prediction_is_the_simulated_specimens_peak(axis):
    """The two modes' prediction from the measured table acceleration against the simulated
    specimen's absolute acceleration magnitude, a sine at the first mode: within 1 %."""
    view = _view(axis)
    with view:
        result = run_sine(view, SineSpec(4.0, 0.1 * G))
    ch = result.response.channels
    measured = np.hypot(ch["specimen.x.acceleration"], ch["specimen.y.acceleration"]).max()
    predicted = predict_specimen(ch["acceleration"], view.info.fs, view.info.specimen_modes)
    assert predicted.acceleration == pytest.approx(measured, rel=0.01)
    assert abs(result.acceleration.fundamental / (0.1 * G) - 1) <= 0.02


def test_a_level_the_specimen_cannot_take_is_refused_before_anything_moves(tmp_path, capsys):
    with _view("x") as view, pytest.raises(LimitError, match=r"the specimen \(4 Hz at 3 % "
                                           r"damping × 0.866, 6.5 Hz .*5 g limit"):
        run_sine(view, SineSpec(4.0, 0.5 * G))
    plant = tmp_path / "biaxial-specimen.toml"
    text = Path(load_multiaxis("biaxial").source).read_text()
    plant.write_text(text.replace("enabled = false", "enabled = true"))
    out = tmp_path / "sweep.h5"
    with pytest.raises(SystemExit) as exc:
        main(["sweep", "--plant", str(plant), "--from", "2", "--to", "12", "--amplitude",
              "0.5", "-o", str(out)])
    assert exc.value.code == 2 and "the specimen (4 Hz" in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.parametrize("axis", ["x", "y"])
def test_a_sweeps_transmissibility_is_the_closed_form_and_finds_both_modes(axis):
    spec = SweepSpec(2.0, 12.0, 4.0, 0.05 * G)
    with _view(axis) as view:
        result = run_sweep(view, spec)
    assert result.specimen_channel == "specimen_acceleration"  # specimen.<axis>.acceleration
    f, h = result.spectral
    band = (f > 2.5) & (f < 11.0)
    want = _closed_form(f[band], axis)
    assert np.max(np.abs(h[band] - want) / np.abs(want)) <= 0.03
    found = sorted(result.resonances, key=lambda r: r.frequency_hz)
    assert len(found) == 2
    for r, fn, zn in zip(found, PARAMS.specimen.frequencies, PARAMS.specimen.dampings,
                         strict=True):
        assert r.frequency_hz == pytest.approx(fn, rel=0.005)
        assert r.damping_ratio == pytest.approx(zn, rel=0.1)
