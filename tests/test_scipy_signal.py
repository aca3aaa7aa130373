"""scipy.signal loaded without scipy.stats, .interpolate, .spatial and .optimize, and each of them
whole afterwards (scipy_signal.py)."""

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


def test_an_iterate_run_never_loads_the_packages_stood_in_for(tmp_path):
    got = _run(f"""
        import sys, warnings
        warnings.simplefilter("ignore")
        from shaketest.cli.main import main
        try:
            main(["iterate", "--plant", "lab", "--iterations", "1", "--frame", "10",
                  "-o", {str(tmp_path / "run.h5")!r}, "--json"])
        except SystemExit as exc:
            assert exc.code in (0, None), exc.code
        left_out = ("scipy.stats", "scipy.interpolate", "scipy.spatial", "scipy.optimize")
        print("scipy.signal" in sys.modules, [m for m in left_out if m in sys.modules])
    """)
    assert got.splitlines()[-1] == "True []"


def test_a_stand_in_missing_a_name_falls_back_to_the_ordinary_import():
    got = _run("""
        import sys
        from shaketest.signals import scipy_signal
        scipy_signal.STAND_INS["scipy.stats"] = ()  # as if scipy.signal wanted a name it lacks
        signal = scipy_signal.load()
        import scipy.stats
        print(signal.find_peaks_cwt is not None, type(sys.modules["scipy.stats"].norm).__name__)
    """)
    assert got == "True norm_gen"


#: scipy.signal functions that use a stood-in name (lsim: make_interp_spline; the B-spline
#: kernels: BSpline; unique_roots: cKDTree; buttord of a band-stop and Bessel's norms:
#: scipy.optimize; find_peaks_cwt: scipy.stats), hashed with what else a command calls
USES = """
    import hashlib, pickle, sys
    import numpy as np
    if MODE == "loaded":
        from shaketest.signals.scipy_signal import load
        s = load()
    else:
        import scipy.signal as s
    splines = sys.modules["scipy.signal._spline_filters"]
    x = np.linspace(-3, 3, 13)
    t = np.linspace(0, 2, 21)
    u = np.sin(5 * t)
    out = [s.unique_roots([1, 1.0001, 2, 3]), s.lsim(([1.0], [1.0, 2.0, 1.0]), u, t)[1],
           s.buttord([0.2, 0.5], [0.3, 0.4], 3, 40), s.bessel(4, 0.2, norm="mag"),
           s.bessel(3, 0.1, norm="delay"), splines._cubic(x), splines._quadratic(x),
           s.find_peaks_cwt(np.exp(-0.5 * ((np.arange(400) - 200) / 10.0) ** 2),
                            np.arange(5, 20)),
           s.butter(4, [1, 20], "bandpass", fs=200, output="sos"), s.resample_poly(u, 3, 2)]
    print(hashlib.sha256(pickle.dumps(out)).hexdigest())
    import scipy.interpolate, scipy.optimize, scipy.spatial
    print(isinstance(scipy.interpolate.BSpline, type), scipy.optimize.newton.__module__,
          scipy.spatial.cKDTree.__name__)
"""


def test_the_functions_using_a_stood_in_name_give_the_ordinary_import_s_bits():
    loaded = _run('MODE = "loaded"\n' + textwrap.dedent(USES)).splitlines()
    ordinary = _run('MODE = "ordinary"\n' + textwrap.dedent(USES)).splitlines()
    assert loaded == ordinary
    assert loaded[1] == "True scipy.optimize._zeros_py cKDTree"


def test_a_stand_in_used_while_scipy_signal_is_imported_falls_back_and_forwards_after():
    got = _run("""
        import sys
        from shaketest.signals import scipy_signal
        stub = scipy_signal._stand_in("scipy.interpolate", ("BSpline",))
        sys.modules["scipy.interpolate"] = stub
        try:
            stub.BSpline.basis_element  # what scipy.signal would meet using it at import
        except scipy_signal.StandInActive:
            print("refused while in place")
        del sys.modules["scipy.interpolate"]
        print(stub.BSpline.basis_element([0, 1, 2]).k, stub.make_interp_spline.__name__)
    """)
    assert got.splitlines() == ["refused while in place", "1 make_interp_spline"]
