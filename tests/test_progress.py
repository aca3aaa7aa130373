"""Progress while long stages run: on stderr, named, never in stdout or with --json (issue 23:
the 60 s pretest and `bench --only iterate` said nothing for minutes)."""

import json
import re

import pytest
from cli_helpers import run_cli

from shaketest.bench import startup, suite
from shaketest.cli.iterate import stage_labeller


@pytest.fixture
def instant_iterate_section(monkeypatch):
    """The iterate section's four measurements, each returning at once."""
    monkeypatch.setattr(suite, "elcentro_wall_time", lambda: {"wall_s": 1.0, "simulated_s": 361.0})
    monkeypatch.setattr(startup, "warm_iterate_wall_time", lambda: {"warm_cli_wall_s": 2.0})
    monkeypatch.setattr(startup, "warm_iterate_breakdown", lambda *a: {"floor_s": 1.5})
    monkeypatch.setattr(startup, "hour_record_memory", lambda: {"peak_rss_mb": 800.0})


def test_bench_names_each_step_on_stderr(instant_iterate_section, capsys):
    code, out, err = run_cli(["bench", "--only", "iterate"], capsys)
    assert code == 0
    steps = re.findall(r"^bench: (.*) \.\.\.$", err, re.M)
    assert steps == list(suite.STEPS["iterate"])
    assert "bench:" not in out and "warm_cli_wall_s" in out


def test_bench_json_keeps_stderr_quiet(instant_iterate_section, capsys):
    code, out, err = run_cli(["bench", "--only", "iterate", "--json"], capsys)
    assert code == 0 and err == ""
    assert json.loads(out)["iterate"]["peak_rss_mb"] == 800.0


def test_run_all_announces_every_step_before_it_runs(instant_iterate_section, monkeypatch):
    seen = []
    monkeypatch.setattr(suite, "limit_check_cost", lambda: seen.append("measured") or {})
    suite.run_all(("iterate", "limits"), on_step=seen.append)
    assert seen == [*suite.STEPS["iterate"], suite.STEPS["limits"][0], "measured"]


def test_iterate_progress_names_the_pretest_then_each_pass():
    done = []
    label = stage_labeller(pretest=True, done=done)
    assert [label(i, 12) for i in range(12)] == ["pretest (white noise)"] * 12
    assert label(0, 7) == "pass 1" and label(6, 7) == "pass 1"
    done.append(1)
    assert label(0, 7) == "pass 2"
    given = stage_labeller(pretest=False, done=[])  # --inverse: no pretest
    assert given(0, 7) == "pass 1"
    assert stage_labeller(pretest=False, done=[], first=None)(0, 7) == "pass"  # --resume
