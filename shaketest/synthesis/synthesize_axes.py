"""Statistically independent components for a simultaneous multi-axis test
(docs/qualification-spectra.md §5).

:func:`synthesize_components` makes one spectrum-compatible motion per axis with
:func:`shaketest.synthesis.synthesize.synthesize`, each fitted to its own axis of the table
(:func:`axis_tables`), from its own random phases: the first axis from ``seed``, each next one
from the next seed not yet used. A random-phase motion's correlation with another drawn from
other phases scatters about 0 by about 1/√(the motion's independent samples); the matching keeps
the phases, so the fitted motions stay near it. Every new component is checked against the
ones before it (:mod:`shaketest.signals.independence`: |ρ| ≤ 0.3 and mean coherence ≤ 0.5
over the RRS's band) and drawn again from the next seed when it is not independent, up to
:data:`~shaketest.defaults.SYNTHESIS_INDEPENDENCE_DRAWS` times. The result reports every pair's
figures and the seeds used.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ..defaults import (
    ACCEPT_AXES_COHERENCE,
    ACCEPT_AXES_CORRELATION,
    CONTROLLER,
    SEED,
    SYNTHESIS_DURATION_S,
    SYNTHESIS_INDEPENDENCE_DRAWS,
    SYNTHESIS_STRONG_S,
)
from ..signals.independence import pair_independence
from .rrs import RRS
from .synthesize import Synthesis, synthesize


@dataclass
class ComponentsSynthesis:
    """One motion per axis and their independence.

    Parameters
    ----------
    components : dict
        Axis -> :class:`~shaketest.synthesis.synthesize.Synthesis`.
    pairs : list of PairIndependence
        Every pair of the fitted motions, in axis order.
    draws : dict
        Axis -> phases drawn until it was independent of the axes before it (1: the first).
    """

    components: dict
    pairs: list
    draws: dict = field(default_factory=dict)
    max_correlation: float = ACCEPT_AXES_CORRELATION
    max_coherence: float = ACCEPT_AXES_COHERENCE

    @property
    def independent(self) -> bool:
        return all(p.independent(self.max_correlation, self.max_coherence) for p in self.pairs)

    @property
    def seeds(self) -> dict:
        return {a: s.seed for a, s in self.components.items()}

    def lines(self) -> list[str]:
        """One line per pair, for the motion files' headers and the output."""
        bounds = (self.max_correlation, self.max_coherence)
        return [f"independence {p.text()}: "
                f"{'independent' if p.independent(*bounds) else 'NOT independent'} "
                f"(|correlation| <= {bounds[0]:g}, coherence <= {bounds[1]:g})"
                for p in self.pairs]

    def as_dict(self) -> dict:
        return {"components": {a: s.as_dict() for a, s in self.components.items()},
                "seeds": self.seeds, "draws": dict(self.draws),
                "independence": {"passed": self.independent,
                                 "max_correlation": self.max_correlation,
                                 "max_coherence": self.max_coherence,
                                 "pairs": [p.as_dict() for p in self.pairs]}}


def _pair(a: Synthesis, b: Synthesis, axes, band):
    n = min(a.motion.npts, b.motion.npts)  # both start at the motion's time 0
    return pair_independence(a.motion.data[:n], b.motion.data[:n], a.motion.fs, axes, band)


def judged_band(rrs: dict) -> tuple[float, float]:
    """The band every RRS covers, Hz: where the components' coherence is averaged."""
    return (max(float(r.band[0]) for r in rrs.values()),
            min(float(r.band[1]) for r in rrs.values()))


def synthesize_components(rrs: dict, tables: dict, duration: float = SYNTHESIS_DURATION_S,
                          strong: float = SYNTHESIS_STRONG_S, seed: int = SEED,
                          draws: int = SYNTHESIS_INDEPENDENCE_DRAWS) -> ComponentsSynthesis:
    """Independent motions for ``rrs`` (axis -> RRS), each fitted to ``tables[axis]`` (the
    table keywords of :func:`~shaketest.synthesis.synthesize.synthesize`: limits, fs_out,
    moving_mass, friction_force, specimen); module doc. A component still dependent after
    ``draws`` phases is kept, and the result says so (``independent`` False)."""
    band = judged_band(rrs)
    done, used, next_seed = {}, {}, seed
    for axis, r in rrs.items():
        for k in range(1, draws + 1):  # noqa: B007 (k: the draws it took, kept below)
            syn = synthesize(r, duration, strong, next_seed, **tables[axis])
            next_seed += 1
            if all(_pair(done[a], syn, (a, axis), band).independent() for a in done):
                break
        done[axis], used[axis] = syn, k
    axes = list(done)
    pairs = [_pair(done[p], done[q], (p, q), band)
             for i, p in enumerate(axes) for q in axes[i + 1:]]
    return ComponentsSynthesis(done, pairs, used)


def axis_tables(plant: str, axes, controller: str = CONTROLLER) -> dict:
    """Axis -> the table keywords of :func:`synthesize` for ``plant``: a single-axis table's
    own for every axis; on a multi-axis table each axis's envelope (its actuators' stroke,
    velocity and acceleration, its force less the dead weight on Z) and the moving mass."""
    from ..plant.multiaxis_preset import is_multiaxis, load_multiaxis

    if not is_multiaxis(plant):
        from ..backends import make_backend

        t = make_backend("sim", plant=plant, controller=controller).describe()
        one = {"limits": t.limits, "fs_out": t.fs, "moving_mass": t.moving_mass,
               "friction_force": t.friction_force, "specimen": t.specimen}
        return {a: dict(one) for a in axes}
    from ..backends.multiaxis_backend import MultiAxisSimBackend
    from ..chain.components import axis_limits

    params = load_multiaxis(plant)
    info = MultiAxisSimBackend(params, controller).describe()
    return {a: {"limits": axis_limits(info, a), "fs_out": info.fs,
                "moving_mass": params.total_mass} for a in axes}


def rrs_for_axes(horizontal: RRS, vertical: RRS | None, axes) -> dict:
    """Axis -> RRS: the horizontal one on x and y, the vertical on z."""
    return {a: (vertical if a == "z" and vertical is not None else horizontal) for a in axes}
