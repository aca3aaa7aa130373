"""`shaketest iterate --plant biaxial --backend rig://…` against `shaketest rig serve --plant
biaxial` (a child process on a free loopback port) writes the artifact the in-process run
writes, dataset for dataset bit for bit; a run stopped in its last pass resumes over the rig
to the same artifact (docs/multiaxis-chain.md §6).

The run: X driven by the 20 s Northridge-Sylmar record at 0.1 g on the noise-free ``biaxial``
table, backstepping, the default 60 s pretest, the diagonal baseline (Y is undriven) and two
passes. Before the runs the served table plays one zero frame with a long timeout, so the
rig's first real frame does not wait on its kernel being loaded.
"""

import json

import numpy as np
import pytest
from rig_helpers import TOKEN, client
from serve_helpers import STARTUP, Rig

from shaketest.artifacts import read_artifact
from shaketest.backends.auth import TOKEN_ENV
from shaketest.backends.dof_session import DofSession
from shaketest.errors import BackendError

RUN = ["iterate", "--plant", "biaxial", "--controller", "backstepping",
       "--record", "northridge-sylmar-090", "--pga", "0.1", "--axes", "x",
       "--iterations", "2", "--no-stop-on-stall", "--json"]
KIND = "iterate-mimo"


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    rig = Rig(tmp_path_factory.mktemp("rig"), plant="biaxial")
    try:
        with client(("127.0.0.1", rig.port), timeout=STARTUP) as warm:
            warm.play(np.zeros((50, 2)))
        yield rig
    finally:
        rig.stop()


@pytest.fixture(scope="module")
def runs(served, tmp_path_factory):
    """The in-process run and the run over the rig: (output, JSON) of each, and the frames the
    rig run played."""
    out = tmp_path_factory.mktemp("runs")
    url = f"rig://127.0.0.1:{served.port}"
    played = []
    with pytest.MonkeyPatch.context() as mp, pytest.MonkeyPatch.context() as counting:
        mp.setenv(TOKEN_ENV, TOKEN.decode())
        capsys = _Capture()
        code, sim_out, err = capsys.cli([*RUN, "--output", out / "sim.h5"])
        assert code == 0, err
        real = DofSession.play
        counting.setattr(DofSession, "play",
                         lambda self, drive: played.append(drive.shape) or real(self, drive))
        code, rig_out, err = capsys.cli([*RUN, "--backend", url, "--output", out / "rig.h5"])
        assert code == 0, err
    return {"sim": (out / "sim.h5", json.loads(sim_out)),
            "rig": (out / "rig.h5", json.loads(rig_out)), "url": url, "frames": len(played)}


class _Capture:
    """`run_cli` with pytest's capture replaced by a module-scope one (the fixtures are shared
    by the tests of this module)."""

    def cli(self, args):
        import contextlib
        import io

        out, err = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            from shaketest.cli.main import main

            try:
                main([str(a) for a in args])
                code = 0
            except SystemExit as exc:
                code = exc.code
        return code, out.getvalue(), err.getvalue()


def assert_same_datasets(path_a, path_b):
    a, b = read_artifact(path_a, KIND), read_artifact(path_b, KIND)
    assert a.datasets.keys() == b.datasets.keys()
    for key in a.datasets:
        assert a.datasets[key].units == b.datasets[key].units, key
        assert a.array(key).dtype == b.array(key).dtype, key
        assert np.array_equal(a.array(key), b.array(key)), key
    return a, b


def test_iterate_over_the_rig_writes_the_in_process_artifact_bit_for_bit(runs):
    (sim, sim_json), (rig, rig_json) = runs["sim"], runs["rig"]
    a, b = assert_same_datasets(sim, rig)
    assert {"passes/1/drive", "passes/2/acceleration", "baseline/displacement",
            "impedance/H_inv"} <= set(a.datasets)
    assert a.attrs["metrics"] == b.attrs["metrics"]
    assert a.attrs["baseline_metrics"] == b.attrs["baseline_metrics"]
    assert a.attrs["acceleration_noise"] == b.attrs["acceleration_noise"]
    assert sim_json["iterations"] == rig_json["iterations"] and len(rig_json["iterations"]) == 2
    assert runs["frames"] > 0  # the rig run played through the rig's session


def test_the_artifact_records_the_rig(runs):
    sim = read_artifact(runs["sim"][0], KIND)
    rig = read_artifact(runs["rig"][0], KIND)
    assert "backend" not in sim.attrs["parameters"]  # an in-process run's are as before
    assert rig.attrs["parameters"]["backend"] == runs["url"]
    table = rig.attrs["source"]["backend"]
    assert table["via"] == "rig" and table["url"] == runs["url"] and table["protocol"] == 3
    assert table["plant"] == "biaxial" and table["dofs"] == ["x", "y"]
    assert rig.attrs["source"]["backend_name"].startswith(runs["url"])
    assert runs["rig"][1]["backend"] == runs["url"]


