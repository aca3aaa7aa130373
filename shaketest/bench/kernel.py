"""Benchmark of the simulation kernel against a straightforward scipy ``solve_ivp`` loop.

The scenario is the paper's sine test (2 Hz, 0.2 g) on the ``paper`` preset at the 10 kHz
control rate. The baseline integrates the same plant (all states, bristle z included, no
splitting) with ``solve_ivp(method="LSODA")`` over each control interval with u held, calling
the same compiled control laws; it is what one would write first, kept here to show the ratio.
"""

from __future__ import annotations

import time

import numpy as np

from ..defaults import BENCH_KERNEL_BASELINE_S, BENCH_KERNEL_REPEAT_S, BENCH_KERNEL_SCENARIO_S
from ..signals.units import G

SCENARIO_SECONDS = BENCH_KERNEL_SCENARIO_S
REPEATS = 7  # at least this many timed runs, best taken: noise only ever slows a run down
REPEAT_SECONDS = BENCH_KERNEL_REPEAT_S  # and keep repeating for this long
BASELINE_SECONDS = BENCH_KERNEL_BASELINE_S


def _sine(seconds: float, fs: float) -> np.ndarray:
    t = np.arange(int(seconds * fs)) / fs
    amp = 0.2 * G / (2 * np.pi * 2.0) ** 2
    return amp * np.sin(2 * np.pi * 2.0 * t) * np.clip(t, 0.0, 1.0)


def kernel_rtf(controller: str, seconds: float = SCENARIO_SECONDS) -> dict:
    """Real-time factor of the compiled closed loop (simulated s per wall s), one core."""
    from ..backends.sim import SimBackend
    from ..plant import kernel

    backend = SimBackend("paper", controller)
    backend.open()
    t0 = time.perf_counter()
    backend.play(np.zeros(10))  # first call: loads the compiled kernel from numba's cache
    first_call = time.perf_counter() - t0
    stats = kernel.run_frame.stats
    drive = _sine(seconds, backend.info.fs)
    best, runs, until = float("inf"), 0, time.perf_counter() + REPEAT_SECONDS
    while runs < REPEATS or time.perf_counter() < until:
        backend.open()
        t0 = time.perf_counter()
        backend.play(drive)
        best = min(best, time.perf_counter() - t0)
        runs += 1
    return {"controller": controller, "simulated_s": seconds, "wall_s": best, "runs": runs,
            "real_time_factor": seconds / best, "first_call_s": first_call,
            "cache_hits": int(sum(stats.cache_hits.values())),
            "cache_misses": int(sum(stats.cache_misses.values()))}


def baseline_rtf(controller: str, seconds: float = BASELINE_SECONDS) -> dict:
    """Real-time factor of the naive ``solve_ivp`` implementation of the same loop."""
    from scipy.integrate import solve_ivp

    from ..backends.sim_pack import command_filter
    from ..control import registry
    from ..control.lugre import psi
    from ..plant.presets import load_preset

    plant = load_preset("paper")
    h, f, m = plant.hydraulics, plant.friction, plant.payload.total_mass
    stiff = 4 * h.bulk_modulus / h.volume
    code = registry.get(controller).code()
    cp = code.parameter_vector(plant.gains[controller], plant)
    cs = np.zeros(max(code.state_size, 1))
    dt = 1.0 / plant.timing.control_rate
    ad, bd = command_filter(plant.timing.reference_filter, dt)
    n_ctrl = int(plant.timing.control_rate / plant.timing.data_rate)

    def rhs(_t, x, u):
        y, v, p, z = x
        zdot = v - psi(v, f.sigma0, f.coulomb, f.static, f.stribeck_velocity) * z
        friction = f.sigma0 * z + f.sigma1 * zdot + f.sigma2 * v
        return [v, (h.piston_area * p - friction) / m,
                stiff * (h.flow_gain * u - h.piston_area * v - h.flow_pressure_coeff * p), zdot]

    drive = _sine(seconds, plant.timing.data_rate)
    x = np.zeros(4)
    rf = np.zeros(4)
    acc = 0.0
    prev = 0.0
    t0 = time.perf_counter()
    for d_k in drive:
        for i in range(n_ctrl):
            u = code.step(x[0], x[1], x[2], acc, *rf, cp, cs, dt)
            sol = solve_ivp(rhs, (0.0, dt), x, method="LSODA", args=(u,), rtol=1e-6,
                            atol=[1e-9, 1e-7, 1.0, 1e-10])
            x = sol.y[:, -1]
            acc = rhs(0.0, x, u)[1]
            rf = ad @ rf + bd * (prev + (d_k - prev) * (i + 1) / n_ctrl)
        prev = d_k
    wall = time.perf_counter() - t0
    return {"controller": controller, "simulated_s": seconds, "wall_s": wall,
            "real_time_factor": seconds / wall}


def run(controllers=None) -> list[dict]:
    """Rows of the kernel benchmark: compiled RTF, baseline RTF and their ratio (every
    registered controller unless ``controllers`` names some)."""
    from ..control import registry

    rows = []
    if controllers is None:
        controllers = registry.names()
    for c in controllers:
        fast = kernel_rtf(c)
        slow = baseline_rtf(c)
        rows.append({**fast, "baseline_real_time_factor": slow["real_time_factor"],
                     "speedup_vs_solve_ivp": fast["real_time_factor"]
                     / slow["real_time_factor"]})
    return rows
