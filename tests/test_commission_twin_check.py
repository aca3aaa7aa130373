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


def member_index(family, gains):
    """The family member ``gains`` is, its friction observers' back-off aside."""
    return next(i for i, g in enumerate(family)
                if dataclasses.replace(g, mu0=gains.mu0, mu1=gains.mu1) == gains)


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
    assert member_index(family, checked.gains) > family.index(d.gains)  # slower, not faster
    assert checked.twin_check["backed_off"] >= 1 and checked.twin_check["stopped"][0]
    assert Margins().met(checked.margins)  # the member kept still meets the margins
    assert play_on_twin(slow, "backstepping", checked.gains, duration=SHORT_S) is None


def test_nothing_in_the_family_plays_marks_the_controller_not_designed(lab_design):
    lab, linear, d = lab_design
    hopeless = dataclasses.replace(lab, valve=Valve("second-order", 4.0, 0.1))
    checked = checked_design(d, hopeless, linear, [], {"valve": 4.0}, duration=SHORT_S)
    assert not checked.met and checked.limiting.endswith(": trips or diverges on the twin")
    assert not checked.twin_check["played"] and all(checked.twin_check["stopped"])


def _known(seed):
    """Tuning table ``seed`` of the benchmark's family (docs/commissioning.md §8) with its
    controllers told the truth (mass, specimen, valve cancelled), and the data sheet's gains."""
    from shaketest.bench.commissioning import draw_table

    truth, sheet = draw_table(seed)
    return dataclasses.replace(truth, gains=sheet.gains, model_valve=truth.valve,
                               model_valve_lag=0.0), sheet.gains["backstepping"]


def test_the_friction_observers_at_the_data_sheets_rate_play_where_its_gains_diverge():
    """Tuning seed 3105 (a 253 kg specimen at 7.8 Hz on 89 kg): λ² = 3·10⁴ meets the margins
    (the observers are not in the friction-free loop), yet with the data sheet's μ0 the twin's
    run trips; μ0 lowered with λ² (the observer loop's rate kept) plays (§6.4)."""
    from shaketest.commission.design import (
        design_freqs,
        observers_at_rate,
        table_share,
        worst_margins,
    )

    plant, sheet = _known(3105)
    fast = dataclasses.replace(sheet, lambda2=3e4)
    share = table_share(plant)
    assert share == pytest.approx(plant.payload.table_mass / plant.payload.total_mass)
    scaled = observers_at_rate(fast, sheet, share)
    assert scaled.mu0 == pytest.approx(0.3 * share * sheet.mu0)
    linear = _linear(plant)
    freqs = design_freqs(linear)
    assert (worst_margins([linear], "backstepping", fast, freqs)
            == worst_margins([linear], "backstepping", scaled, freqs))
    assert Margins().met(worst_margins([linear], "backstepping", scaled, freqs))
    assert "interlock tripped" in play_on_twin(plant, "backstepping", fast, duration=SHORT_S)
    assert play_on_twin(plant, "backstepping", scaled, duration=SHORT_S) is None


def test_softer_gains_meet_the_margins_where_no_lambda2_does():
    """Tuning seed 3192 (53 kg at 9 Hz on 21 kg, a 34 Hz oil column): no λ² with the data
    sheet's c3, c4 and load observer meets the margins; the second tier does."""
    plant, sheet = _known(3192)
    linear = _linear(plant)
    family = candidates("backstepping", linear)
    first_tier = [g for g in family if (g.c3, g.c4, g.load_observer)
                  == (sheet.c3, sheet.c4, sheet.load_observer)]
    assert len(first_tier) == 9 and family[:9] == first_tier
    from shaketest.commission.design import design_freqs, worst_margins

    freqs = design_freqs(linear)
    assert not any(Margins().met(worst_margins([linear], "backstepping", g, freqs))
                   for g in first_tier)
    d = design("backstepping", linear, [], {})
    assert d.met and family.index(d.gains) >= 9
