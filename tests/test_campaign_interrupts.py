"""A campaign's Ctrl-C: the workers stop, every run that finished is in the manifest, and a
re-run repeats none of them (docs/campaigns.md, "Interrupting a campaign").

Ten seeded interrupts: each seed picks the engine (one process or a pool of two) and the event
the Ctrl-C follows (the k-th finished run the campaign prints), never a timer. SIGINT goes to
the campaign's whole process group, as a terminal sends it. The child sets SIGINT's disposition
itself, so the test holds under ``nohup`` too.
"""

import os
import random
import signal
import subprocess
import sys
import time

import pytest

from shaketest.artifacts import read_artifact
from shaketest.campaign.plan import load_campaign
from shaketest.campaign.run import artifact_path
from shaketest.campaign.runner import CampaignInterrupted, read_manifest, run_campaign
from shaketest.errors import ShaketestError

PLAN = """\
[defaults]
kind = "sine"
amplitude_g = 0.1

[matrix]
freq_hz = [1.0, 2.0, 3.0, 4.0]
controller = ["pid", "backstepping"]
"""

CHILD = ("import signal, sys\n"
         "signal.signal(signal.SIGINT, signal.default_int_handler)\n"
         "from shaketest.cli.entry import main\n"
         "main(sys.argv[1:])\n")

#: longest wait, s, for anything the test waits on (a loaded machine is slow, not stuck)
PATIENCE_S = 300


def _complete(campaign, out) -> set:
    done = set()
    for spec in campaign.runs:
        try:
            read_artifact(artifact_path(out, spec.name), "sine")
        except (ShaketestError, OSError):
            continue
        done.add(spec.name)
    return done


def _group_gone(pgid: int) -> bool:
    deadline = time.monotonic() + PATIENCE_S
    while time.monotonic() < deadline:
        try:
            os.killpg(pgid, 0)
        except ProcessLookupError:
            return True
        time.sleep(0.1)
    return False


def _interrupt_after(plan, out, workers: int, k: int):
    """Run the campaign as a user would and send Ctrl-C once it has printed k finished runs;
    (exit code, stderr, runs finished when the signal was sent)."""
    proc = subprocess.Popen([sys.executable, "-c", CHILD, "campaign", "run", str(plan),
                             "--output", str(out), "--workers", str(workers)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    seen = 0
    for line in proc.stdout:
        seen += line.startswith("done ")
        if seen == k:
            os.killpg(proc.pid, signal.SIGINT)
            break
    rest, err = proc.communicate(timeout=PATIENCE_S)
    assert _group_gone(proc.pid), "a worker of the interrupted campaign is still running"
    return proc.returncode, err, seen


@pytest.mark.parametrize("seed", range(10))
def test_an_interrupted_campaign_records_every_finished_run(seed, tmp_path):
    rng = random.Random(seed)
    workers, k = rng.choice([1, 2]), rng.randint(1, 6)
    plan = tmp_path / "plan.toml"
    plan.write_text(PLAN, encoding="utf-8")
    campaign = load_campaign(plan)
    out = tmp_path / "out"
    code, err, seen = _interrupt_after(plan, out, workers, k)
    if seen < k:  # every run finished before the k-th line was read: nothing interrupted
        assert code == 0, err
        return
    assert code == 130, err
    last = err.strip().splitlines()[-1]
    assert last.startswith("error: campaign interrupted: the workers are stopped;"), err
    complete = _complete(campaign, out)
    recorded = set(read_manifest(out)["runs"])
    assert len(complete) >= k
    assert complete <= recorded, f"complete on disk, not in the manifest: {complete - recorded}"
    assert f"{len(recorded)} of {len(campaign.runs)} runs are complete" in last
    again = run_campaign(campaign, out, workers=1)
    assert set(again.by_status("skipped")) == recorded
    assert not set(again.by_status("done")) & complete, "a finished run was repeated"
    assert _complete(campaign, out) == {s.name for s in campaign.runs}


def test_the_api_says_what_was_recorded(tmp_path):
    plan = tmp_path / "plan.toml"
    plan.write_text(PLAN, encoding="utf-8")
    campaign = load_campaign(plan)

    def interrupt(progress):
        if progress.done == 3:
            raise KeyboardInterrupt

    with pytest.raises(CampaignInterrupted, match="3 of 8 runs are complete") as exc:
        run_campaign(campaign, tmp_path / "out", workers=1, on_progress=interrupt)
    assert exc.value.exit_code == 130


def test_a_finished_run_whose_answer_was_lost_is_adopted_not_repeated(tmp_path):
    """A worker stopped between writing its artifact and answering: its report is recorded."""
    from shaketest.campaign.run import execute_run, outcome_path

    plan = tmp_path / "plan.toml"
    plan.write_text(PLAN, encoding="utf-8")
    campaign = load_campaign(plan)
    out = tmp_path / "out"
    first = campaign.runs[0]
    assert execute_run(first, str(out)).status == "done"  # its answer never reaches a manifest
    assert outcome_path(out, first.name).is_file()
    result = run_campaign(campaign, out, workers=1)
    assert result.by_status("skipped") == [first.name]
    assert first.name in read_manifest(out)["runs"]
    assert not outcome_path(out, first.name).exists()
