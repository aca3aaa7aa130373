"""What the live view computes from the side channel (shaketest/live/state.py, judging.py),
against what the run itself computed: the running criteria at a pass's last frame are the
pass's verdict; a sweep's live transmissibility finds the resonance the sweep's artifact
reports; the margins are those of the interlocks' own thresholds; a plot keeps every peak."""

from __future__ import annotations

import json

import h5py
import numpy as np
import pytest

from shaketest.chain.earthquake import EarthquakeTest, run_earthquake_test
from shaketest.chain.iterate import IterateConfig
from shaketest.live import channel as live
from shaketest.live.channel import ChannelReader
from shaketest.live.state import LiveState, envelope


def _fold(path):
    """Every update a viewer would publish while following ``path``, and the final state."""
    state, updates = LiveState(), []
    for rec in ChannelReader(path).read():
        if state.apply(rec):
            updates.append(json.loads(json.dumps(state.update())))
    return state, updates


@pytest.fixture(scope="module")
def iterate_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("live") / "run.h5"
    test = EarthquakeTest(record="elcentro", pga_g=0.26, plant="lab",
                          controller="backstepping", config=IterateConfig(iterations=2))
    with live.writing(str(out) + ".live", command="test"), \
            pytest.warns(Warning, match="stroke"):
        run = run_earthquake_test(test, out)
    return out, run


def test_the_running_criteria_end_as_the_passes_verdicts(iterate_run):
    out, run = iterate_run
    _, updates = _fold(out.with_name("run.h5.live"))
    verdicts = {v.iteration: v for v in run.verdicts()}
    for index, verdict in verdicts.items():
        last_frame = [u for u in updates if u["stage"]["index"] == index
                      and u["frame"]["index"] == u["frame"]["count"] - 1][0]
        # the criteria the view computed from the frames alone, before the pass's note
        running = {c["name"]: c["value"] for c in last_frame["criteria"]}
        final = {c.name: c for c in verdict.criteria}
        from shaketest.signals.criteria import format_value

        for name, value in running.items():
            if not name.startswith("trs_given"):  # needs the record as given: n/a live
                assert value == format_value(name, final[name].value), name
        done = [u for u in updates if u["convergence"]
                and u["convergence"][-1]["index"] == index][0]
        assert done["verdict"] == verdict.line()
        it = next(i for i in run.completed if i.index == index)
        assert done["convergence"][-1]["inband_rms_error"] == pytest.approx(
            it.metrics.bands.inband_rms_error, rel=1e-12)


def test_an_update_for_every_frame_and_the_margins_of_the_declared_interlocks(iterate_run):
    out, _ = iterate_run
    records = ChannelReader(out.with_name("run.h5.live")).read()
    frames = [r for r in records if r["t"] == "frame"]
    _, updates = _fold(out.with_name("run.h5.live"))
    assert sorted({u["seq"] for u in updates if u["frame"]["index"] is not None}) == \
        [f["seq"] for f in frames]
    play = next(r for r in records if r["t"] == "play")
    m = updates[-1]["margins"]
    thresholds = {row["detector"]: row["threshold"] for row in m}
    for name, value in thresholds.items():
        assert value == play["interlocks"][name]
    # the last frame's displacement margin, from the artifact's own last samples
    with h5py.File(out) as f:
        disp = f["iterations/02/response/displacement"][-frames[-1]["channels"]
                                                         ["displacement"]["shape"][0]:]
    row = next(r for r in m if r["detector"] == "displacement")
    assert row["margin"] == pytest.approx(1 - np.max(np.abs(disp)) / row["threshold"],
                                          rel=1e-12)
    assert 0 < row["lowest"] <= row["margin"] < 1


def test_the_sweep_finds_the_resonance_of_its_artifact(tmp_path):
    # lab-specimen-heavy was not looked at before the tolerances were set (they were set on
    # lab-specimen-light: live peak 6.20 Hz × 13.6 where the artifact has 6.32 Hz × 14.4)
    from shaketest.backends import make_backend
    from shaketest.signals.units import G
    from shaketest.sinetests.sweep import SweepSpec
    from shaketest.sinetests.sweep_result import sweep_stage

    out = tmp_path / "sweep.h5"
    table = make_backend("sim", plant="lab-specimen-heavy")
    with live.writing(str(out) + ".live"), table:
        result = sweep_stage(table, SweepSpec(2.0, 20.0, 4.0, 0.05 * G), {}, out)
    state, _ = _fold(out.with_name("sweep.h5.live"))
    points = [p for p in state.transmissibility if p["specimen"] is not None]
    assert len(points) > 50
    peak = max(points, key=lambda p: p["specimen"])
    res = result.resonances[0]
    assert peak["f"] == pytest.approx(res.peak_frequency_hz, rel=0.05)
    assert peak["specimen"] == pytest.approx(res.peak_amplification, rel=0.15)
    assert state.criteria and state.criteria[0]["name"] == "sine_distortion_pct"


def test_a_plot_keeps_every_peak():
    x = np.random.default_rng(3).standard_normal(100_000)
    e = envelope(x, 1000.0, points=1000)
    assert len(e["y"]) == 1000
    assert max(e["y"]) == pytest.approx(x.max(), rel=1e-4)
    assert min(e["y"]) == pytest.approx(x.min(), rel=1e-4)
    assert e["t"] == sorted(e["t"])


def test_a_sine_ends_with_its_verdict_and_its_reference_in_phase(tmp_path):
    from shaketest.backends import make_backend
    from shaketest.chain.sine import SineSpec, sine_stage
    from shaketest.signals.criteria import format_value, judge_sine
    from shaketest.signals.units import G

    out = tmp_path / "sine.h5"
    table = make_backend("sim", plant="lab")
    with live.writing(str(out) + ".live"), table:
        result = sine_stage(table, SineSpec(freq=5.0, amplitude=0.1 * G), {}, out)
    state, _ = _fold(out.with_name("sine.h5.live"))
    final = {c.name: c for c in judge_sine(result.metrics()).criteria}
    assert {c["name"]: c["value"] for c in state.criteria} == {
        name: format_value(name, c.value) for name, c in final.items()}
    ref, acc = np.asarray(state.stage["reference"]), state.acceleration
    assert np.corrcoef(ref, acc[:ref.size])[0, 1] > 0.9  # the command acceleration, its sign


def test_the_terminal_view_prints_a_line_a_frame_and_every_table(iterate_run):
    import io

    from rich.console import Console

    from shaketest.live.terminal import TerminalView

    out, run = iterate_run
    _, updates = _fold(out.with_name("run.h5.live"))
    text = io.StringIO()
    view = TerminalView(append=True, console=Console(file=text, width=200))
    for u in updates:
        view(u)
    view.close()
    printed = text.getvalue()
    frames = sum(r["t"] == "frame" for r in ChannelReader(out.with_name("run.h5.live")).read())
    assert printed.count("] pass ") + printed.count("] pretest") >= frames
    for heading in ("running criteria", "convergence", "interlock margins"):
        assert heading in printed
    assert run.verdicts()[-1].line() in printed
