"""Outputs checked before the table moves, and a writer that survives a full or read-only disk
(docs/artifacts.md, "Outputs").

The disk cases run on a small tmpfs (mounted here when the tests run as root and may mount;
skipped with a message otherwise) and the CLI cases in a subprocess, so a segmentation fault of
the old writer is seen as one rather than taking the test run with it.
"""

import contextlib
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from cli_helpers import run_cli

from shaketest.artifacts import Artifact, ArtifactWriter, file_digest, write_artifact
from shaketest.artifacts.outputs import check_output, require_room
from shaketest.errors import ArtifactError, InputError

SHAKETEST = [sys.executable, "-c", "from shaketest.cli.main import main; main()"]


def small_artifact(n=1000):
    art = Artifact("sine", attrs={"fs": 1000.0, "parameters": {}, "source": {}})
    art.add("drive", np.zeros(n), "m")
    return art


def leftovers(folder):
    return sorted(p.name for p in Path(folder).iterdir() if ".tmp-" in p.name)


# --- the output's name ------------------------------------------------------------------------

def test_an_existing_output_is_refused_before_the_table_moves(tmp_path, capsys, monkeypatch):
    import shaketest.chain.sine as sine_module

    out = tmp_path / "sine.h5"
    write_artifact(out, small_artifact())
    digest = file_digest(out)
    played = []
    monkeypatch.setattr(sine_module, "run_sine", lambda *a, **k: played.append(1))
    code, _, err = run_cli(["sine", "--output", out], capsys)
    assert code == 2 and played == [] and file_digest(out) == digest
    assert err.count("\n") == 1 and "exists already" in err and "--overwrite" in err


