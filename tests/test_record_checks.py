"""Record files a user brings: units stated in free text, CSMIP Volume 1 and 2 (fixed-width
fields that touch), the samples checked before the units are asked for, and what cannot be an
earthquake record (too short, or starting at t = 7 s) refused before anything is played."""

from pathlib import Path

import numpy as np
import pytest
from cli_helpers import run_cli

from shaketest.chain.conditioning import condition
from shaketest.errors import InputError
from shaketest.signals.records import read_record
from shaketest.signals.units import G

DATA = Path(__file__).parent / "data" / "records"


def burst(n: int, dt: float) -> np.ndarray:
    """The made-up CSMIP files' motion (tests/data/records/README.md), peak 1."""
    t = np.arange(n) * dt
    env = (t / 2.0) ** 2 * np.exp(-t / 2.0)
    a = env * np.sin(2 * np.pi * 2.5 * t) + 0.4 * env * np.sin(2 * np.pi * 7.0 * t + 1.0)
    return a / np.max(np.abs(a))


def _write(tmp_path, name, text) -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_units_named_in_a_free_text_header_line(tmp_path):
    rows = "".join(f"{0.01 * i:.2f} {0.1 * np.sin(i / 7):.6f}\n" for i in range(500))
    tr = read_record(_write(tmp_path, "r.txt", "Station XYZ, made up\n"
                            "Units: time [s], acceleration [g]\n" + rows))
    assert tr.meta["original_units"] == "g"
    assert tr.data[7] == pytest.approx(0.1 * np.sin(1.0) * G, abs=0.5e-6 * G)


def test_csmip_volume_2_is_read_with_fixed_width_fields():
    tr = read_record(DATA / "X0001-made-up.V2")
    assert tr.meta["format"] == "csmip" and tr.meta["volume"] == "V2"
    assert tr.fs == pytest.approx(100.0) and tr.npts == 1200
    # 95 cm/s² at the peak, written with 6 decimals: within half a unit of the last digit
    np.testing.assert_allclose(tr.data, 0.95 * burst(1200, 0.01), rtol=0, atol=0.5e-8)
    assert tr.meta["original_units"] == "cm/sec2"


def test_csmip_volume_1_time_pairs_in_touching_fields():
    text = (DATA / "X0002-made-up.V1").read_text()
    assert ".4779007-999.00000" in text and "0.200-.00162" in text  # fields that touch
    tr = read_record(DATA / "X0002-made-up.V1")
    assert tr.meta["volume"] == "V1" and tr.meta["original_units"] == "g/10"
    assert tr.fs == pytest.approx(50.0) and tr.npts == 1000
    np.testing.assert_allclose(tr.data, 0.9 * burst(1000, 0.02) * G / 10, rtol=0,
                               atol=0.5e-5 * G / 10)


def test_a_truncated_csmip_file_is_refused_naming_the_line(tmp_path):
    lines = (DATA / "X0001-made-up.V2").read_text().splitlines()
    path = _write(tmp_path, "cut.V2", "\n".join(lines[:100]) + "\n")
    with pytest.raises(InputError, match=r"cut.V2, line 46: 1200 points announced, 432 found"):
        read_record(path)


def test_csmip_units_given_that_differ_from_the_file_are_refused():
    with pytest.raises(InputError, match="file states units 'g/10' but 'g' was given"):
        read_record(DATA / "X0002-made-up.V1", units="g")


def test_records_show_reads_a_csmip_file(capsys):
    code, out, err = run_cli(["records", "show", DATA / "X0002-made-up.V1", "--json"], capsys)
    assert code == 0, err
    assert '"format": "csmip"' in out


@pytest.mark.parametrize(("name", "rows", "message"), [
    ("nan.txt", [(0.01 * i, "nan" if i == 5 else "0.1") for i in range(50)],
     "line 6: NaN or inf sample"),
    ("backwards.txt", [(0.03 if i == 7 else 0.01 * i, "0.1") for i in range(50)],
     "line 8: time does not increase"),
    ("uneven.txt", [(0.01 * i + (0.004 if i == 9 else 0), "0.1") for i in range(50)],
     "line 10: irregular time step"),
])
def test_a_file_without_units_is_checked_before_its_units_are_asked_for(tmp_path, name, rows,
                                                                         message):
    path = _write(tmp_path, name, "".join(f"{t:.3f} {a}\n" for t, a in rows))
    with pytest.raises(InputError, match=message):
        read_record(path)


def _record(tmp_path, t0: float, n: int, dt: float = 0.01) -> Path:
    rows = "".join(f"{t0 + dt * i:.3f} {0.1 * np.sin(2 * np.pi * i * dt)}\n" for i in range(n))
    return _write(tmp_path, f"r{t0:g}-{n}.txt", "# units: g\n" + rows)


def test_ten_samples_from_seven_seconds_are_not_an_earthquake(tmp_path, capsys):
    path = _record(tmp_path, 7.0, 10)
    code, _, err = run_cli(["iterate", "--record", path, "--iterations", "1",
                            "--output", tmp_path / "run.h5"], capsys)
    assert code == 2
    assert "10 samples, 0.1 s, shorter than one period of the 0.25 Hz high-pass corner" in err
    assert not (tmp_path / "run.h5").exists()


def test_a_record_starting_late_is_refused_and_pre_event_samples_are_not(tmp_path):
    late = read_record(_record(tmp_path, 7.0, 2000))
    with pytest.raises(InputError, match="its time column starts at t = 7 s"):
        condition(late, 0.1)
    early = read_record(_record(tmp_path, -2.0, 2000))
    assert condition(early, 0.1).pga == pytest.approx(0.1 * G)
