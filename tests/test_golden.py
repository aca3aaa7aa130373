"""The single-axis chain's artifacts are bit-identical to the golden digests (tests/golden/).

On the platform the digests were made on (same numpy, scipy, numba, llvmlite and CPU), every
dataset and attribute must hash the same. Elsewhere a different CPU or library may round the
last bit differently, so there the float summaries must agree to 1e-9 instead, and the test
says that bit-identity was not checked.
"""

import json
import warnings

import numpy as np
import pytest
from golden.golden import GOLDEN_FILE, platform_fingerprint, run_chain


@pytest.fixture(scope="module")
def chain(tmp_path_factory):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return run_chain(tmp_path_factory.mktemp("golden"))


def test_the_chain_reproduces_the_golden_artifacts(chain):
    golden = json.loads(GOLDEN_FILE.read_text())
    same_platform = golden["platform"] == platform_fingerprint()
    assert sorted(chain) == sorted(golden["artifacts"])
    problems = []
    for name, objects in golden["artifacts"].items():
        got = chain[name]
        missing = sorted(set(objects) ^ set(got))
        if missing:
            problems.append(f"{name}: objects differ: {missing}")
            continue
        for obj, want in objects.items():
            if same_platform:
                if got[obj]["sha256"] != want["sha256"]:
                    problems.append(f"{name}:{obj} is not bit-identical")
            elif "summary" in want and not np.allclose(got[obj]["summary"], want["summary"],
                                                        rtol=1e-9, atol=1e-15):
                problems.append(f"{name}:{obj} summary {got[obj]['summary']} != {want['summary']}")
    assert not problems, "\n".join(problems[:20])
    if not same_platform:
        pytest.skip("golden digests were made on another platform: summaries agree to 1e-9, "
                    "bit-identity not checked")


def test_the_keys_added_since_the_digests_are_in_the_iterate_artifacts(tmp_path):
    """The digests leave out :data:`golden.golden.ADDED`; the artifacts must still carry them
    (every pass's instantaneous peak error, the best pass and its verdict)."""
    import h5py
    from golden.golden import ADDED

    from shaketest.artifacts import read_artifact
    from shaketest.cli.main import main

    out = tmp_path / "run.h5"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            main(["iterate", "--plant", "paper", "--iterations", "1", "--frame", "10",
                  "-o", str(out), "--json"])
        except SystemExit as exc:
            assert exc.code in (0, None)
    with h5py.File(out, "r") as f:
        names = set(f.attrs)
    attrs = read_artifact(out, "iterate").attrs
    assert {"best_pass", "verdict"} <= names
    root = ADDED - {"instantaneous_peak_error_fraction", "noise_floor_measured"}  # (asked for)
    assert root <= set(attrs), root - set(attrs)
    assert "instantaneous_peak_error_fraction" in attrs["final_metrics"]
    assert attrs["best_pass"] == 1 and isinstance(attrs["verdict"]["passed"], bool)
