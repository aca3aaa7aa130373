"""`shaketest campaign summary` at 80 columns: one line per run (a variant may take a second),
every number and name whole (issue 23: a name folded over seven lines, numbers cut)."""

import io

from rich.console import Console

from shaketest.cli.campaign import summary_tables


def _rows():
    rows = []
    for k, (record, ctrl, scale) in enumerate([("elcentro", "pid", 1.0),
                                                ("northridge-sylmar-090", "backstepping", 2.0),
                                                ("northridge-sylmar-090", "tvc", 1.0)]):
        rows.append({"name": f"{record}-0.26g-{ctrl}-paper-{k:010d}", "kind": "iterate",
                     "status": "done", "acceptance": "FAIL" if k else "PASS",
                     "record": record, "pga_g": 0.26, "controller": ctrl, "plant": "paper",
                     "friction_scale": scale, "peak_error_fraction": 0.1496,
                     "inband_rms_error_fraction": 0.00097, "correlation": 0.99391,
                     "out_of_band_error_g": 0.00116})
    rows.append({"name": "sine-1hz-0.2g-pid-paper-x", "kind": "sine", "status": "done",
                 "freq_hz": 1.0, "amplitude_g": 0.2, "controller": "pid", "plant": "paper",
                 "acc_thd_fundamental_pct": 9.81, "acc_peak_error_pct": 40.4,
                 "disp_thd_fundamental_pct": 0.04})
    rows.append({"name": "elcentro-0.1g-pid-paper-y", "kind": "iterate", "status": "failed",
                 "record": "elcentro", "pga_g": 0.1, "controller": "pid", "plant": "paper"})
    return rows


def test_summary_fits_80_columns_with_names_and_numbers_whole():
    console = Console(width=80, record=True, file=io.StringIO())
    for part in summary_tables(_rows()):
        console.print(part)
    text = console.export_text()
    lines = text.splitlines()
    assert max(len(line.rstrip()) for line in lines) <= 80
    quake = [line for line in lines if "northridge-sylmar-090 " in line]
    assert len(quake) == 2  # the record whole, on its row's line
    for cell in ("14.96", "0.097", "99.39", "1.16", "FAIL", "backstep."):
        assert cell in quake[0]
    assert any(line.split()[:2] == ["5", "elcentro"] and "failed" in line for line in lines)
    assert any("9.81%" in line and "+40.40%" in line for line in lines)  # the sine table
    for k, row in enumerate(_rows(), 1):  # the full names, numbered as the rows
        assert f"{k:>3} {row['name']}" in text
