"""`shaketest report` on a resonance search, a sine-beat, a friction identification and a
played drive (issue 23: each was refused as a kind the report does not show)."""

import json

import numpy as np
import pytest
from cli_helpers import run_cli


@pytest.fixture(scope="module")
def artifacts(tmp_path_factory):
    """One short artifact of each kind, made by its command on the simulator."""
    import contextlib
    import io

    from shaketest.cli.main import main

    d = tmp_path_factory.mktemp("kinds")
    t = np.arange(0, 3.0, 1e-3)
    np.savetxt(d / "drive.csv", 3.0 * np.sin(2 * np.pi * t) * np.sin(np.pi * t / t[-1]) ** 2,
               fmt="%.6f")
    commands = {
        "sweep": ["sweep", "--from", "5", "--to", "7", "--rate", "8", "--amplitude", "0.1",
                  "--plant", "lab-specimen-light"],
        "beat": ["beat", "--freq", "6", "--cycles", "5", "--beats", "2", "--amplitude", "0.1",
                 "--pause", "1", "--plant", "lab-specimen-light"],
        "friction": ["friction", "identify", "--plant", "paper"],
        "play": ["play", str(d / "drive.csv"), "--units", "mm", "--rate", "1000"],
    }
    paths = {}
    for kind, args in commands.items():
        paths[kind] = d / f"{kind}.h5"
        with contextlib.redirect_stdout(io.StringIO()), pytest.raises(SystemExit) as exc:
            main([*args, "--output", str(paths[kind]), "--json"])
            raise SystemExit(0)
        assert exc.value.code == 0, kind
    return paths


@pytest.mark.parametrize("kind, finding", [
    ("sweep", "Resonances found: 6"), ("beat", "2 beats: fitted amplitude within"),
    ("friction", "[controller_model.friction]"), ("play", "Played 3 s")])
def test_each_kind_gets_a_report_with_its_results_and_a_figure(artifacts, kind, finding,
                                                               tmp_path, capsys):
    out = tmp_path / "report"
    code, stdout, err = run_cli(["report", artifacts[kind], "--output", out, "--json"], capsys)
    assert code == 0, err
    result = json.loads(stdout)
    assert result["runs"][0]["kind"] == kind and len(result["figures"]) >= 1
    html = (out / "report.html").read_text()
    assert finding in html
    assert (out / "report.pdf").stat().st_size > 0


def test_kinds_are_reported_together(artifacts, tmp_path, capsys):
    out = tmp_path / "all"
    code, stdout, err = run_cli(["report", *artifacts.values(), "--output", out,
                                 "--format", "html", "--json"], capsys)
    assert code == 0, err
    assert [r["kind"] for r in json.loads(stdout)["runs"]] == list(artifacts)
    titles = [t["title"] for t in json.loads(stdout)["tables"]]
    assert titles == ["Resonance searches", "Sine-beat tests", "Friction identifications",
                      "Played drives"]


def test_a_sweep_without_its_cycles_is_refused_in_one_line(artifacts, tmp_path, capsys):
    import shutil

    import h5py

    broken = tmp_path / "broken.h5"
    shutil.copy(artifacts["sweep"], broken)
    with h5py.File(broken, "a") as f:
        del f["cycles/thd"]
    code, _, err = run_cli(["report", broken, "--output", tmp_path / "r"], capsys)
    errors = [line for line in err.splitlines() if line.startswith("error:")]
    assert code != 0 and len(errors) == 1 and "cycles/thd" in errors[0]
    assert not (tmp_path / "r" / "report.html").exists()
