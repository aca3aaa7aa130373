"""scipy imported through signals/scipy_startup.py: the same functions and numbers, the same
docstring text, without the docstring parse and without numpy.f2py (fresh interpreters)."""

import json
import subprocess
import sys
import types

from shaketest.signals import scipy_startup

#: a fresh process: scipy.signal imported with the hook installed (or not), then what it gives
_PROBE = """
import json, sys, hashlib, inspect
if {hooked}:
    from shaketest.signals import scipy_startup
    scipy_startup.install()
import numpy as np
import scipy.signal as signal
import scipy._lib._array_api as api
f2py_loaded = "numpy.f2py" in sys.modules
sos = signal.butter(4, [0.1, 10.0], "bandpass", fs=100.0, output="sos")
x = np.random.default_rng(7).standard_normal(5000)
y = signal.sosfiltfilt(sos, x)
b, a = signal.cont2discrete(([1.0], [1.0, 0.4, 9.0]), 0.01)[:2]
doc = inspect.getdoc(signal.butter)
print(json.dumps({{
    "parser": api.FunctionDoc.__name__,
    "f2py_loaded": f2py_loaded,
    "numbers": hashlib.sha256(sos.tobytes() + y.tobytes() + b.tobytes() + a.tobytes()).hexdigest(),
    "first_lines": doc.splitlines()[:3],
    "note": "Array API Standard Support" in doc,
    "indented_note": any(line.startswith(" " * 4 + "**Array API") for line in doc.splitlines()),
    "f2py_after": hasattr(__import__("numpy").f2py, "run_main"),
    "hook_left": [type(f).__name__ for f in sys.meta_path if type(f).__name__ == "_AfterImport"],
}}))
"""


def _probe(hooked: bool) -> dict:
    out = subprocess.run([sys.executable, "-c", _PROBE.format(hooked=hooked)],
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


def test_hooked_scipy_gives_the_same_numbers_and_docs_without_the_parse_or_f2py():
    plain, hooked = _probe(False), _probe(True)
    assert plain["parser"] == "FunctionDoc" and plain["f2py_loaded"]  # what the hook avoids
    assert hooked["parser"] == "NoteDoc"
    assert not hooked["f2py_loaded"]
    assert hooked["numbers"] == plain["numbers"]
    assert hooked["first_lines"][0] == plain["first_lines"][0]
    assert hooked["note"] and plain["note"]
    assert not hooked["indented_note"]  # flush left in help(), like the rest of the docstring
    assert hooked["f2py_after"] and plain["f2py_after"]  # numpy.f2py still there when asked
    assert hooked["hook_left"] == []  # both modules hooked: the finder removed itself


def test_a_module_without_the_replaced_names_is_left_as_it_is():
    empty = types.ModuleType("scipy_of_another_version")
    scipy_startup._light_notes(empty)
    scipy_startup._clone_without_f2py(empty)
    assert vars(empty).keys() == {"__name__", "__doc__", "__package__", "__loader__",
                                  "__spec__"}


def test_note_doc_appends_the_note_at_the_body_indentation():
    def f():
        """Summary.

        Body.
        """

    doc = scipy_startup.NoteDoc(f)
    doc["Notes"].append("**Note**\n\ntable")
    text = str(doc).split("\n", 1)[1]
    assert text == "Summary.\n\n        Body.\n\n        **Note**\n\n        table\n"
    try:
        doc["Parameters"]
    except KeyError:
        pass
    else:
        raise AssertionError("NoteDoc must refuse sections it does not render")


def test_install_after_scipy_is_loaded_adds_no_finder():
    import scipy.signal  # noqa: F401  (both hooked modules now loaded)

    before = list(sys.meta_path)
    scipy_startup.install()
    assert sys.meta_path == before
