"""A bug is reported as a bug (its type, exit 70, a traceback with --debug), not as a failure
of the table to resume from; what was measured before it is still kept."""

from cli_helpers import run_cli

from shaketest.artifacts import read_artifact
from shaketest.backends.sim import SimBackend


def _lines(err):
    return [ln for ln in err.splitlines() if ln.startswith("error:")]


def test_a_bug_while_playing_is_a_bug_and_the_measured_frames_are_kept(tmp_path, capsys,
                                                                         monkeypatch):
    real_play = SimBackend.play
    calls = []

    def play(self, drive):
        calls.append(1)
        if len(calls) == 2:
            return 1 / 0  # an injected bug in the second frame
        return real_play(self, drive)

    monkeypatch.setattr(SimBackend, "play", play)
    out = tmp_path / "sine.h5"
    code, _, err = run_cli(["sine", "--freq", "2", "--amplitude", "0.1", "--output", out],
                           capsys)
    assert code == 70
    line, = _lines(err)
    assert "internal error: ZeroDivisionError: division by zero" in line
    assert "this is a bug in shaketest" in line and "--resume" not in line
    assert "Traceback" not in err
    art = read_artifact(out, "sine", allow_incomplete=True)
    assert art.status == "incomplete" and art.array("response/acceleration").size > 0


def test_a_bug_outside_playback_names_its_type_and_debug_shows_the_traceback(
        capsys, monkeypatch):
    import shaketest.plant.presets as presets

    def broken(*args, **kwargs):
        raise KeyError("injected")

    monkeypatch.setattr(presets, "load_preset", broken)
    code, _, err = run_cli(["plant", "show", "paper"], capsys)
    assert code == 70 and "internal error: KeyError" in _lines(err)[0]
    assert "Traceback" not in err
    code, _, err = run_cli(["--debug", "plant", "show", "paper"], capsys)
    assert code == 70 and "Traceback" in err and "KeyError: 'injected'" in err


def test_a_backend_failure_is_still_a_backend_failure(tmp_path, capsys, monkeypatch):
    from shaketest.errors import BackendError

    def play(self, drive):
        raise BackendError("the link to the table dropped")

    monkeypatch.setattr(SimBackend, "play", play)
    code, _, err = run_cli(["sine", "--freq", "2", "--amplitude", "0.1",
                            "--output", tmp_path / "s.h5"], capsys)
    assert code == 3 and "internal error" not in err and "link to the table" in err