def test_a_run_stopped_on_the_rig_resumes_over_it_to_the_same_artifact(runs, tmp_path,
                                                                       monkeypatch):
    monkeypatch.setenv(TOKEN_ENV, TOKEN.decode())
    fail_at, played = runs["frames"] - 1, []  # pass 2's second frame (its last is next)
    real = DofSession.play

    def play(self, drive):
        played.append(drive.shape)
        if len(played) == fail_at:
            raise BackendError("link lost")  # as the rig client raises it
        return real(self, drive)

    cut = tmp_path / "cut.h5"
    with monkeypatch.context() as mp:
        mp.setattr(DofSession, "play", play)
        code, _, err = _Capture().cli([*RUN, "--backend", runs["url"], "--output", cut])
    assert code == 3 and "link lost" in err and "continue with --resume" in err, err
    art = read_artifact(cut, KIND, allow_incomplete=True)
    assert art.status == "incomplete"
    assert art.attrs["partial_pass"]["index"] == 2 and art.attrs["partial_pass"]["frames_done"] == 1
    code, out, err = _Capture().cli([*RUN, "--backend", runs["url"], "--resume", cut])
    assert code == 0, err
    assert [p["iteration"] for p in json.loads(out)["iterations"]] == [1, 2]
    assert_same_datasets(runs["sim"][0], cut)


def test_resuming_a_rig_run_in_process_is_refused(runs, tmp_path):
    import shutil

    path = tmp_path / "rig.h5"
    shutil.copy(runs["rig"][0], path)
    code, _, err = _Capture().cli([*RUN, "--resume", path])
    assert code != 0, err
    assert f"resume file has backend = {runs['url']!r} but this command asks for 'sim'" in err


def test_a_file_exchange_backend_and_a_specimen_on_a_rig_are_refused_in_one_line(tmp_path):
    code, _, err = _Capture().cli([*RUN, "--backend", f"files:{tmp_path}", "--output",
                                   tmp_path / "x.h5"])
    assert code != 0 and "a multi-axis plant runs on the simulator" in err
    code, _, err = _Capture().cli([*RUN, "--specimen", "--backend", "rig://127.0.0.1:9",
                                   "--output", tmp_path / "y.h5"])
    assert code != 0 and "--specimen with --backend rig://127.0.0.1:9" in err
    assert not (tmp_path / "x.h5").exists() and not (tmp_path / "y.h5").exists()


def test_a_single_axis_rig_is_refused_for_a_multi_axis_plant_before_anything_plays(
        monkeypatch):
    from rig_helpers import running_emulator

    from shaketest.backends import make_backend
    from shaketest.backends.sim import SimBackend
    from shaketest.errors import InputError

    monkeypatch.setenv(TOKEN_ENV, TOKEN.decode())
    with running_emulator(SimBackend("paper", "backstepping", 0)) as emu:
        session = DofSession(make_backend(emu.url))
        with pytest.raises(InputError, match="drives one axis"):
            session.describe()
        assert emu.frames_played == 0


CAMPAIGN = """\
[[run]]
kind = "iterate"
plant = "biaxial"
record = "northridge-sylmar-090"
axes = ["x"]
pga_g = 0.1
iterations = 1
band = [0.5, 20.0]
pretest_duration_s = 20.0
"""


def test_a_multi_axis_campaign_run_on_the_rig_writes_the_in_process_artifact(served, tmp_path,
                                                                            monkeypatch):
    from shaketest.campaign.plan import load_campaign
    from shaketest.campaign.run import artifact_path
    from shaketest.campaign.runner import run_campaign

    monkeypatch.setenv(TOKEN_ENV, TOKEN.decode())
    url = f"rig://127.0.0.1:{served.port}"
    paths, asked = {}, []
    for where, backend in (("sim", ""), ("rig", f'backend = "{url}"\n')):
        plan = tmp_path / f"{where}.toml"
        plan.write_text(CAMPAIGN + backend, encoding="utf-8")
        campaign = load_campaign(plan)
        result = run_campaign(campaign, tmp_path / where, workers=1,
                              confirm=lambda spec: asked.append(spec.name) or True)
        (outcome,) = result.outcomes
        assert outcome.status == "done", outcome.error
        paths[where] = artifact_path(tmp_path / where, campaign.runs[0].name)
    assert len(asked) == 1  # the rig run, confirmed before it played
    sim, rig = assert_same_datasets(paths["sim"], paths["rig"])
    assert sim.attrs["metrics"] == rig.attrs["metrics"]
    assert rig.attrs["parameters"]["backend"] == url
