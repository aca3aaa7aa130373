"""Stopping the simulated multi-axis table in a chosen frame, and comparing artifacts bit for bit.

:func:`patch_play` wraps :meth:`MultiAxisSimBackend.play` (the per-frame play every MIMO stage
uses): it logs each frame as ``(session seed, frame)`` (a run's pretest has the test's seed,
pass k ``seed + k`` counting the baseline) and, at ``fail``, raises ``exc`` before the frame
moves, or plays the frame and raises an interlock trip ``trip_samples`` into it, as the
simulator's own interlocks do (:class:`~shaketest.backends.multiaxis_sim.MultiAxisTrip`).
:func:`short_test` is the short run the resume and stream tests stop and compare.
"""

import h5py
import numpy as np

from shaketest.backends.multiaxis_backend import MultiAxisSimBackend
from shaketest.backends.multiaxis_sim import MultiAxisResult, MultiAxisTrip
from shaketest.chain.earthquake import EarthquakeTest
from shaketest.chain.framing import frame_bounds
from shaketest.chain.iterate import IterateConfig
from shaketest.chain.pretest import PretestConfig

SHORT = "northridge-sylmar-090"


def short_test(**kw) -> EarthquakeTest:
    """X driven by the 20 s Northridge-Sylmar record at 0.1 g on the biaxial table, a 20 s
    pretest, the diagonal baseline and two passes of three frames; its sessions are seeded 0
    (the pretest), 1 (the baseline), 2 and 3 (passes 1 and 2)."""
    args = dict(record=SHORT, pga_g=0.1, plant="biaxial", axes="x",
                config=IterateConfig(iterations=2, online_update=False, stop_on_stall=False),
                pretest=PretestConfig(duration=20.0, ramp=2.0))
    return EarthquakeTest(**{**args, **kw})


def pass_bounds(art):
    """The frames (start, stop) of a pass of the run in ``art``."""
    return frame_bounds(art.array("reference").shape[0],
                        int(round(art.attrs["parameters"]["config"]["frame_seconds"]
                                  * art.attrs["fs"])))


def _rows(result, start, stop):
    return MultiAxisResult(result.data[start:stop].copy(), result.names, result.units, result.fs)


def patch_play(monkeypatch, fail=None, exc=None, trip_samples=None):
    """Patch the multi-axis backend's ``play``; returns the log of frames played."""
    real, log = MultiAxisSimBackend.play, []

    def play(self, drive):
        seed = self.info.provenance["seed"]
        frame = sum(1 for s, _ in log if s == seed)
        log.append((seed, frame))
        if (seed, frame) != fail:
            return real(self, drive)
        if trip_samples is None:
            raise exc
        result = real(self, drive)
        trip = MultiAxisTrip("a", "displacement", 0.0505, 0.05, "m", trip_samples / result.fs)
        trip.partial = _rows(result, 0, trip_samples)
        trip.ramp_down = _rows(result, trip_samples, trip_samples + 50)
        raise trip

    monkeypatch.setattr(MultiAxisSimBackend, "play", play)
    return log


def stored(path) -> tuple[dict, dict]:
    """Every dataset of an artifact file (data and attributes) and its root attributes but
    ``created``."""
    datasets = {}

    def visit(name, obj):
        if isinstance(obj, h5py.Dataset):
            datasets[name] = (obj[()], {k: str(v) for k, v in obj.attrs.items()})

    with h5py.File(path, "r") as f:
        f.visititems(visit)
        attrs = {k: str(v) for k, v in f.attrs.items() if k != "created"}
    return datasets, attrs


def assert_same_file(a, b) -> None:
    """The two artifacts hold the same datasets, bit for bit, and the same attributes."""
    da, aa = stored(a)
    db, ab = stored(b)
    assert sorted(da) == sorted(db)
    for key, (data, attrs) in da.items():
        assert data.dtype == db[key][0].dtype and np.array_equal(data, db[key][0]), key
        assert attrs == db[key][1], key
    assert aa == ab
