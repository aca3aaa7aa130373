"""The manifest is not rewritten after every run (at 1,000 runs one write is 3 MB of JSON), yet
a campaign killed between two writes loses nothing: the runs recorded since the last write
still have their workers' reports, which the next campaign adopts without running them again.
"""

import pytest

from shaketest.campaign import manifest as bookkeeping
from shaketest.campaign.manifest import Bookkeeper, read_manifest, write_manifest
from shaketest.campaign.plan import load_campaign
from shaketest.campaign.run import execute_run, outcome_path
from shaketest.campaign.runner import run_campaign

SINES = """\
[defaults]
kind = "sine"
amplitude_g = 0.1

[matrix]
freq_hz = [1.0, 2.0, 3.0]
"""


@pytest.fixture
def campaign(tmp_path):
    path = tmp_path / "plan.toml"
    path.write_text(SINES, encoding="utf-8")
    return load_campaign(path)


def test_recorded_runs_wait_for_the_next_write_and_keep_their_reports(campaign, tmp_path,
                                                                      monkeypatch):
    monkeypatch.setattr(bookkeeping, "MANIFEST_MIN_INTERVAL_S", 1e9)  # one write, the first
    out = tmp_path / "out"
    out.mkdir()
    manifest = read_manifest(out)
    write_manifest(out, manifest)
    keeper = Bookkeeper(out, manifest)
    names = [s.name for s in campaign.runs]
    for spec in campaign.runs:
        outcome = execute_run(spec, str(out))
        assert outcome.status == "done" and outcome.cpu_s > 0
        keeper.record(spec, outcome)
    assert sorted(read_manifest(out)["runs"]) == names[:1]   # written once, after the first
    assert not outcome_path(out, names[0]).exists()          # ... whose report is gone
    assert all(outcome_path(out, n).is_file() for n in names[1:])

    # the campaign process dies here; the next one adopts the two reported runs
    again = run_campaign(campaign, out, workers=1)
    assert again.by_status("skipped") == names
    assert sorted(read_manifest(out)["runs"]) == sorted(names)
    assert not any(outcome_path(out, n).exists() for n in names)


def test_flush_writes_what_was_recorded(campaign, tmp_path, monkeypatch):
    monkeypatch.setattr(bookkeeping, "MANIFEST_MIN_INTERVAL_S", 1e9)
    out = tmp_path / "out"
    keeper = Bookkeeper(out, read_manifest(out))
    out.mkdir()
    for spec in campaign.runs:
        keeper.record(spec, execute_run(spec, str(out)))
    keeper.flush()
    entries = read_manifest(out)["runs"]
    assert sorted(entries) == sorted(s.name for s in campaign.runs)
    assert all(e["cpu_s"] > 0 and e["simulated_s"] > 0 for e in entries.values())
