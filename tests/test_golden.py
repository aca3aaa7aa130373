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


def _same(got, want) -> bool:
    """Equal, numbers to 1e-9 relative."""
    if isinstance(want, dict):
        return isinstance(got, dict) and got.keys() == want.keys() and all(
            _same(got[k], want[k]) for k in want)
    if isinstance(want, list):
        return isinstance(got, list) and len(got) == len(want) and all(
            _same(g, w) for g, w in zip(got, want, strict=True))
    if isinstance(want, float) and not isinstance(got, bool):
        return isinstance(got, (int, float)) and bool(np.isclose(got, want, rtol=1e-9,
                                                                 atol=1e-15))
    return got == want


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
            if "value" in want:  # a key added after the digests were made (golden.py, ADDED)
                if not _same(got[obj]["value"], want["value"]):
                    problems.append(f"{name}:{obj} {got[obj]['value']} != {want['value']}")
            elif same_platform:
                if got[obj]["sha256"] != want["sha256"]:
                    problems.append(f"{name}:{obj} is not bit-identical")
            elif "summary" in want and not np.allclose(got[obj]["summary"], want["summary"],
                                                        rtol=1e-9, atol=1e-15):
                problems.append(f"{name}:{obj} summary {got[obj]['summary']} != {want['summary']}")
    assert not problems, "\n".join(problems[:20])
    if not same_platform:
        pytest.skip("golden digests were made on another platform: summaries agree to 1e-9, "
                    "bit-identity not checked")
