"""`make docs-numbers`: every marked number in README.md and docs/ is what the code prints now.

``test_docs_numbers_are_current`` runs every cheap producer (the documented commands, about a
minute of CPU, two at a time) and fails naming each stale block; `make docs-numbers` rewrites
them. The expensive producers (the qualification sequence) run only in `make docs-numbers`.
"""

from pathlib import Path

import pytest

from shaketest.bench import docs_numbers, docs_producers
from shaketest.bench.docs_numbers import find_blocks, regenerate, rewrite_text
from shaketest.bench.docs_producers import Producer

ROOT = Path(__file__).resolve().parents[1]


def test_blocks_inline_and_fenced_are_found_and_rewritten(tmp_path):
    md = tmp_path / "README.md"
    md.write_text("a <!-- docs-numbers:one -->1.0 %<!-- /docs-numbers --> b\n"
                  "<!-- docs-numbers:two -->\n```\nold\n```\n<!-- /docs-numbers -->\n"
                  "<!-- docs-numbers:three -->kept<!-- /docs-numbers -->\n")
    blocks = find_blocks(md)
    assert [(b.name, b.body) for b in blocks] == [("one", "1.0 %"), ("two", "\n```\nold\n```\n"),
                                                  ("three", "kept")]
    text = rewrite_text(md.read_text(), {"one": "2.5 %", "two": "\n```\nnew\n```\n"})
    assert text == ("a <!-- docs-numbers:one -->2.5 %<!-- /docs-numbers --> b\n"
                    "<!-- docs-numbers:two -->\n```\nnew\n```\n<!-- /docs-numbers -->\n"
                    "<!-- docs-numbers:three -->kept<!-- /docs-numbers -->\n")


@pytest.fixture
def version_producer(monkeypatch):
    """A producer that runs one real (quick) command: the version as the CLI prints it."""
    producers = {"version": Producer(("shaketest --version",), lambda o: o.stdout.strip()),
                 "costly": Producer(("shaketest --version",), lambda o: "costly", cheap=False)}
    monkeypatch.setattr(docs_producers, "PRODUCERS", producers)
    return producers


def test_check_lists_a_stale_block_and_writes_nothing(tmp_path, version_producer, capsys,
                                                      monkeypatch):
    import shaketest

    md = tmp_path / "README.md"
    stale = "version <!-- docs-numbers:version -->0.0.0<!-- /docs-numbers -->\n"
    md.write_text(stale)
    monkeypatch.setattr(docs_numbers, "repository_root", lambda: tmp_path)
    assert docs_numbers.main(["--check"]) == 1
    assert "README.md: version stale" in capsys.readouterr().err
    assert md.read_text() == stale
    assert docs_numbers.main([]) == 0
    assert shaketest.__version__ in md.read_text()
    assert docs_numbers.main(["--check"]) == 0


def test_fast_mode_skips_costly_producers_and_unknown_blocks_fail(tmp_path, version_producer,
                                                                  monkeypatch):
    (tmp_path / "docs").mkdir()
    (tmp_path / "docs" / "x.md").write_text(
        "<!-- docs-numbers:costly -->old<!-- /docs-numbers -->"
        "<!-- docs-numbers:nobody -->?<!-- /docs-numbers -->")
    outcome = regenerate(tmp_path, fast=True, write=False)
    assert outcome.checked == [] and outcome.stale == []
    assert [b.name for b in outcome.unknown] == ["nobody"]
    outcome = regenerate(tmp_path, fast=False, write=False)
    assert [b.name for b, _ in outcome.stale] == ["costly"]
    monkeypatch.setattr(docs_numbers, "repository_root", lambda: tmp_path)
    assert docs_numbers.main(["--check", "--fast"]) == 1  # an unknown block fails


def test_every_block_in_the_docs_has_a_producer():
    blocks = [b for p in docs_numbers.doc_paths(ROOT) for b in find_blocks(p)]
    assert {b.name for b in blocks} <= set(docs_producers.PRODUCERS)
    assert set(docs_producers.PRODUCERS) <= {b.name for b in blocks}  # no producer unused


