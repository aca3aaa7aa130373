"""A controller that a commissioned TABLE.toml marks not designed is refused, before anything is
written or moves, by every command that plays it, by a campaign and by a qualification plan;
``--allow-undesigned`` (``allow_undesigned = true``) plays it anyway (docs/commissioning.md
§6.5)."""

import pytest
from cli_helpers import run_cli

from shaketest.plant.table import not_designed, refuse_not_designed

LIMITING = "crossover: trips or diverges on the twin"


def write_table(folder, met=False):
    """A TABLE.toml on lab whose commissioning marks backstepping designed or not."""
    path = folder / "TABLE.toml"
    path.write_text(f'base = "lab"\n[commissioning.margins.pid]\nmet = true\n'
                    f'[commissioning.margins.tvc]\nmet = true\n'
                    f'[commissioning.margins.backstepping]\nmet = {str(met).lower()}\n'
                    f'limiting = "{LIMITING}"\n')
    return path


def test_the_verdict_is_read_from_the_table_of_a_spec(tmp_path):
    table = write_table(tmp_path)
    found = not_designed(f"lab@{table}", "backstepping")
    assert found.limiting == LIMITING and found.designed == ("pid", "tvc")
    assert not_designed(str(table), "backstepping") is not None  # the twin: the same file
    assert not_designed(f"lab@{table}", "pid") is None
    assert not_designed("lab", "backstepping") is None  # no commissioning, nothing to refuse
    assert not_designed(f"lab@{write_table(tmp_path, met=True)}", "backstepping") is None


def test_the_refusal_names_the_file_the_controller_the_part_and_both_fixes(tmp_path):
    from shaketest.errors import InputError

    table = write_table(tmp_path)
    with pytest.raises(InputError) as exc:
        refuse_not_designed(f"lab@{table}", "backstepping")
    text = str(exc.value)
    assert "\n" not in text
    for part in (str(table), "backstepping", LIMITING, "pid or tvc", "--allow-undesigned"):
        assert part in text
    refuse_not_designed(f"lab@{table}", "backstepping", allow=True)  # the override


@pytest.mark.parametrize("command", [
    ["iterate", "--record", "elcentro"], ["sine", "--freq", "2"], ["sweep"],
    ["beat", "--freq", "5", "--amplitude", "0.05"], ["pretest"]])
def test_every_command_refuses_it_before_writing_anything(tmp_path, capsys, command):
    table = write_table(tmp_path)
    out = tmp_path / "run.h5"
    code, _, err = run_cli([*command, "--plant", "lab", "--table", table, "--controller",
                            "backstepping", "-o", out], capsys)
    assert code == 2 and "not designed" in err and LIMITING in err
    assert not out.exists()


def test_play_refuses_it_too(tmp_path, capsys):
    table = write_table(tmp_path)
    drive = tmp_path / "drive.csv"
    drive.write_text("t,x\n" + "".join(f"{i / 1000},0.0\n" for i in range(200)))
    code, _, err = run_cli(["play", drive, "--units", "m", "--plant", "lab", "--table", table,
                            "--controller", "backstepping", "-o", tmp_path / "p.h5"], capsys)
    assert code == 2 and "not designed" in err


def test_the_override_plays_it(tmp_path, capsys):
    table = write_table(tmp_path)
    code, _, err = run_cli(["sine", "--freq", "2", "--amplitude", "0.02", "--plant", "lab",
                            "--table", table, "--controller", "backstepping",
                            "--allow-undesigned", "-o", tmp_path / "s.h5"], capsys)
    assert code in (0, 1), err  # played (judged pass or fail), not refused
    assert (tmp_path / "s.h5").exists()


def test_a_campaign_refuses_it_at_its_table_key_unless_allowed(tmp_path):
    from shaketest.campaign.inputs import InputCache
    from shaketest.campaign.keys import run_keys

    write_table(tmp_path)
    params = {key: k.default for key, k in run_keys().items()}
    params.update(kind="sine", freq_hz=2.0, amplitude_g=0.1, plant="lab", table="TABLE.toml",
                  controller="backstepping")
    where = []

    class Loc:
        def __init__(self, key):
            where.append(key)

        def error(self, message):
            return ValueError(message)

    cache = InputCache(tmp_path)
    with pytest.raises(ValueError, match="allow_undesigned = true"):
        cache.resolve(params, Loc)
    assert where[-1] == "table"
    cache.resolve({**params, "allow_undesigned": True}, Loc)
    cache.resolve({**params, "controller": "pid"}, Loc)


def test_a_qualification_plan_refuses_it_unless_allowed(tmp_path):
    from shaketest.errors import InputError
    from shaketest.qualify.plan import read_plan

    write_table(tmp_path)
    text = ('[table]\nplant = "lab@TABLE.toml"\ncontroller = "backstepping"\n{}'
            '[rrs]\nstandard = "ac156"\nsds = 1.0\nz_over_h = 0.0\n')
    (tmp_path / "plan.toml").write_text(text.format(""))
    with pytest.raises(InputError, match=r"\[table\] allow_undesigned = true"):
        read_plan(tmp_path / "plan.toml")
    (tmp_path / "plan.toml").write_text(text.format("allow_undesigned = true\n"))
    plan = read_plan(tmp_path / "plan.toml")
    assert plan.table["plant"].endswith("TABLE.toml") and plan.table["allow_undesigned"]
