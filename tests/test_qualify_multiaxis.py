"""`shaketest qualify` on a multi-axis table (shaketest.qualify.multiaxis): a biaxial AC156 plan
(x and the vertical z at once) on `triaxial-lab` through the multi-axis chain, on seeds not
looked at while it was written (table seed 3, synthesis seed 97; the example's seed 0 was):
it passes with independent components, the figures it reports are numpy's on its own
artifacts, and it resumes without playing again. Plans a multi-axis table cannot run are
refused before anything moves."""

import json
from pathlib import Path

import numpy as np
import pytest
from cli_helpers import run_cli

from shaketest.artifacts import read_artifact

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "ac156-biaxial.toml"


def _plan(tmp_path, text=None, name="plan.toml"):
    text = text or EXAMPLE.read_text()
    text = text.replace("seed = 0                # x from", "seed = 97               # x from")
    text = text.replace("controller = \"backstepping\"\nseed = 0",
                        "controller = \"backstepping\"\nseed = 3")
    assert "seed = 97" in text and "seed = 3" in text
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def biaxial(tmp_path_factory):
    from shaketest.cli.main import main

    d = tmp_path_factory.mktemp("qbi")
    plan = _plan(d)
    try:
        main(["qualify", str(plan), "--output", str(d / "out"), "--json"])
    except SystemExit as exc:
        assert exc.code in (0, None), exc.code
    return plan, d / "out"


def test_a_biaxial_plan_passes_with_independent_components(biaxial):
    _, out = biaxial
    s = json.loads((out / "summary.json").read_text())
    assert s["verdict"] == "PASS" and not s["axis_by_axis"]
    assert set(s["axes"]) == {"x", "z"} and all(v["passed"] for v in s["axes"].values())
    together = s["simultaneous"]
    assert together["passed"] and together["axes"] == ["x", "z"]
    names = {c["name"] for c in together["criteria"]}
    assert {"coupling(y)", "rotation(roll)", "rotation(pitch)", "axes_correlation(x-z)",
            "axes_coherence(x-z)"} <= names
    # the achieved pair's correlation is numpy's, on the last pass of the one artifact
    art = read_artifact(out / "iterate.h5", "iterate-mimo")
    last = int(art.attrs["metrics"][-1]["index"])
    acc = art.trace(f"passes/{last}/acceleration")
    x, z = (acc.as_2d()[:, acc.channels.index(a)] for a in ("x", "z"))
    (achieved,) = together["achieved_independence"]
    assert achieved["correlation"] == pytest.approx(np.corrcoef(x, z)[0, 1], abs=1e-12)
    assert abs(achieved["correlation"]) <= 0.3 and achieved["coherence_mean"] <= 0.5
    (motions,) = together["motions_independence"]["pairs"]
    assert abs(motions["correlation"]) <= 0.3 and motions["coherence_mean"] <= 0.5
    assert art.attrs["driven"] == ["x", "z"]
    assert art.attrs["stop_reason"].startswith("qualified")
    # the resonance search is played on x alone (the first horizontal axis), z says so
    assert not any("no resonance search" in a for a in s["axes"]["x"]["anomalies"])
    assert any("no resonance search on this axis" in a and "on axis x alone" in a
               for a in s["axes"]["z"]["anomalies"])
    for which in ("pre-sweep", "post-sweep"):
        sweep = read_artifact(out / "x" / f"{which}.h5", "sweep")
        assert sweep.attrs["parameters"]["axis"] == "x"
        assert sweep.attrs["source"]["axis"] == "x" and "cross_axis" in sweep.attrs
        assert not (out / "z" / f"{which}.h5").exists()
    assert "at once" in (out / "report.html").read_text()


def test_it_resumes_without_playing_again(biaxial, tmp_path, capsys):
    plan, out = biaxial
    before = json.loads((out / "summary.json").read_text())
    code, stdout, _ = run_cli(["qualify", str(plan), "--output", str(out), "--resume",
                               "--json"], capsys)
    s = json.loads(stdout)
    assert code == 0 and s["steps_run"] == []
    assert s["simultaneous"]["criteria"] == before["simultaneous"]["criteria"]


@pytest.mark.parametrize("edit, message", [
    (lambda t: t + "\n[specimen]\nmass = 50.0\n", "is for a single-axis table"),
    (lambda t: t.replace('axes = ["x", "z"]', 'axes = ["z"]'), "needs two or more axes"),
])
def test_plans_a_multi_axis_table_cannot_run_are_refused(tmp_path, capsys, edit, message):
    plan = _plan(tmp_path, edit(EXAMPLE.read_text()))
    code, _, err = run_cli(["qualify", str(plan), "--output", str(tmp_path / "o")], capsys)
    assert code == 2 and message in err and str(plan) in err
    assert not (tmp_path / "o").exists()
