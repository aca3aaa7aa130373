"""The simulator's noise drawn a frame ahead is the stream drawn frame by frame (sim_noise.py)."""

from __future__ import annotations

import numpy as np

from shaketest.backends.sim_noise import NoiseStream


def test_a_generators_normals_do_not_depend_on_how_the_draws_are_split():
    whole = np.random.default_rng(5).standard_normal((50_000, 4))
    rng = np.random.default_rng(5)
    parts = np.concatenate([rng.standard_normal((n, 4)) for n in (12_345, 1, 30_000, 7_654)])
    assert np.array_equal(whole, parts)


def test_frames_of_any_size_get_the_streams_next_values_in_order():
    sizes = [5000, 5000, 5000, 1200, 5000, 9000, 9000, 3, 0, 40_000, 40_000, 7]
    want = np.random.default_rng(11).standard_normal((sum(sizes), 4))
    stream = NoiseStream(np.random.default_rng(11), max_ahead=10_000, min_ahead=1000)
    # drawn ahead: 1200 to 9000 rows; the 40 000s, the 3 and the 7 when they play
    got = [stream.take(n) for n in sizes]
    assert all(g.shape == (n, 4) and g.flags.c_contiguous for g, n in zip(got, sizes, strict=True))
    assert np.array_equal(np.concatenate(got), want)


def test_a_noisy_session_repeats_bit_for_bit_whatever_its_frames():
    from shaketest.backends.sim import SimBackend

    n = 12_000  # frames of 4000 samples: 40 000 control samples, drawn ahead
    drive = 0.002 * np.sin(2 * np.pi * 1.5 * np.arange(n) / 1000.0) * np.hanning(n)
    out = []
    for cuts in ((n,), (4000, 4000, 4000), (3500, 4000, 4500)):
        backend = SimBackend("lab", "backstepping", seed=3)
        backend.open()
        parts, start = [], 0
        for n in cuts:
            parts.append(backend.play(drive[start:start + n]).channels["acceleration"])
            start += n
        out.append(np.concatenate(parts))
    assert np.array_equal(out[0], out[1]) and np.array_equal(out[0], out[2])
