"""The limit check joins a drive to what the table was last commanded, so a jump at its start
(a step from rest) is refused the same way in the simulator and on a rig, before anything moves."""

import numpy as np
import pytest
from fake_backend import FakeBackend

from shaketest.backends.interface import play_drive
from shaketest.errors import LimitError
from shaketest.limits import AT_REST, TableLimits, drive_exceedances, require_within_limits
from shaketest.trace import Trace

FS = 1000.0
LIMITS = TableLimits(stroke=0.05, velocity=0.6, acceleration=60.0, force=22.2e3)
MASS = 200.0
OFFSET = 0.002  # m: a drive held 2 mm off centre


def held_offset(n: int = 100) -> Trace:
    return Trace(np.full(n, OFFSET), FS, "m", "drive")


def test_a_constant_offset_alone_is_within_limits():
    assert drive_exceedances(held_offset(), LIMITS, MASS) == []


def test_joined_to_rest_the_step_is_the_central_difference():
    found = {e.quantity: e for e in drive_exceedances(held_offset(), LIMITS, MASS,
                                                       held=AT_REST)}
    # v(0) = (x[1] - x[-1]) / 2dt = OFFSET·fs/2 = 1 m/s, first drive sample, t = 0
    assert found["velocity"].peak == pytest.approx(OFFSET * FS / 2)
    assert found["velocity"].time == pytest.approx(0.0, abs=1e-12)
    assert set(found) >= {"velocity", "acceleration"}


def test_continuing_from_where_the_table_is_passes():
    assert drive_exceedances(held_offset(), LIMITS, MASS, held=np.full(2, OFFSET)) == []


def test_times_are_from_the_drive_start_when_joined():
    x = np.zeros(1000)
    x[600:] = OFFSET  # a step 0.6 s into the drive
    drive = Trace(x, FS, "m", "drive")
    joined = drive_exceedances(drive, LIMITS, MASS, held=AT_REST)
    assert joined == drive_exceedances(drive, LIMITS, MASS)  # far from the start: no change
    assert joined and all(0.598 <= e.time <= 0.601 for e in joined)  # ±2 central differences


def test_play_drive_refuses_a_drive_that_starts_off_rest_before_moving():
    table = FakeBackend()
    with table:
        with pytest.raises(LimitError, match=r"velocity 1 m/s exceeds 0.6 m/s .* t = 0.000 s"):
            play_drive(table, held_offset())
        assert table.frames == 0 and np.all(table.x == 0)


def test_require_within_limits_assumes_rest_unless_told():
    require_within_limits(held_offset(), LIMITS, MASS, held=np.full(2, OFFSET))
    with pytest.raises(LimitError, match="frame 3 refused"):
        require_within_limits(held_offset(), LIMITS, MASS, what="frame 3")
