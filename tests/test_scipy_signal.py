"""scipy.signal loaded without scipy.stats, and scipy.stats whole afterwards (scipy_signal.py)."""

from __future__ import annotations

import subprocess
import sys
import textwrap


def _run(code: str) -> str:
    out = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True,
                         text=True, check=True)
    return out.stdout.strip()


def test_scipy_signal_comes_without_scipy_stats_which_still_imports_whole_later():
    got = _run("""
        import sys
        import numpy as np
        from shaketest.signals.scipy_signal import load
        signal = load()
        print("stats loaded:", "scipy.stats" in sys.modules)
        b, a = signal.butter(2, 250.0, "highpass", fs=10000.0)
        print("butter:", b.size, a.size)
        # find_peaks_cwt is what uses scipy.stats: the real function, imported when called
        x = np.exp(-0.5 * ((np.arange(400) - 200) / 10.0) ** 2)
        print("cwt peaks:", [int(i) for i in signal.find_peaks_cwt(x, np.arange(5, 20))])
        import scipy.stats
        from scipy import stats
        print("real stats:", stats is scipy.stats, hasattr(stats, "norm"),
              stats.scoreatpercentile([1, 2, 3, 4], 50))
    """)
    assert got.splitlines() == ["stats loaded: False", "butter: 3 3", "cwt peaks: [200]",
                                "real stats: True True 2.5"]


def test_with_scipy_stats_loaded_first_scipy_signal_is_imported_as_usual():
    got = _run("""
        import scipy.stats
        from shaketest.signals.scipy_signal import load
        print(load().butter is not None, load() is __import__("scipy.signal").signal)
    """)
    assert got == "True True"


def test_an_iterate_run_never_loads_scipy_stats(tmp_path):
    got = _run(f"""
        import sys, warnings
        warnings.simplefilter("ignore")
        from shaketest.cli.main import main
        try:
            main(["iterate", "--plant", "lab", "--iterations", "1", "--frame", "10",
                  "-o", {str(tmp_path / "run.h5")!r}, "--json"])
        except SystemExit as exc:
            assert exc.code in (0, None), exc.code
        print("scipy.signal" in sys.modules, "scipy.stats" in sys.modules)
    """)
    assert got.splitlines()[-1] == "True False"


def test_a_stand_in_missing_a_name_falls_back_to_the_ordinary_import():
    got = _run("""
        import sys
        from shaketest.signals import scipy_signal
        scipy_signal.STATS_NAMES = ()  # as if scipy.signal wanted a name it does not offer
        signal = scipy_signal.load()
        import scipy.stats
        print(signal.find_peaks_cwt is not None, type(sys.modules["scipy.stats"].norm).__name__)
    """)
    assert got == "True norm_gen"