def test_a_default_output_name_that_exists_is_refused_and_overwrite_replaces_it(
        tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    Path("rrs.csv").write_text("an earlier RRS\n")
    code, _, err = run_cli(["rrs", "ac156", "--sds", "0.9", "--z-over-h", "1"], capsys)
    assert code == 2 and "rrs.csv: exists already" in err
    assert Path("rrs.csv").read_text() == "an earlier RRS\n"
    code, _, _ = run_cli(["rrs", "ac156", "--sds", "0.9", "--z-over-h", "1", "--overwrite"],
                         capsys)
    assert code == 0 and "# damping: 0.05" in Path("rrs.csv").read_text()


#: every command that writes a file, with inputs that exist (the output is checked first)
EVERY_COMMAND = {
    "sine": ["sine"], "sweep": ["sweep"], "beat": ["beat", "--freq", "6", "--amplitude", "0.1"],
    "iterate": ["iterate"], "play": ["play", "IN"], "pretest": ["pretest"],
    "identify": ["identify", "IN"], "invert": ["invert", "IN"],
    "drive": ["drive", "--record", "elcentro", "--inverse", "IN"],
    "friction": ["friction", "identify"], "rrs-ac156": ["rrs", "ac156", "--sds", "1",
                                                         "--z-over-h", "1"],
    "rrs-ieee693": ["rrs", "ieee693"], "rrs-from": ["rrs", "--from", "IN"],
    "synthesize": ["synthesize", "--rrs", "IN"], "export": ["export", "IN", "--format", "csv"],
    "rig-import": ["rig", "import", "IN", "--drive", "IN"],
}


@pytest.mark.parametrize("command", sorted(EVERY_COMMAND))
def test_every_command_refuses_an_existing_output(command, tmp_path, capsys):
    given = tmp_path / "input.h5"
    given.write_text("an input\n")
    out = tmp_path / "out.h5"
    out.write_text("an earlier output\n")
    args = [str(given) if a == "IN" else a for a in EVERY_COMMAND[command]]
    code, _, err = run_cli([*args, "--output", out], capsys)
    assert code == 2 and f"{out}: exists already; pass --overwrite" in err, err
    assert out.read_text() == "an earlier output\n"


def test_reproduce_refuses_its_artifacts_in_its_folder(tmp_path, capsys):
    (tmp_path / "sine-pid.h5").write_text("an earlier run\n")
    code, _, err = run_cli(["reproduce", "--output", tmp_path], capsys)
    assert code == 2 and "sine-pid.h5: exists already" in err
    assert (tmp_path / "sine-pid.h5").read_text() == "an earlier run\n"


def test_synthesize_never_writes_over_its_rrs(tmp_path, capsys):
    rrs = tmp_path / "rrs.csv"
    assert run_cli(["rrs", "ac156", "--sds", "0.9", "--z-over-h", "1", "--output", rrs],
                   capsys)[0] == 0
    digest = file_digest(rrs)
    for extra in ([], ["--overwrite"]):
        code, _, err = run_cli(["synthesize", "--rrs", rrs, "--output", rrs, *extra], capsys)
        assert code == 2 and "is also this command's input (--rrs" in err, err
        assert file_digest(rrs) == digest


def test_an_output_equal_to_an_input_is_refused_under_another_name_too(tmp_path):
    given = tmp_path / "inverse.h5"
    write_artifact(given, small_artifact())
    link = tmp_path / "same.h5"
    os.link(given, link)
    with pytest.raises(InputError, match=r"input \(--inverse"):
        check_output(link, inputs={"--inverse": given}, overwrite=True)
    with pytest.raises(InputError, match="input"):
        check_output(tmp_path / "." / "inverse.h5", inputs={"--inverse": given}, resume=True)
    # a preset name or a file that does not exist is no file to protect
    assert check_output(tmp_path / "new.h5", inputs={"--plant": "paper",
                                                     "--record": None}).created is None


def test_an_output_that_is_a_folder_is_refused_before_the_run(tmp_path, capsys, monkeypatch):
    import shaketest.chain.sine as sine_module

    played = []
    monkeypatch.setattr(sine_module, "run_sine", lambda *a, **k: played.append(1))
    code, _, err = run_cli(["sine", "--output", tmp_path], capsys)
    assert code == 2 and played == [] and "is a folder" in err
    (tmp_path / "x").touch()
    with pytest.raises(InputError, match="is a file, not a folder"):
        check_output(tmp_path / "x", folder=True)  # a folder output (qualify, campaign run)


def test_a_missing_folder_is_made_and_named(tmp_path, capsys):
    out = tmp_path / "new" / "sub" / "rrs.csv"
    code, _, err = run_cli(["rrs", "ac156", "--sds", "0.9", "--z-over-h", "1", "--output", out],
                           capsys)
    assert code == 0 and out.is_file()
    assert f"created the folder {tmp_path / 'new'} for {out}" in err


def test_a_refused_command_takes_back_the_empty_folder_it_made(tmp_path, capsys):
    bad = tmp_path / "bad.h5"
    bad.write_text("not an artifact")
    keep = tmp_path / "kept"
    keep.mkdir()
    out = tmp_path / "new" / "sub" / "report"
    code, _, err = run_cli(["report", bad, "--output", out], capsys)
    assert code == 2 and "not an HDF5 file" in err
    assert not (tmp_path / "new").exists() and keep.is_dir()
    assert f"removed the folder {tmp_path / 'new'}" in err
    # a folder that existed before is not the command's to remove
    code, _, err = run_cli(["report", bad, "--output", keep / "report"], capsys)
    assert code == 2 and keep.is_dir() and not (keep / "report").exists()


def test_room_is_the_estimate_with_its_margin(tmp_path, monkeypatch):
    import shaketest.artifacts.outputs as outputs

    monkeypatch.setattr(outputs, "free_bytes", lambda folder: 3_000_000)
    require_room(tmp_path / "a.h5", 1_000_000)  # 1.25 MB + 1 MiB = 2.3 MB of 3 MB
    with pytest.raises(InputError, match=r"needs about 3.05 MB free .* has 3 MB"):
        require_room(tmp_path / "a.h5", 1_600_000)  # 2 MB + 1 MiB


# --- the writer on a failing disk -------------------------------------------------------------

def test_a_full_disk_during_a_streamed_write_is_one_error_and_no_temporary(tmp_path,
                                                                           monkeypatch):
    """ENOSPC injected where h5py reports it (a RuntimeError from a write): one ArtifactError,
    the temporary file gone, the previous snapshot kept, HDF5 not touched again."""
    import h5py

    out = tmp_path / "run.h5"
    write_artifact(out, small_artifact())
    before = file_digest(out)
    w = ArtifactWriter(out, small_artifact())
    w.extendable("response/acceleration", "m/s^2")
    w.append("response/acceleration", np.ones(10))

    def full(*args, **kwargs):
        raise RuntimeError("Can't write data (file write failed: time = now\n, errno = 28, "
                           "error message = 'No space left on device')")

    monkeypatch.setattr(h5py.h5s, "create_simple", full)  # called by every append
    with pytest.raises(ArtifactError) as exc:
        w.append("response/acceleration", np.ones(10))
    message = str(exc.value)
    assert "\n" not in message and "no space left" in message and str(out) in message
    assert leftovers(tmp_path) == [] and file_digest(out) == before
    with pytest.raises(ArtifactError) as again:  # the same error, no write tried
        w.set_attrs(frames_done=2)
    assert again.value is exc.value


def test_the_writer_refuses_a_write_the_disk_cannot_take_before_hdf5_sees_it(tmp_path,
                                                                              monkeypatch):
    import shaketest.artifacts.writer as writer_module

    monkeypatch.setattr(writer_module, "free_bytes", lambda folder: 1_500_000)
    with pytest.raises(ArtifactError, match=r"no space left on its file system: 1.5 MB free"):
        write_artifact(tmp_path / "big.h5", small_artifact(200_000))  # 1.6 MB of samples
    assert leftovers(tmp_path) == [] and not (tmp_path / "big.h5").exists()
    write_artifact(tmp_path / "small.h5", small_artifact(1000))  # 8 kB: room for it


def test_a_failed_removal_of_the_temporary_does_not_hide_why_the_write_failed(tmp_path,
                                                                              monkeypatch):
    """A folder gone read-only: the rename fails, and so does removing the temporary file; the
    error reported is the write's, one line."""
    import shaketest.artifacts.writer as writer_module

    def read_only(*args):
        raise OSError(30, "Read-only file system")

    real_unlink = Path.unlink

    def unlink(self, missing_ok=False):
        if ".tmp-" in self.name:
            raise PermissionError(30, "Read-only file system")
        return real_unlink(self, missing_ok=missing_ok)

    monkeypatch.setattr(writer_module.os, "replace", read_only)
    monkeypatch.setattr(Path, "unlink", unlink)
    with pytest.raises(ArtifactError, match="Read-only file system") as exc:
        write_artifact(tmp_path / "sine.h5", small_artifact())
    assert "cannot write the artifact" in str(exc.value)


# --- on a real small disk ---------------------------------------------------------------------

@contextlib.contextmanager
def tmpfs(path: Path, size: str, read_only: bool = False):
    path.mkdir()
    options = f"size={size}" + (",ro" if read_only else "")
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(path)],
                          capture_output=True, text=True)
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here ({done.stderr.strip() or 'not permitted'}): "
                    "the full and read-only disk cases are not run")
    try:
        yield path
    finally:
        subprocess.run(["umount", str(path)], capture_output=True)


