"""The keys a campaign run may set, their checks and defaults, and where they sit in the file.

A run is described by flat keys (so a ``[matrix]`` can vary any of them). Each key has a check
that returns the normalised value or raises ``ValueError`` with what it must be; defaults come
from the stage dataclasses (:class:`~shaketest.chain.earthquake.EarthquakeTest`,
:class:`~shaketest.chain.iterate.IterateConfig`, :class:`~shaketest.chain.pretest.PretestConfig`)
so a campaign run and the same ``shaketest iterate`` command agree.

``tomllib`` gives no line numbers, so :class:`KeyLines` scans the text for table headers and
``key =`` lines to name the line of every key in an error message.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from ..backends.url import FORMS, parse_backend_url
from ..control import law_file, registry
from ..defaults import BETA_MAX
from ..errors import InputError

KINDS = ("iterate", "sine")


def _number(positive: bool = True, upper: float | None = None, what: str = "a number"):
    def check(value):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"must be {what}")
        value = float(value)
        if not math.isfinite(value) or (positive and value <= 0) or value < 0 or (
                upper is not None and value > upper):
            limit = f" at most {upper:g}" if upper is not None else ""
            raise ValueError(f"must be {what} {'> 0' if positive else '>= 0'}{limit}")
        return value
    return check


def _integer(minimum: int, what: str):
    def check(value):
        if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
            raise ValueError(f"must be {what} (a whole number >= {minimum})")
        return value
    return check


def _boolean(value):
    if not isinstance(value, bool):
        raise ValueError("must be true or false")
    return value


def _choice(options: tuple):
    def check(value):
        if value not in options:
            raise ValueError(f"must be one of {', '.join(options)}")
        return value
    return check


def _controller(value):
    """A registered controller's name (:mod:`shaketest.control.registry`), or a control law's
    ``.py`` file or installed entry point (:mod:`shaketest.control.law_file`), loaded and
    registered here: the run then names it by its ``NAME``."""
    if isinstance(value, str) and law_file.is_law_file(value):
        try:
            return law_file.load_file(value)
        except InputError as exc:
            raise ValueError(str(exc)) from None
    if isinstance(value, str) and value not in registry.names():
        law_file.load_entry_point(value)
    if value not in registry.names():
        raise ValueError(f"must be one of {', '.join(registry.names())} or a control law's "
                         f".py file")
    return value


def _text(value):
    if not isinstance(value, str) or not value.strip():
        raise ValueError("must be a non-empty string")
    return value.strip()


def _band(value):
    ok = (isinstance(value, list) and len(value) == 2
          and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
          and 0 < value[0] < value[1] and all(math.isfinite(v) for v in value))
    if not ok:
        raise ValueError("must be [lo, hi] in Hz with 0 < lo < hi")
    return [float(value[0]), float(value[1])]


def _backend(value):
    value = _text(value)
    try:
        return parse_backend_url(value).text
    except InputError:
        raise ValueError(f"must be {FORMS}") from None


def _optional_frequency(value):
    if value is False:
        return None
    return _number(what="a frequency in Hz")(value)


def _table_file(value):
    text = _text(value)
    if not text.endswith(".toml"):
        raise ValueError("must be a TABLE.toml file (written by `shaketest commission`)")
    return text


def _optional_drift(value):
    if value is False:
        return None
    return _number(what="a storey drift in m")(value)


def _optional_mass(value):
    if value is False:
        return None
    return _number(what="a mass in kg")(value)


def _optional_damping(value):
    if value is False:
        return None
    return _number(positive=False, upper=1.0, what="a damping ratio")(value)


def _overrides(value):
    if not isinstance(value, dict) or not all(
            isinstance(k, str) and "." in k and isinstance(v, (int, float, str, bool))
            for k, v in value.items()):
        raise ValueError('must be a table of dotted preset keys, e.g. {"friction.coulomb" = '
                         '600.0, "valve.model" = "first-order"}')
    return dict(sorted(value.items()))


def _components(value):
    """The record of each axis: a table ``{x = "elcentro-270", y = "elcentro"}`` or the command
    line's text ``"x=elcentro-270,y=elcentro"``, kept as that text (parsed against the table's
    axes by :func:`shaketest.chain.components.parse_components` once the plant is known)."""
    if isinstance(value, dict) and value and all(
            isinstance(k, str) and isinstance(v, str) and v.strip() for k, v in value.items()):
        return ",".join(f"{k.strip().lower()}={v.strip()}" for k, v in value.items())
    if isinstance(value, str) and "=" in value:
        return value.strip()
    raise ValueError('must be a table of axis = record, e.g. {x = "elcentro-270", '
                     'y = "elcentro"}, or the text "x=elcentro-270,y=elcentro"')


def _axes(value):
    """The driven axes: a list of DOF names (checked against the table later) or ``"all"``."""
    if value == "all":
        return value
    if (isinstance(value, list) and value
            and all(isinstance(v, str) and v.strip() for v in value)):
        return [v.strip().lower() for v in value]
    raise ValueError('must be a list of axis names, e.g. ["x"], or "all"')


@dataclass(frozen=True)
class Key:
    """One run key: which kinds it applies to, its check, its default, whether sim-only.

    ``optional``: left out of a run's parameters (and so of its name) unless given; the keys of
    multi-axis runs are, so single-axis runs keep their names.
    """

    kinds: tuple
    check: Callable[[Any], Any]
    default: Any = None
    required: bool = False
    sim_only: bool = False
    optional: bool = False


def run_keys() -> dict[str, Key]:
    """Every key a run may set, in display order (defaults from the stage dataclasses)."""
    from ..chain.earthquake import EarthquakeTest
    from ..chain.iterate import IterateConfig
    from ..chain.pretest import PretestConfig

    test, cfg, pre = EarthquakeTest(), IterateConfig(), PretestConfig()
    both, it, sine = KINDS, ("iterate",), ("sine",)
    return {
        "kind": Key(both, _choice(KINDS), "iterate"),
        "record": Key(it, _text, test.record),
        "pga_g": Key(it, _number(what="a peak acceleration in g"), test.pga_g),
        "freq_hz": Key(sine, _number(what="a frequency in Hz"), required=True),
        "amplitude_g": Key(sine, _number(what="an acceleration amplitude in g"),
                           required=True),
        "controller": Key(both, _controller, test.controller),
        "plant": Key(both, _text, test.plant),
        "table": Key(both, _table_file, None, sim_only=True),
        # play a controller the table marks not designed (docs/commissioning.md §6.5)
        "allow_undesigned": Key(both, _boolean, False, sim_only=True, optional=True),
        "friction_scale": Key(both, _number(what="a factor"), 1.0, sim_only=True),
        "model_friction_scaled": Key(both, _boolean, False, sim_only=True),
        "specimen_frequency_hz": Key(both, _optional_frequency, None, sim_only=True),
        "specimen_mass_kg": Key(both, _optional_mass, None, sim_only=True),
        "specimen_damping": Key(both, _optional_damping, None, sim_only=True),
        # a yielding specimen's yield drift ([specimen] model = "bouc-wen")
        "specimen_yield_drift_m": Key(both, _optional_drift, None, sim_only=True,
                                      optional=True),
        "plant_overrides": Key(both, _overrides, {}, sim_only=True),
        "backend": Key(both, _backend, test.backend),
        "seed": Key(both, _integer(0, "a seed"), test.seed),
        "fit_stroke": Key(it, _boolean, test.fit_stroke),
        "band": Key(it, _band, list(cfg.band)),
        "iterations": Key(it, _integer(1, "a number of passes"), cfg.iterations),
        "frame_seconds": Key(it, _number(what="a frame length in s"), cfg.frame_seconds),
        "splice_seconds": Key(it, _number(positive=False, what="a splice length in s"),
                              cfg.splice_seconds),
        "beta": Key(it, _number(upper=BETA_MAX, what="a correction gain"), cfg.beta),
        "online_update": Key(it, _boolean, cfg.online_update),
        "pretest_duration_s": Key(it, _number(what="a duration in s"), pre.duration),
        "pretest_level_g": Key(it, _number(what="an RMS acceleration in g"), pre.level),
        # multi-axis plants only (docs/campaigns.md, "Multi-axis runs")
        "components": Key(it, _components, None, optional=True),
        "axes": Key(it, _axes, "all", optional=True),
    }


#: keys of the [campaign] table
CAMPAIGN_KEYS = {"name": _text, "description": _text}
#: the tables a campaign file may have
TOP_LEVEL = ("campaign", "defaults", "matrix", "run", "acceptance")

_HEADER = re.compile(r"^\s*(\[\[?)\s*([A-Za-z0-9_.\-\" ]+?)\s*\]\]?\s*(#.*)?$")
_KEY = re.compile(r'^\s*("[^"]*"|[A-Za-z0-9_\-]+(?:\s*\.\s*[A-Za-z0-9_\-]+)*)\s*=')


@dataclass
class KeyLines:
    """Line numbers (1-based) of table headers and keys in a TOML text.

    Tables are named by tuples: ``("defaults",)``, ``("run", 2)`` for the second ``[[run]]``,
    ``("matrix",)`` or ``("matrix", 1)``.
    """

    headers: dict = field(default_factory=dict)
    keys: dict = field(default_factory=dict)

    @classmethod
    def scan(cls, text: str) -> KeyLines:
        out, current, counts = cls(), (), {}
        for lineno, line in enumerate(text.splitlines(), start=1):
            header = _HEADER.match(line)
            if header:
                name = header.group(2).replace('"', "").replace(" ", "")
                if header.group(1) == "[[":
                    counts[name] = counts.get(name, 0) + 1
                    current = (name, counts[name])
                else:
                    current = tuple(name.split("."))
                out.headers.setdefault(current, lineno)
                continue
            key = _KEY.match(line)
            if key:
                parts = [p.strip().strip('"') for p in key.group(1).split(".")]
                if key.group(1).startswith('"'):
                    parts = [key.group(1).strip('"')]
                out.keys.setdefault((current, parts[0]), lineno)
        return out

    def line(self, table: tuple, key: str | None = None) -> int:
        """Line of ``key`` in ``table`` (or of the table's header, or 1 if neither is found)."""
        if key is not None and (table, key) in self.keys:
            return self.keys[(table, key)]
        return self.headers.get(table, 1)


def table_label(table: tuple) -> str:
    """``("run", 2)`` → ``[[run]] #2``; ``("defaults",)`` → ``[defaults]``."""
    if len(table) == 2 and isinstance(table[1], int):
        return f"[[{table[0]}]] #{table[1]}"
    return f"[{'.'.join(table)}]"


@dataclass(frozen=True)
class Location:
    """Where a value came from: file, table and key (the line is looked up in the text)."""

    file: str
    lines: KeyLines
    table: tuple
    key: str | None = None

    def error(self, message: str) -> InputError:
        """``FILE, line N: [table] key 'k' <message>`` as an :class:`InputError`."""
        where = table_label(self.table)
        what = f" key '{self.key}'" if self.key else ""
        return InputError(f"{self.file}, line {self.lines.line(self.table, self.key)}: "
                          f"{where}{what} {message}")
