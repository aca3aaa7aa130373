"""Statistically independent components (shaketest.synthesis.synthesize_axes and
`synthesize --components`): on seeds never used while the code was written (41, 97; seeds 0-5
were looked at), each pair of motions fitted to `triaxial-lab` keeps |ρ| <= 0.3 and a mean
coherence <= 0.5, the figures are numpy's and scipy's, and a dependent draw is drawn again."""

import json

import numpy as np
import pytest
from cli_helpers import run_cli

from shaketest.signals.independence import coherence
from shaketest.synthesis import synthesize_axes
from shaketest.synthesis.rrs import ac156
from shaketest.synthesis.synthesize_axes import axis_tables, synthesize_components


@pytest.fixture(scope="module")
def rrs():
    return {"x": ac156(1.0, 0.0), "z": ac156(1.0, 0.0, vertical=True)}


@pytest.fixture(scope="module")
def tables():
    return axis_tables("triaxial-lab", ["x", "z"])


@pytest.mark.parametrize("seed", [41, 97])
def test_components_on_held_out_seeds_are_independent(rrs, tables, seed):
    res = synthesize_components(rrs, tables, seed=seed)
    assert res.independent and res.seeds == {"x": seed, "z": seed + 1}
    (p,) = res.pairs
    x, z = (res.components[a].motion.data for a in ("x", "z"))
    n = min(x.size, z.size)
    assert p.correlation == pytest.approx(np.corrcoef(x[:n], z[:n])[0, 1], abs=1e-12)
    assert p.coherence == pytest.approx(coherence(x[:n], z[:n], 1000.0, (1.3, 33.0))[0])
    assert abs(p.correlation) <= 0.3 and p.coherence <= 0.5
    for one in res.components.values():
        assert one.compliance.passed


def test_a_dependent_draw_is_drawn_again(rrs, tables, monkeypatch):
    """The second component's first draw is made the first one's own motion (ρ = 1): it is
    refused and the next seed taken."""
    real = synthesize_axes.synthesize
    first = {}

    def fake(r, duration, strong, seed, **table):
        if seed == 8 and 7 in first:
            return first[7]
        out = real(r, duration, strong, seed, **table)
        first.setdefault(seed, out)
        return out

    monkeypatch.setattr(synthesize_axes, "synthesize", fake)
    res = synthesize_components({"x": rrs["x"], "y": rrs["x"]}, {"x": tables["x"],
                                                                 "y": tables["x"]}, seed=7)
    assert res.draws == {"x": 1, "y": 2} and res.seeds == {"x": 7, "y": 9}
    assert res.independent


def test_the_command_writes_one_motion_per_axis_with_its_independence(tmp_path, capsys):
    for name, extra in (("h.csv", []), ("v.csv", ["--vertical"])):
        code, _, _ = run_cli(["rrs", "ac156", "--sds", "1.0", "--z-over-h", "0", *extra,
                              "--output", str(tmp_path / name)], capsys)
        assert code == 0
    code, out, _ = run_cli(["synthesize", "--components",
                            f"x={tmp_path / 'h.csv'},z={tmp_path / 'v.csv'}", "--plant",
                            "triaxial-lab", "--seed", "41", "--output",
                            str(tmp_path / "m.csv"), "--json"], capsys)
    assert code == 0
    res = json.loads(out)
    assert res["independence"]["passed"] and res["seeds"] == {"x": 41, "z": 42}
    (pair,) = res["independence"]["pairs"]
    for axis in ("x", "z"):
        text = (tmp_path / f"m-{axis}.csv").read_text()
        assert f"correlation {pair['correlation']:+.3f}" in text and "independent" in text
    code, _, err = run_cli(["synthesize", "--components", f"x={tmp_path / 'h.csv'}",
                            "--output", str(tmp_path / "one.csv")], capsys)
    assert code == 2 and "two or more axes" in err