def fill(folder: Path, leave: int) -> None:
    """Leave about ``leave`` bytes free on ``folder``'s file system."""
    st = os.statvfs(folder)
    with open(folder / "filler", "wb") as f:
        f.write(b"\0" * max(0, st.f_bavail * st.f_frsize - leave))


def shaketest(args, cwd):
    env = {**os.environ, "COLUMNS": "100"}
    return subprocess.run([*SHAKETEST, *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, env=env, timeout=600)


def one_line_error(done, code):
    assert done.returncode == code, (done.returncode, done.stderr[-2000:])
    lines = [ln for ln in done.stderr.splitlines() if ln.strip()]
    errors = [ln for ln in lines if ln.startswith("error: ")]
    others = [ln for ln in lines if not ln.startswith(("error: ", "warning: "))]
    assert len(errors) == 1 and others == [], done.stderr[-2000:]  # warnings may precede it
    assert "Traceback" not in done.stderr + done.stdout


def drive_csv(folder: Path) -> Path:
    t = np.arange(2001) / 1000.0
    d = 2e-3 * np.sin(2 * np.pi * 2 * t) * np.sin(np.pi * t / 2) ** 2
    path = folder / "drive.csv"
    path.write_text("time_s,displacement_m\n" + "".join(f"{a:.4f},{b:.9f}\n"
                                                         for a, b in zip(t, d, strict=True)))
    return path


COMMANDS = {"sine": ["sine"], "iterate": ["iterate", "--plant", "linear", "--iterations", "1"],
            "play": ["play", "DRIVE"]}


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_full_and_read_only_disks_are_one_line_errors_before_the_table_moves(command, tmp_path):
    if os.geteuid() != 0:
        pytest.skip("mounting a tmpfs needs root: the full and read-only disk cases are not run")
    args = [str(drive_csv(tmp_path)) if a == "DRIVE" else a for a in COMMANDS[command]]
    with tmpfs(tmp_path / "full", "2m") as full:
        fill(full, 100_000)  # less than any of the three artifacts
        done = shaketest([*args, "--output", full / "out.h5"], tmp_path)
        one_line_error(done, 2)
        assert "free space or choose another --output" in done.stderr
        assert sorted(p.name for p in full.iterdir()) == ["filler"]  # no temporary left
    with tmpfs(tmp_path / "ro", "1m", read_only=True) as ro:
        done = shaketest([*args, "--output", ro / "out.h5"], tmp_path)
        one_line_error(done, 2)
        assert "Read-only file system" in done.stderr


def test_a_disk_that_fills_during_the_write_is_an_error_not_a_crash(tmp_path):
    """The check before the run switched off, the sine fills a nearly full tmpfs as it writes:
    the writer stops before HDF5 fails (where h5py 3.16 / HDF5 2.0 would crash), one error,
    nothing left behind."""
    if os.geteuid() != 0:
        pytest.skip("mounting a tmpfs needs root: the full-disk write is not run")
    with tmpfs(tmp_path / "full", "4m") as full:
        fill(full, 1_300_000)  # more than the writer's 1 MiB reserve, less than the artifact
        script = ("import shaketest.artifacts.outputs as o; o.require_room = lambda *a: None; "
                  "from shaketest.cli.main import main; main()")
        done = subprocess.run([sys.executable, "-c", script, "sine", "--output",
                               str(full / "sine.h5")], capture_output=True, text=True,
                              timeout=600)
        one_line_error(done, 2)
        assert "cannot write the artifact (no space left" in done.stderr
        assert sorted(p.name for p in full.iterdir()) == ["filler"]


def test_a_disk_full_between_passes_keeps_the_passes_before_and_resumes(tmp_path, monkeypatch):
    """ENOSPC as h5py reports it (a RuntimeError) when the next pass's file is opened."""
    import h5py

    from shaketest.artifacts import read_artifact
    from shaketest.chain.earthquake import EarthquakeTest, run_earthquake_test
    from shaketest.chain.iterate import IterateConfig

    real_file, full = h5py.File, []

    def file(name, mode="r", *args, **kwargs):
        if full and mode == "w":
            raise RuntimeError("Unable to create file (file write failed: errno = 28, error "
                               "message = 'No space left on device')")
        return real_file(name, mode, *args, **kwargs)

    monkeypatch.setattr(h5py, "File", file)
    test = EarthquakeTest(plant="linear", config=IterateConfig(iterations=2,
                                                               stop_on_stall=False))
    out = tmp_path / "run.h5"
    with pytest.raises(ArtifactError) as exc:
        run_earthquake_test(test, out, on_iteration=lambda run: full.append(1))
    message = str(exc.value)
    assert "no space left" in message and "keeps the passes before" in message
    assert "--resume" in message and "\n" not in message
    assert leftovers(tmp_path) == []
    kept = read_artifact(out, "iterate", allow_incomplete=True)
    assert [e["complete"] for e in kept.attrs["iterations"]] == [True]
    full.clear()  # room again: the run continues from its first pass
    run = run_earthquake_test(test, out, resume=True)
    assert [it.index for it in run.completed] == [1, 2]
