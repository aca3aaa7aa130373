"""The report's PDF written by a forked process is the one written in-process (pdf_process.py):
every page but the cover (which carries the time it was generated) byte for byte; the child
takes the response spectra's peaks from the parent (peaks_relay.py), the real loop's to the
bit."""

from __future__ import annotations

import re
import zlib

import pytest

from shaketest.report import pdf_process
from shaketest.report.build import build_report


def _pages(path) -> list[bytes]:
    """The PDF's streams, decompressed."""
    out = []
    for m in re.finditer(rb"stream\r?\n(.*?)\r?\nendstream", path.read_bytes(), re.S):
        try:
            out.append(zlib.decompress(m.group(1)))
        except zlib.error:
            out.append(m.group(1))
    return out


@pytest.mark.skipif(not hasattr(__import__("os"), "fork"), reason="no fork on this system")
def test_the_forked_pdf_is_the_in_process_pdf(tmp_path, monkeypatch):
    from shaketest.chain.earthquake import EarthquakeTest, run_earthquake_test
    from shaketest.chain.iterate import IterateConfig

    run = tmp_path / "run.h5"
    with pytest.warns(Warning):
        run_earthquake_test(EarthquakeTest(config=IterateConfig(iterations=1)), run)
    built, children = {}, []

    class Watched(pdf_process.PdfProcess):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            children.append(self)

    monkeypatch.setattr(pdf_process, "PdfProcess", Watched)
    for forked in (True, False):
        monkeypatch.setattr(pdf_process, "can_fork", lambda forked=forked: forked)
        out = tmp_path / f"report-{forked}"
        result = build_report([run], out)
        built[forked] = (result, _pages(out / "report.pdf"))
    (r_fork, p_fork), (r_one, p_one) = built[True], built[False]
    assert (r_fork.pdf_pages, r_fork.pdf_figure_pages) == (r_one.pdf_pages,
                                                           r_one.pdf_figure_pages)
    assert r_fork.pdf_figure_pages > 0 and len(p_fork) == len(p_one)
    differ = [i for i, (a, b) in enumerate(zip(p_fork, p_one, strict=True)) if a != b]
    assert differ in ([], [0]), differ  # at most the cover's "generated at" line
    # the child computed no response spectrum itself: every one came from the parent
    assert len(children) == 1
    assert children[0].child_computed == 0 and children[0].child_received >= 2


def test_the_relay_gives_the_real_loops_peaks_and_computes_what_it_was_not_sent():
    import multiprocessing

    import numpy as np

    from shaketest.report.peaks_relay import MODULE, relayed
    from shaketest.signals.metrics import response_spectrum
    from shaketest.signals.trace import Trace

    rng = np.random.default_rng(5)
    sent, other = (Trace(rng.standard_normal(4000), 200.0, "m/s^2") for _ in range(2))
    f = np.geomspace(1.0, 20.0, 30)
    import sys

    before = sys.modules.get(MODULE)
    with relayed() as parent:  # the parent: the real loop, every result kept
        psa_sent = response_spectrum(sent, f).psa
    assert parent.computed == 1 and len(parent.known) == 1
    assert sys.modules.get(MODULE) is not parent  # the relay is gone afterwards
    receive, send = multiprocessing.Pipe(duplex=False)
    send.send(parent.known)
    with relayed(receive) as child:
        again = response_spectrum(sent, f).psa
        assert child.computed == 0  # taken from the parent
        psa_other = response_spectrum(other, f).psa
        assert child.computed == 1  # not sent: computed here
    from shaketest.signals import sdof_peaks  # the real module (imported by now)

    assert sys.modules[MODULE] is not child and hasattr(sdof_peaks, "_peaks")
    assert before is None or sys.modules[MODULE] is before
    assert np.array_equal(again, psa_sent)
    assert np.array_equal(psa_sent, response_spectrum(sent, f).psa)
    assert np.array_equal(psa_other, response_spectrum(other, f).psa)


def test_a_failing_pdf_process_fails_the_report_and_leaves_nothing(tmp_path, monkeypatch):
    from shaketest.errors import ArtifactError
    from shaketest.report import pdf

    def broken(self, *args, **kwargs):
        raise OSError("disk gone")

    run = tmp_path / "run.h5"
    from shaketest.chain.earthquake import EarthquakeTest, run_earthquake_test
    from shaketest.chain.iterate import IterateConfig

    with pytest.warns(Warning):
        run_earthquake_test(EarthquakeTest(config=IterateConfig(iterations=1)), run)
    monkeypatch.setattr(pdf_process, "can_fork", lambda: True)
    monkeypatch.setattr(pdf.PdfReport, "figure_page", broken)  # the child inherits it
    out = tmp_path / "report"
    with pytest.raises(ArtifactError, match="PDF failed.*disk gone"):
        build_report([run], out)
    assert not out.exists()
