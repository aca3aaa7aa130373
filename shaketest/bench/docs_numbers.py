"""`make docs-numbers`: the numbers README.md and docs/ quote, regenerated from the code.

A number the code produces is written in the Markdown between two markers::

    <!-- docs-numbers:NAME -->…<!-- /docs-numbers -->

inline in a sentence or around a fenced block. Each NAME has one producer
(:mod:`shaketest.bench.docs_producers`) that runs the documented command and renders the text
between the markers. ``python -m shaketest.bench.docs_numbers`` rewrites every block;
``--check`` rewrites nothing and exits 1 listing the stale ones (any text differing, a raw
float beyond its first :data:`CHECK_DIGITS` significant digits); ``--fast`` keeps to the
producers cheap enough for the test suite (tests/test_docs_numbers.py). The simulation is
deterministic (seeded noise, fixed-step kernel), so a producer's text is exact, not a range.
The 25-minute robustness table (`make robustness`) is not a producer here. Timings are
producers marked ``timing`` (the benchmark table's issue-26 rows): their text depends on the
machine and its load, so ``--timings`` (``make bench-numbers``) or naming them makes them, and
neither a whole run nor ``--check`` does.
"""

from __future__ import annotations

import argparse
import re
import sys
from dataclasses import dataclass
from pathlib import Path

#: a block: the opening marker, its body (any text, lines included), the closing marker
BLOCK = re.compile(r"<!-- docs-numbers:(?P<name>[\w.-]+) -->(?P<body>.*?)<!-- /docs-numbers -->",
                   re.S)

#: the Markdown files that may hold blocks, relative to the repository's root
DOC_FILES = ("README.md", "docs/*.md")


@dataclass(frozen=True)
class Block:
    """One marked block of a Markdown file."""

    path: Path
    name: str
    body: str


def find_blocks(path: Path) -> list[Block]:
    """Every marked block of ``path``, in order."""
    text = path.read_text(encoding="utf-8")
    return [Block(path, m["name"], m["body"]) for m in BLOCK.finditer(text)]


def rewrite_text(text: str, bodies: dict[str, str]) -> str:
    """``text`` with the body of every block named in ``bodies`` replaced."""
    def replace(m: re.Match) -> str:
        name = m["name"]
        if name not in bodies:
            return m[0]
        return f"<!-- docs-numbers:{name} -->{bodies[name]}<!-- /docs-numbers -->"

    return BLOCK.sub(replace, text)


#: a decimal number as the commands print them (``0.95``, ``5.99999489149003``, ``1.1e-04``)
NUMBER = re.compile(r"(?<![\w.])\d+\.\d+(?:e[-+]?\d+)?")
#: a number printed with more than this many digits is a raw float (a JSON value) ...
RAW_DIGITS = 8
#: ... and a check compares it to this many significant digits: a README number that drifted
#: (10.46 % against 8.72 %) differs in the first of them, while a raw float may differ in its
#: last digits between machines (another CPU's rounding in an FFT or the BLAS). A number the
#: code formatted for reading (``0.95%``, ``99.8812%``) is compared as printed.
CHECK_DIGITS = 4


def significant(text: str, digits: int = CHECK_DIGITS) -> str:
    """``text`` with every raw float (over :data:`RAW_DIGITS` digits) rounded to ``digits``
    significant digits."""
    def round_raw(m: re.Match) -> str:
        mantissa = m[0].split("e")[0].replace(".", "").lstrip("0")
        return f"{float(m[0]):.{digits}g}" if len(mantissa) > RAW_DIGITS else m[0]

    return NUMBER.sub(round_raw, text)


def doc_paths(root: Path) -> list[Path]:
    """The Markdown files of the repository at ``root`` that may hold blocks."""
    paths: list[Path] = []
    for pattern in DOC_FILES:
        paths.extend(sorted(root.glob(pattern)))
    return paths


def repository_root() -> Path:
    """The checkout this package was installed from (README.md beside ``shaketest/``)."""
    root = Path(__file__).resolve().parents[2]
    if not (root / "README.md").is_file():
        raise SystemExit(f"error: {root}/README.md not found: docs-numbers runs in a checkout")
    return root


@dataclass
class Outcome:
    """What a run found: the blocks whose text differs from what the code produces now."""

    stale: list[tuple[Block, str]]
    checked: list[str]
    unknown: list[Block]


def regenerate(root: Path, fast: bool = False, only: tuple[str, ...] = (),
               write: bool = True, workdir: Path | None = None,
               timings: bool = False) -> Outcome:
    """Run the producers of the blocks found under ``root``; rewrite or only compare them.

    Parameters
    ----------
    root : Path
        The repository's root.
    fast : bool
        Only the producers marked cheap (the test suite's mode).
    only : tuple of str
        Only these block names (all, when empty).
    write : bool
        Rewrite stale blocks in place (False: ``--check``, nothing is written).
    workdir : Path, optional
        Where the commands write their artifacts (default: a temporary folder).
    timings : bool
        Only the timing producers (``--timings``: the benchmark's numbers, which depend on
        the machine and its load); without it they run only when named in ``only``.
    """
    from .docs_producers import PRODUCERS, produce

    blocks = [b for p in doc_paths(root) for b in find_blocks(p)]
    unknown = [b for b in blocks if b.name not in PRODUCERS]
    wanted = sorted({b.name for b in blocks if b.name in PRODUCERS
                     and (not only or b.name in only)
                     and (not fast or PRODUCERS[b.name].cheap)
                     and (b.name in only or PRODUCERS[b.name].timing == timings)})
    bodies = produce(wanted, root, workdir)
    changed = [(b, bodies[b.name]) for b in blocks
               if b.name in bodies and b.body != bodies[b.name]]
    if write:
        for path in {b.path for b, _ in changed}:
            text = path.read_text(encoding="utf-8")
            path.write_text(rewrite_text(text, bodies), encoding="utf-8")
        return Outcome(stale=changed, checked=wanted, unknown=unknown)
    stale = [(b, body) for b, body in changed if significant(b.body) != significant(body)]
    return Outcome(stale=stale, checked=wanted, unknown=unknown)


def main(argv: list[str] | None = None) -> int:
    """``python -m shaketest.bench.docs_numbers [--check] [--fast] [NAME ...]``."""
    parser = argparse.ArgumentParser(prog="docs-numbers", description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", help="only these blocks")
    parser.add_argument("--check", action="store_true",
                        help="write nothing; exit 1 if a block is stale")
    parser.add_argument("--fast", action="store_true", help="only the cheap producers")
    parser.add_argument("--timings", action="store_true",
                        help="only the benchmark's timings (machine-dependent; minutes)")
    args = parser.parse_args(argv)
    root = repository_root()
    outcome = regenerate(root, fast=args.fast, only=tuple(args.names), write=not args.check,
                         timings=args.timings)
    for block in outcome.unknown:
        print(f"error: {block.path.relative_to(root)}: block {block.name!r} has no producer "
              f"(shaketest/bench/docs_producers.py)", file=sys.stderr)
    for block, _ in outcome.stale:
        verb = "stale" if args.check else "rewritten"
        print(f"{block.path.relative_to(root)}: {block.name} {verb}", file=sys.stderr)
    print(f"docs-numbers: {len(outcome.checked)} producers, {len(outcome.stale)} blocks "
          f"{'stale' if args.check else 'rewritten'}", file=sys.stderr)
    return 1 if outcome.unknown or (args.check and outcome.stale) else 0


if __name__ == "__main__":
    sys.exit(main())