def test_docs_numbers_are_current(tmp_path):
    """The CI gate: a README or docs number the code no longer prints fails here."""
    outcome = regenerate(ROOT, fast=True, write=False, workdir=tmp_path)
    stale = [f"{b.path.relative_to(ROOT)}: {b.name}" for b, _ in outcome.stale]
    assert not stale, f"stale docs numbers (run `make docs-numbers`): {stale}"
    assert len(outcome.checked) >= 10


def test_check_forgives_a_raw_floats_last_digits_not_a_drifted_number():
    from shaketest.bench.docs_numbers import significant

    printed = '"thd_max_pct": 8.719833693622075, corr. 99.8812%, PGA 0.811 g'
    jitter = '"thd_max_pct": 8.719833693622081, corr. 99.8812%, PGA 0.811 g'
    assert significant(printed) == significant(jitter)
    for drifted in ('"thd_max_pct": 10.459570569058338, corr. 99.8812%, PGA 0.811 g',
                    '"thd_max_pct": 8.719833693622075, corr. 99.8813%, PGA 0.811 g',
                    '"thd_max_pct": 8.719833693622075, corr. 99.8812%, PGA 0.829 g'):
        assert significant(printed) != significant(drifted)


def test_timing_blocks_are_made_only_when_asked_for(tmp_path, monkeypatch):
    producers = {"version": Producer(("shaketest --version",), lambda o: o.stdout.strip()),
                 "timing": Producer(("shaketest --version",), lambda o: "measured", False, True)}
    monkeypatch.setattr(docs_producers, "PRODUCERS", producers)
    md = tmp_path / "README.md"
    md.write_text("<!-- docs-numbers:version -->?<!-- /docs-numbers -->"
                  "<!-- docs-numbers:timing -->old<!-- /docs-numbers -->")
    assert regenerate(tmp_path, write=False).checked == ["version"]  # a whole run, --check
    assert regenerate(tmp_path, fast=True, write=False).checked == ["version"]
    outcome = regenerate(tmp_path, write=False, timings=True)  # make bench-numbers
    assert outcome.checked == ["timing"] and [b.name for b, _ in outcome.stale] == ["timing"]
    assert regenerate(tmp_path, only=("timing",), write=False).checked == ["timing"]  # by name
    monkeypatch.setattr(docs_numbers, "repository_root", lambda: tmp_path)
    assert docs_numbers.main(["--timings"]) == 0
    assert "measured" in md.read_text() and "?" in md.read_text()


def test_the_chain_timings_render_from_the_benchmarks_json(tmp_path):
    import json

    from shaketest.bench.docs_producers import CHAIN, Output

    ratio = {"ratio_median": 1.62, "ratio_best": 1.41, "runs": 3, "cpu_ratio_median": 1.31,
             "cpu_ratio_best": 1.28, "kernel_cpu_s": 2.05, "load_before": 3.04,
             "load_after": 5.96}
    chain = {"iterate": ratio, "sine": dict(ratio, ratio_median=1.49),
             "iterate_new_process_s": 3.51, "iterate_new_process_cpu_s": 3.2,
             "report_s": 1.9, "report_cpu_s": 2.5, "load_before": 3.0, "load_after": 6.0}
    out = Output(json.dumps({"chain": chain}), "", 0, tmp_path)
    text = {name: docs_producers.PRODUCERS[name].render(out) for name in
            ("readme-chain-iterate", "readme-chain-sine", "readme-chain-iterate-process",
             "readme-chain-report")}
    assert all(docs_producers.PRODUCERS[n].commands == (CHAIN,) for n in text)
    assert text["readme-chain-iterate"] == (
        "1.62× wall (best of 3 1.41×), 1.31× in CPU time (best 1.28×; kernel 2.05 s of CPU) at "
        "load average 3.0–6.0: bound 1.5× not met")
    assert text["readme-chain-sine"].endswith("bound 1.5× met")
    assert text["readme-chain-iterate-process"] == (
        "3.51 s wall, 3.20 s of CPU at load average 3.0–6.0: bound 3.5 s not met")
    assert text["readme-chain-report"].endswith("bound 2.0 s met")
