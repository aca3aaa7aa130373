"""Staged levels: the iteration run at reduced levels of the record, then at full level
(``shaketest iterate --levels 25%,50%,100% [--final]``; docs/theory.md §9).

A lab cannot iterate at full level on a specimen it is meant to damage once. The passes are
therefore played level by level: at level a (a fraction of the conditioned record) the
reference is a·r, and up to ``--iterations`` passes are played there (``--until`` and the
stall stop apply within the level). With ``final`` the last level (100 %) is played exactly
once, with the drive predicted from the levels below.

The first drive of a level above the first is predicted, not scaled: from the best pass of
each lower level j the drive-to-acceleration FRF Hⱼ(f) is measured (Welch, the pretest's
grid); with two or more lower levels H is extrapolated linearly in level to the new level a,

    H_a = H_k + (a − a_k) (H_k − H_{k−1}) / (a_k − a_{k−1}),           (9.1)

(k the highest lower level; with one lower level H_a = H_k), and its ratio ρ = H_a/H_k, kept
where both levels' coherence is at least ``FRAME_COHERENCE_MIN`` and limited to
|ρ − 1| ≤ ``LEVEL_PREDICTION_MAX_CHANGE``, corrects both the drive and the running inverse:

    d_a = s ρ⁻¹ ∗ d_k + β h⁻¹_a ∗ (s e_k),   H⁻¹_a = H⁻¹ / ρ,   s = a / a_k,     (9.2)

with e_k the acceleration error left by level k's best pass (double-integrated as between
passes, :func:`shaketest.chain.iterate.double_integral`) and h⁻¹_a the running inverse
corrected by ρ. A linear table and specimen give ρ = 1 (up to the estimates' scatter) and
(9.2) is the run-to-run update of the scaled drive; a specimen that softens with amplitude
shows it as a drift of H between the lower levels, which (9.1) carries on.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..defaults import FRAME_COHERENCE_MIN, LEVEL_PREDICTION_MAX_CHANGE, LEVEL_RHO_SMOOTH_BINS
from ..errors import InputError
from ..signals.trace import Trace


@dataclass(frozen=True)
class Staging:
    """The levels of a staged run (fractions of the record's level, rising, the last ≤ 1) and
    whether the last (then 100 %) is one final pass."""

    fractions: tuple
    final: bool = False
    #: False: a level's first drive is the lower level's scaled (ρ = 1 in eq. 9.2), what the
    #: benchmark compares the prediction with (``shaketest bench --only yielding``)
    predict: bool = True

    def passes_at(self, i: int, iterations: int) -> int:
        """Most passes at level ``i``: one for the final level, else ``iterations``."""
        return 1 if self.final and i == len(self.fractions) - 1 else iterations

    def as_dict(self) -> dict:
        d = {"fractions": [float(a) for a in self.fractions], "final": bool(self.final)}
        if not self.predict:
            d["predict"] = False
        return d

    @classmethod
    def of(cls, d: dict | None) -> Staging | None:
        return None if not d else cls(tuple(float(a) for a in d["fractions"]),
                                      bool(d.get("final", False)), bool(d.get("predict", True)))

    def label(self, i: int) -> str:
        tail = " (final)" if self.final and i == len(self.fractions) - 1 else ""
        return f"{pct(self.fractions[i])}{tail}"


def pct(fraction: float) -> str:
    """A level as the user gives it: ``25 %``."""
    return f"{100 * fraction:g} %"


def parse_levels(text: str | None, final: bool = False) -> Staging | None:
    """``--levels 25%,50%,100%`` (and ``--final``) as a :class:`Staging`; None without levels.

    Raises
    ------
    InputError
        One line naming the option and the fix: a level not in (0, 100] %, levels not rising,
        ``--final`` without levels, with one level only or with a last level below 100 %.
    """
    if text is None:
        if final:
            raise InputError("--final needs --levels (e.g. --levels 25%,50%,100% --final)")
        return None
    fractions = []
    for item in text.split(","):
        word = item.strip()
        try:
            value = float(word.removesuffix("%").strip())
        except ValueError:
            raise InputError(f"--levels {text}: '{word}' is not a level; give percentages of "
                             "the record's level, e.g. --levels 25%,50%,100%") from None
        if not (np.isfinite(value) and 0.0 < value <= 100.0):
            raise InputError(f"--levels {text}: {word} is outside (0, 100] %; each level is a "
                             "percentage of the record's level, above 0 and at most 100")
        fractions.append(value / 100.0)
    if any(b <= a for a, b in zip(fractions, fractions[1:], strict=False)):
        raise InputError(f"--levels {text}: the levels must rise strictly, e.g. "
                         "--levels 25%,50%,100%")
    if final and (len(fractions) < 2 or fractions[-1] != 1.0):
        raise InputError(f"--levels {text} --final: the final run plays 100 % once after "
                         "staged levels below it; end the levels with 100%, e.g. "
                         "--levels 25%,50%,100% --final")
    return Staging(tuple(fractions), final)


def level_reference(run, level: float) -> tuple[Trace, Trace]:
    """The reference acceleration and displacement at ``level`` (the run's, scaled)."""
    if level == 1.0:
        return run.reference, run.reference_displacement
    cache = level_cache(run, level)
    if "level_reference" not in cache:  # beside what compute_metrics keeps there
        cache["level_reference"] = (
            run.reference.with_data(level * run.reference.data),
            run.reference_displacement.with_data(level * run.reference_displacement.data))
    return cache["level_reference"]


def level_cache(run, level: float) -> dict:
    """What the metrics of the passes at ``level`` share (the run's own cache at 100 %)."""
    if level == 1.0:
        return run.metrics_cache
    return run.metrics_cache.setdefault(("level", float(level)), {})


@dataclass(frozen=True)
class LevelState:
    """Where a staged run stands: the level now due (None: all done) and each level's passes."""

    current: int | None
    passes: list
    reasons: list


def level_state(run) -> LevelState:
    """Each level's complete passes and the first level whose passes are not all played."""
    from .update import stop_reason

    st, cfg = run.staging, run.config
    passes = [[it for it in run.completed if it.level == a] for a in st.fractions]
    reasons, current = [], None
    for i, here in enumerate(passes):
        errors = [it.metrics.bands.inband_rms_error for it in here]
        why = stop_reason(errors, cfg.until, st.passes_at(i, cfg.iterations), cfg.stop_on_stall)
        reasons.append(why)
        if why is None and current is None:
            current = i
    return LevelState(current, passes, reasons)


def staged_stop_reason(run) -> str | None:
    """None while a level has passes to play; then why each level ended."""
    state = level_state(run)
    if state.current is not None:
        return None
    last = state.reasons[-1]
    if last.startswith("stalled") or len(state.reasons) == 1:
        return last
    return "; ".join(f"{run.staging.label(i)}: {why}" for i, why in enumerate(state.reasons))


def current_level(run) -> float:
    """The level the next pass plays at (the last level once all are done)."""
    state = level_state(run)
    i = len(run.staging.fractions) - 1 if state.current is None else state.current
    return run.staging.fractions[i]


def judged_passes(run) -> list:
    """The complete passes of the highest level played: what the verdict and best pass judge."""
    done = run.completed
    if not done:
        return done
    top = max(it.level for it in done)
    return [it for it in done if it.level == top]


def best_in(passes: list):
    """The pass of ``passes`` with the lowest in-band RMS error."""
    return min(passes, key=lambda it: it.metrics.bands.inband_rms_error)


def staged_inputs(run) -> tuple:
    """Base drive, error and gain of the next pass of a staged run (module docstring)."""
    from .update import double_integral

    state = level_state(run)
    i = state.current
    level = run.staging.fractions[i]
    ref, disp = level_reference(run, level)
    here = state.passes[i]
    if here:  # within a level: the run-to-run update against the level's reference
        last = here[-1]
        err = ref.with_data(ref.data - last.response.channels["acceleration"])
        return (last.drive.data, double_integral(err, run.config.band, run.acceleration_noise),
                run.config.beta)
    if i == 0:
        return None, disp, 1.0
    return predicted_inputs(run, [best_in(p) for p in state.passes[:i]],
                            run.staging.fractions[:i], level)


def measured_frf(run, it) -> object:
    """Drive-to-acceleration FRF of one pass on the running inverse's grid (Welch)."""
    from .identify import SpectraConfig, identify
    from .impedance_merge import resample_impedance

    nperseg = 2 * (run.impedance.frequency.size - 1)
    acc = Trace(it.response.channels["acceleration"], run.reference.fs, "m/s^2", "acc")
    imp = identify(it.drive, acc, run.config.band, config=SpectraConfig(nperseg=nperseg),
                   coherence_min=run.impedance.coherence_min)
    if imp.frequency.shape != run.impedance.frequency.shape:
        imp = resample_impedance(imp, run.impedance.frequency)
    return imp


def level_ratio(frfs: list, fractions, level: float) -> np.ndarray:
    """ρ(f) = H_a / H_k of eq. (9.1), 1 where either level's coherence is too low, limited to
    |ρ − 1| ≤ ``LEVEL_PREDICTION_MAX_CHANGE`` and smoothed over a few bins."""
    top = frfs[-1]
    if len(frfs) < 2:
        return np.ones(top.H.shape, dtype=complex)
    prev = frfs[-2]
    a_k, a_p = fractions[-1], fractions[-2]
    slope = (top.H - prev.H) / (a_k - a_p)
    with np.errstate(divide="ignore", invalid="ignore"):
        rho = 1.0 + (level - a_k) * slope / top.H
    good = ((top.coherence >= FRAME_COHERENCE_MIN) & (prev.coherence >= FRAME_COHERENCE_MIN)
            & np.isfinite(rho))
    rho = np.where(good, rho, 1.0)
    k = LEVEL_RHO_SMOOTH_BINS
    padded = np.pad(rho, (k // 2, k - 1 - k // 2), mode="edge")  # the ends keep their value
    rho = np.convolve(padded, np.ones(k) / k, mode="valid")
    dev = rho - 1.0
    mag = np.abs(dev)
    cap = LEVEL_PREDICTION_MAX_CHANGE
    return np.where(mag > cap, 1.0 + dev * cap / np.maximum(mag, 1e-300), rho)


def apply_ratio(drive: np.ndarray, fs: float, frequency: np.ndarray,
                inverse_ratio: np.ndarray) -> np.ndarray:
    """``drive`` filtered by 1/ρ (given on ``frequency``, 1 beyond it), over the zero-padded
    record so the circular wrap stays in the padding; at rest at both ends."""
    from .framing import EDGE_SECONDS, rest_taper

    n = drive.size
    nfft = 1 << int(np.ceil(np.log2(2 * n)))
    f = np.fft.rfftfreq(nfft, 1.0 / fs)
    g = (np.interp(f, frequency, inverse_ratio.real, right=1.0)
         + 1j * np.interp(f, frequency, inverse_ratio.imag, right=0.0))
    out = np.fft.irfft(np.fft.rfft(drive, nfft) * g, nfft)[:n]
    return out * rest_taper(n, int(round(EDGE_SECONDS * fs)))


def predicted_inputs(run, lower: list, fractions, level: float) -> tuple:
    """Eq. (9.2): the first pass of ``level`` from the best passes ``lower`` of the levels
    below; sets ``run.impedance`` to the predicted inverse (run_pass puts the one before back
    if the pass is interrupted, so a resumed run predicts the same)."""
    from .regularize import regularize
    from .update import double_integral

    if run.staging.predict:
        rho = level_ratio([measured_frf(run, it) for it in lower], fractions, level)
    else:
        rho = np.ones(run.impedance.frequency.shape, dtype=complex)
    imp = run.impedance
    raw = imp.H_inv_raw / rho
    h_inv, w = regularize(raw, imp.frequency, imp.coherence, imp.band, imp.coherence_min)
    run.impedance = replace(imp, H=imp.H * rho, H_inv_raw=raw, H_inv=h_inv, weight=w,
                            spectra=None, meta=dict(imp.meta, level_prediction=float(level)))
    last, a_k = lower[-1], fractions[-1]
    s = level / a_k
    ref_k, _ = level_reference(run, a_k)
    err = ref_k.with_data(s * (ref_k.data - last.response.channels["acceleration"]))
    base = apply_ratio(s * last.drive.data, run.reference.fs, imp.frequency, 1.0 / rho)
    return base, double_integral(err, run.config.band, run.acceleration_noise), run.config.beta


def level_summary(run) -> list[dict]:
    """One entry per level for the artifact's ``levels`` attribute (docs/artifacts.md)."""
    state = level_state(run)
    out = []
    for i, a in enumerate(run.staging.fractions):
        here = state.passes[i]
        entry = {"level": float(a), "final": bool(run.staging.final
                                                  and i == len(run.staging.fractions) - 1),
                 "passes": [it.index for it in here], "done": state.reasons[i] is not None}
        if here:
            b = best_in(here)
            entry["best_pass"] = b.index
            entry["best_inband_rms_error"] = float(b.metrics.bands.inband_rms_error)
        if state.reasons[i] is not None:
            entry["stop_reason"] = state.reasons[i]
        out.append(entry)
    return out


# --- reading a staged run's artifact back (schema 2; schema 1 reads as 100 %) ---

def pass_level(art, index: int | None = None) -> float:
    """The level (fraction) pass ``index`` played at (default: the last complete); 1 in an
    artifact of a run that was not staged (schema version 1)."""
    entries = [e for e in art.attrs.get("iterations", []) if e["complete"]]
    entry = entries[-1] if index is None and entries else next(
        (e for e in entries if e["index"] == index), {})
    return float(entry.get("level", 1.0))


def top_level_passes(art) -> list[int]:
    """The complete passes of the highest level played: those a staged run's verdict judges
    (every complete pass of a run that was not staged)."""
    entries = [e for e in art.attrs.get("iterations", []) if e["complete"]]
    if not entries:
        return []
    top = max(float(e.get("level", 1.0)) for e in entries)
    return [e["index"] for e in entries if float(e.get("level", 1.0)) == top]


def reference_at(art, index: int | None = None) -> tuple[Trace, Trace]:
    """The reference acceleration and displacement pass ``index`` was to reproduce: the
    stored reference scaled by the pass's level (:func:`pass_level`)."""
    ref = art.trace("reference/acceleration", "reference")
    ref_d = art.trace("reference/displacement", "reference displacement")
    level = pass_level(art, index)
    if level == 1.0:
        return ref, ref_d
    return ref.with_data(level * ref.data), ref_d.with_data(level * ref_d.data)
