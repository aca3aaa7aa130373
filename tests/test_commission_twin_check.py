"""Designed loops played on the twin before they are written (docs/commissioning.md §6.3).

A healthy table's design plays and is kept as it is; a twin whose nonlinear run diverges under
the design (here a twin whose valve is far slower than the linear model the margins were met
on) has the design backed off along its family, or marked not designed when nothing plays."""

import dataclasses

import pytest

from shaketest.commission.design import Margins, candidates, design
from shaketest.commission.twin_check import checked_design, play_on_twin
from shaketest.plant.model import Valve
from shaketest.plant.presets import load_preset

SHORT_S = 25.0  # the pretest needs ≥ 21 s at its 0.25 Hz band edge


def _linear(plant):
    return dataclasses.replace(plant, friction=dataclasses.replace(plant.friction,
                                                                   enabled=False))


@pytest.fixture(scope="module")
def lab_design():
    lab = load_preset("lab")
    linear = _linear(lab)
    d = design("backstepping", linear, [], {"valve": lab.valve.bandwidth})
    assert d.met
    return lab, linear, d


def test_a_healthy_tables_design_plays_on_its_twin_and_is_kept(lab_design):
    lab, linear, d = lab_design
    checked = checked_design(d, lab, linear, [], duration=SHORT_S)
    assert checked.gains == d.gains and checked.margins == d.margins and checked.met
    assert checked.twin_check["played"] and checked.twin_check["backed_off"] == 0
    assert checked.twin_check["stopped"] == [""]


def test_a_design_that_diverges_on_the_twin_is_backed_off_along_its_family(lab_design):
    lab, linear, d = lab_design
    slow = dataclasses.replace(lab, valve=Valve("second-order", 60.0, 0.5))
    # the design meets its margins on the linear model, yet the twin's run stops under it
    assert play_on_twin(slow, "backstepping", d.gains, duration=SHORT_S) is not None
    checked = checked_design(d, slow, linear, [], duration=SHORT_S)
    family = candidates("backstepping", linear)
    assert checked.met and checked.twin_check["played"]
    assert family.index(checked.gains) > family.index(d.gains)  # slower, not faster
    assert checked.twin_check["backed_off"] >= 1 and checked.twin_check["stopped"][0]
    assert Margins().met(checked.margins)  # the member kept still meets the margins
    assert play_on_twin(slow, "backstepping", checked.gains, duration=SHORT_S) is None


def test_nothing_in_the_family_plays_marks_the_controller_not_designed(lab_design):
    lab, linear, d = lab_design
    hopeless = dataclasses.replace(lab, valve=Valve("second-order", 4.0, 0.1))
    checked = checked_design(d, hopeless, linear, [], {"valve": 4.0}, duration=SHORT_S)
    assert not checked.met and checked.limiting.endswith(": trips or diverges on the twin")
    assert not checked.twin_check["played"] and all(checked.twin_check["stopped"])
