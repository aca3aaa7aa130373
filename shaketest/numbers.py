"""Every number a user gives, checked once: its range, with the reason, and the memory it costs.

The command line's options (:mod:`shaketest.cli.common`) and the API's constructors call the
same functions here, so a bad number is refused in one line (:class:`~shaketest.errors.InputError`,
exit 2) naming the option, the value, the allowed range and why, before anything is allocated
or played. What a run will allocate is estimated from its length before the arrays are made
(:func:`require_memory`): a beat of 10⁸ cycles is refused, not attempted.

Layer 0 (docs/architecture.md): imports only the errors and the memory helpers.
"""

from __future__ import annotations

import math

from .errors import InputError
from .memory import available_bytes

#: largest seed: numpy's generators take any non-negative integer, but the legacy
#: ``RandomState`` and other tools take 32 bits, so a seed that repeats everywhere fits in them
SEED_MAX = 2**32 - 1
#: TCP ports: 0 (let the system choose a free one) to 65535, the largest a port number holds
PORT_MAX = 65535
#: largest sample interval of a record file, s: no strong-motion accelerogram is sampled below
#: 10 Hz (its content reaches 5–25 Hz, so it would alias)
DT_MAX_S = 0.1
#: a Welch segment shorter than this holds too few samples to estimate a spectrum from
NPERSEG_MIN = 16
#: fraction of the memory the system reports free that one run may plan to use: the rest is
#: the operating system's, the plotting's and other programs'
MEMORY_FRACTION = 0.8
#: bytes of one float64 sample
SAMPLE_BYTES = 8
#: float64 arrays per sample a test played on a table holds at its peak: the drive, its time
#: base and envelope, about ten response channels, and the artifact's copies as it is written
PLAYED_ARRAYS = 24


def real(value, name: str, unit: str = "") -> float:
    """``value`` as a finite float, or a one-line refusal naming ``name``."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} {value!r}: not a number") from None
    if not math.isfinite(x):
        raise InputError(f"{name} {value!r}: must be a finite number{_unit(unit)}")
    return x


def _unit(unit: str) -> str:
    return f" of {unit}" if unit else ""


def positive(value, name: str, unit: str = "", upper: float | None = None,
             why: str = "") -> float:
    """A finite number > 0 (and ≤ ``upper`` when given, for the reason ``why``)."""
    x = real(value, name, unit)
    u = f" {unit}" if unit else ""
    if x <= 0:
        raise InputError(f"{name} {x:g}{u}: must be positive")
    if upper is not None and x > upper:
        raise InputError(f"{name} {x:g}{u}: must be at most {upper:g}{u}"
                         + (f" ({why})" if why else ""))
    return x


def integer(value, name: str, low: int | None = None, high: int | None = None,
            why: str = "") -> int:
    """An integer in [``low``, ``high``] (either bound optional), refused with ``why``."""
    if isinstance(value, bool) or not float(value).is_integer():
        raise InputError(f"{name} {value!r}: must be a whole number")
    n = int(value)
    if (low is not None and n < low) or (high is not None and n > high):
        lo = "" if low is None else f"{low}"
        hi = "" if high is None else f"{high}"
        span = (f"in {lo}–{hi}" if low is not None and high is not None
                else f"at least {lo}" if low is not None else f"at most {hi}")
        raise InputError(f"{name} {n}: must be {span}" + (f" ({why})" if why else ""))
    return n


def seed(value, name: str = "--seed") -> int:
    """A generator seed: an integer in 0 … :data:`SEED_MAX`."""
    return integer(value, name, 0, SEED_MAX,
                   "a seed is a non-negative integer that fits in 32 bits, so it repeats in "
                   "every random generator")


def port(value, name: str = "--port") -> int:
    """A TCP port: 0 (any free port) … :data:`PORT_MAX`."""
    return integer(value, name, 0, PORT_MAX, "TCP ports are 1–65535; 0 lets the system "
                   "choose a free one")


def sample_interval(value, name: str = "--dt") -> float:
    """A record's sample interval, s: > 0 and at most :data:`DT_MAX_S`."""
    return positive(value, name, "s", DT_MAX_S, "a strong-motion record is sampled at 10 Hz "
                    "or faster")


def nperseg(value, name: str = "--nperseg") -> int:
    """A Welch segment length, samples: even and at least :data:`NPERSEG_MIN`."""
    n = integer(value, name, NPERSEG_MIN, None, "fewer samples estimate no spectrum")
    if n % 2:
        raise InputError(f"{name} {n}: must be even (the FFT's grid k·fs/nperseg)")
    return n


def _size(nbytes: float) -> str:
    for unit, scale in (("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20)):
        if nbytes >= scale:
            return f"{nbytes / scale:.3g} {unit}"
    return f"{nbytes / 2**10:.3g} KiB"


def require_memory(samples: float, arrays: float, what: str, fix: str) -> None:
    """Refuse a run whose ``arrays`` float64 arrays of ``samples`` samples would not fit in
    :data:`MEMORY_FRACTION` of the memory free now (:func:`shaketest.memory.available_bytes`).

    ``what`` names the run ("--cycles 100000000: the beat"), ``fix`` says what to change.
    Where the free memory cannot be read the estimate is not checked.
    """
    need = float(samples) * float(arrays) * SAMPLE_BYTES
    free = available_bytes()
    if not math.isfinite(need):
        raise InputError(f"{what} is too long to hold in memory; {fix}")
    if free is not None and need > MEMORY_FRACTION * free:
        raise InputError(f"{what} would need about {_size(need)} of memory ({samples:.3g} "
                         f"samples), more than the {_size(MEMORY_FRACTION * free)} this machine "
                         f"can give it; {fix}")
