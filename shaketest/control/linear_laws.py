"""The inner-loop laws on phasors, friction off: what ``plant.linear`` closes the loop with.

Each law maps the measured [Y, V, A, P] (per unit of whatever drives them), the previous
sample's valve command and the filtered command R (m) to the valve command U at s = j2πf. With
friction off every controller is linear, so ``plant.linear`` closes the loop by superposition
(docs/control-design.md §4). Each law is evaluated as the kernel's per-sample updates compute
it (integrators and filters as their discrete updates on phasors), so the analytic FRF matches
the simulator to well under 1 %.

A law has the signature ``law(plant, gains, meas, u_prev, r, s) -> U`` and is named by its
controller's ``linear_law`` in :mod:`shaketest.control.registry`.
"""

from __future__ import annotations

import math

import numpy as np


def euler(inp, w, s, dt):
    """x of the kernel's update x_k = x_{k−1} + dt (in_k − w x_{k−1}) on phasors (≈ in/(s + w))."""
    return dt * inp / (1 - np.exp(-s * dt) * (1 - w * dt))


def integral(s, dt):
    """The laws' discrete integrator Σ e dt on phasors (the new sample enters next step), ≈ 1/s."""
    return dt * np.exp(-s * dt) / (1 - np.exp(-s * dt))


def estimates(gains, model: dict, meas, u_prev, s, dt):
    """ŷ, v̂, p̂ and the d̂ the law uses with its rate (docs/control-design.md §2–3), on phasors
    (raw where a corner is 0), each as the kernel's per-sample update computes it."""
    y, v, a, p = meas
    wy, wv, wp, wd = (getattr(gains, f"{n}", 0.0) * 2 * math.pi for n in (
        "position_filter", "velocity_filter", "pressure_filter", "load_observer"))
    v_hat = euler(a + wv * v, wv, s, dt) if wv > 0 else v
    y_hat = euler(v_hat + wy * y, wy, s, dt) if wy > 0 else y
    p_hat = p
    if wp > 0:
        p_hat = euler(model["k4"] * v_hat + model["k6"] * u_prev + wp * p, wp - model["k5"], s,
                      dt)
    d_new = euler(wd * (a - model["k2"] * p_hat), wd, s, dt) if wd > 0 else 0 * s
    z1 = np.exp(-s * dt)
    return y_hat, v_hat, p_hat, z1 * d_new, d_new * (1 - z1) / dt


def pid_law(plant, gains, meas, u_prev, r, s):
    """PID (``control.pid``): kp e + ki Σe dt + kd (r′ − v), e = r − ŷ."""
    dt = 1.0 / plant.timing.control_rate
    y_hat = estimates(gains, {}, meas, u_prev, s, dt)[0]
    e = r - y_hat
    return gains.kp * e + gains.ki * e * integral(s, dt) + gains.kd * (s * r - meas[1])


def tvc_law(plant, gains, meas, u_prev, r, s):
    """Three-variable control (``control.tvc``) with its model-based feedforward."""
    dt = 1.0 / plant.timing.control_rate
    r0, r1, r2, r3 = r, s * r, s**2 * r, s**3 * r
    y_hat, v_hat = estimates(gains, {}, meas, u_prev, s, dt)[:2]
    h, m = plant.controller_hydraulics, plant.controller_mass
    ff = 1.0 if gains.feedforward else 0.0
    kq, area = h.flow_gain, h.piston_area
    forward = ff * (area / kq * r1 + h.flow_pressure_coeff * m / (area * kq) * r2
                    + h.volume * m / (4 * h.bulk_modulus * area * kq) * r3)
    return (gains.kd * (r0 - y_hat) + gains.kv * (r1 - v_hat) + gains.ka * (r2 - meas[2])
            + forward)


def backstepping_law(plant, gains, meas, u_prev, r, s):
    """Backstepping (docs/theory.md §3.3.3) with σ's zero (β0 = β1 = β2 = 0, ψ = 0), the
    estimates of §2 and the load term d̂ of §3; the controller's own mass gives k2 = A_p/m_c."""
    dt = 1.0 / plant.timing.control_rate
    r0, r1, r2, r3 = r, s * r, s**2 * r, s**3 * r
    g = gains
    k = plant.controller_k_coefficients()
    y, v, p, d, d_rate = estimates(g, k, meas, u_prev, s, dt)
    e1 = y - r0
    e2 = v - r1 + g.c1 * e1 + g.c2 * e1 * integral(s, dt)
    phi1 = -(1 + g.c2) * e1 - g.c3 * e2 - d - g.c1 * (v - r1) + r2
    e3 = k["k2"] * p - phi1
    phi2 = (-(1 + g.c2 + g.c1 * g.c3) * (v - r1) - g.c2 * g.c3 * e1 + (g.c1 + g.c3) * r2 + r3
            - d_rate)
    dphi = -(g.c1 + g.c3)
    u = (-g.c4 * e3 - g.lambda2 * e2 - k["k2"] * k["k4"] * v - k["k2"] * k["k5"] * p + phi2
         + dphi * (k["k2"] * p + d))
    return u / (k["k2"] * k["k6"])
