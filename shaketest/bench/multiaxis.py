"""Benchmark of the multi-axis kernels: real-time factor of ``biaxial``, ``3dof`` and ``triaxial``.

The scenario is a two-component sine (2 Hz at 0.2 g on X, 1.3 Hz at 0.15 g on Y, after a 1 s
ramp) at the 10 kHz control rate; on ``biaxial`` the rotated specimen is on, on ``3dof`` the
specimen stands off-centre and force balance compensation runs; on ``triaxial`` (six actuators,
six DOF, gravity) Z adds 1.7 Hz at 0.1 g and the specimen stands 0.3 m above the centre. Targets
(issue: multi-axis tables): at least 100× real time for ``biaxial`` and 50× for ``3dof`` and
``triaxial``, one core.
``python -m shaketest.bench.multiaxis`` prints the rows.
"""

from __future__ import annotations

import time

import numpy as np

from ..defaults import BENCH_KERNEL_SCENARIO_S
from ..signals.units import G

SCENARIO_SECONDS = BENCH_KERNEL_SCENARIO_S
REPEATS = 5  # best of: load on a shared machine only ever slows a run down
TARGETS = {"biaxial": 100.0, "3dof": 50.0, "triaxial": 50.0}
SCENARIOS = {"biaxial": {"specimen.enabled": True},
             "3dof": {"specimen.enabled": True, "specimen.position": [0.15, -0.1]},
             "triaxial": {"specimen.enabled": True}}


def _drive(seconds: float, fs: float, dofs) -> np.ndarray:
    t = np.arange(int(seconds * fs)) / fs
    ramp = np.clip(t, 0.0, 1.0)
    sines = {"x": (0.2, 2.0), "y": (0.15, 1.3), "z": (0.1, 1.7)}  # g, Hz

    def column(dof):
        if dof not in sines:  # rotations held
            return np.zeros_like(t)
        a, f = sines[dof]
        return a * G / (2 * np.pi * f) ** 2 * np.sin(2 * np.pi * f * t) * ramp
    return np.column_stack([column(d) for d in dofs])


def multiaxis_rtf(preset: str, controller: str, seconds: float = SCENARIO_SECONDS) -> dict:
    """Real-time factor (simulated s per wall s) of one preset and inner-loop controller."""
    from ..backends.multiaxis_sim import MultiAxisSim
    from ..plant.multiaxis_preset import load_multiaxis

    sim = MultiAxisSim(load_multiaxis(preset, SCENARIOS.get(preset)), controller)
    drive = _drive(seconds, sim.fs, sim.params.dofs)
    t0 = time.perf_counter()
    sim.run(drive[:10])  # first call: loads (or compiles) the kernel
    first_call = time.perf_counter() - t0
    best = best_cpu = float("inf")
    for _ in range(REPEATS):
        sim.reset()
        t0, c0 = time.perf_counter(), time.process_time()
        sim.run(drive)
        best = min(best, time.perf_counter() - t0)
        best_cpu = min(best_cpu, time.process_time() - c0)
    return {"preset": preset, "controller": controller, "actuators": sim.n_act,
            "simulated_s": seconds, "wall_s": best, "real_time_factor": seconds / best,
            # CPU time of this process: what the rate is when the core is not shared
            "cpu_real_time_factor": seconds / max(best_cpu, 1e-9),
            "target": TARGETS.get(preset), "first_call_s": first_call}


def run(presets=("biaxial", "3dof", "triaxial"), controllers=("pid", "backstepping", "tvc"),
        seconds: float = SCENARIO_SECONDS) -> list[dict]:
    """Rows of the multi-axis kernel benchmark, one per preset and controller."""
    return [multiaxis_rtf(p, c, seconds) for p in presets for c in controllers]


def main() -> None:
    for row in run():
        ok = "ok" if row["real_time_factor"] >= row["target"] else "BELOW TARGET"
        print(f"{row['preset']:8s} {row['controller']:13s} {row['real_time_factor']:7.1f}x "
              f"real time ({row['cpu_real_time_factor']:.1f}x per CPU second; target "
              f"{row['target']:.0f}x, {ok}; first call {row['first_call_s']:.2f} s)")


if __name__ == "__main__":
    main()
