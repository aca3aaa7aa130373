"""Backstepping on one actuator of a planar bearing: the LuGre model of the bristle vector.

The single-axis law (:mod:`.backstepping`, docs/theory.md §3.3) models the friction on the
actuator's own stroke rate ``v``: its bristles relax at ψ(v) and its friction flips through a
full ±F_c whenever ``v`` crosses zero. On a planar bearing (docs/multiaxis.md §1) the platen has
one bristle vector relaxing at ψ(|v|) of the speed of the velocity vector, and the friction on an
actuator's line is the projection ``F(|v|) v_n/|v|``: while the other axis slides, the component
on this line passes smoothly through zero. The controller here is that law with its observers
projected on the actuator's line (docs/multiaxis.md §5):

    ζ' = v − ψ(s) ζ,     s = sqrt(v² + v_t²),     ∂ψ/∂v = ψ'(s) v/s
    ẑ0 = ζ + η0,   η0' = ι0 − ψ(v) η0,          ẑ1' = v − ψ(s) ẑ1 + ι1

``ζ`` is the model's projected bristle (slot ``ZB``); the stiffness observer's correction
``η0`` relaxes at ψ of the actuator's own stroke rate, as in the single-axis law, not at ψ of
the speed: at ψ(s) it would carry the correction's quasi-static part ι0/ψ(s) into the friction
estimate, a gain on the loop's error that the other axis's speed sets and that jumps up at each
of its reversals (docs/multiaxis.md §5). ``v_t`` is the measured platen velocity normal to the
actuator's line; the multi-axis kernel writes it into the slot ``VT`` of the controller state
before every step. With ``v_t = 0`` the step is :func:`.backstepping.backstepping_step` bit for
bit. Everything else (gains, parameter vector, estimators, observer slots) is the single-axis
law's.
"""

from __future__ import annotations

from numba import njit

from .backstepping import EST, STATE_SIZE, backstepping_law, backstepping_step
from .jit_cache import configure as _configure_jit_cache
from .lugre import planar_psi_and_prime  # noqa: F401  (the law of this module, docs)

_configure_jit_cache()  # before any @njit: numba picks its cache folder at decoration

#: slot of the measured normal velocity v_t (m/s), written by the kernel each control sample
VT = STATE_SIZE
#: slot of the model's projected bristle ζ (m), the observers' uncorrected part
ZB = STATE_SIZE + 1
PLANAR_STATE_SIZE = STATE_SIZE + 2


@njit(cache=True, error_model="numpy")
def planar_backstepping_step(ym, vm, pm, am, r0, r1, r2, r3, cp, cs, dt):
    """One control sample of :func:`.backstepping.backstepping_step` with ψ of the speed.

    Same law, parameters and state as the single-axis step (docs/theory.md §3.3.6); the only
    change is ψ and ∂ψ/∂v from :func:`.lugre.planar_psi_and_prime` with ``v_t = cs[VT]``, and
    ẑ0's correction relaxing at ψ(v) apart from the bristle ζ = ``cs[ZB]`` (module doc). The
    law treats ``v_t`` as a measured input: the term ∂φ1/∂v_t · v_t' is left out (it is the
    other axis's acceleration times b2 ẑ1 ∂ψ/∂v_t, of the size of the modelling error the
    load estimate absorbs).
    """
    return backstepping_law(ym, vm, pm, am, r0, r1, r2, r3, cp, cs, cs[EST:STATE_SIZE], cs[VT],
                            cs[ZB:ZB + 1], dt)


def planar_variant(step):
    """(step, state size, ``VT`` slot) of the planar-bearing law for a single-axis ``step``.

    None when the law has no friction model to generalise (PID, TVC): the multi-axis backend
    then runs the single-axis step as it is (docs/multiaxis.md §5).
    """
    if step is backstepping_step:
        return planar_backstepping_step, PLANAR_STATE_SIZE, VT
    return None
