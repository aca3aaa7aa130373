"""The single-axis chain's artifacts are bit-identical to the golden digests (tests/golden/), and
so are the multi-axis chain's (tests/golden/multiaxis.json: a short biaxial run with Y held and
one on biaxial-lab with both components, backstepping, two passes each).

On a platform that has digests (same numpy, scipy, numba, llvmlite and CPU: the reference file,
or one under tests/golden/platforms/ made from the same code), every dataset and attribute must
hash the same. Elsewhere a different CPU or library may round the last bit differently, so there
the float summaries must agree to 1e-9 of the dataset's own scale instead, and the test says that
bit-identity was not checked.

Across platforms, H and the coherence are not compared: over all frequencies they are ratios of
spectra, and outside the pretest's band both spectra are rounding noise (S_ii ~ 1e-34), so
their summaries move by up to 1e-3 between CPUs. What is built from them in band (H_inv, the
inverse filter, every drive and response) is compared.
"""

import json
import warnings

import numpy as np
import pytest
from golden.golden import (
    GOLDEN_FILE,
    MULTIAXIS_FILE,
    MULTIAXIS_STAGES,
    platform_digests,
    platform_fingerprint,
    run_chain,
)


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


ILL_CONDITIONED = {"H", "coherence"}


def _summaries_agree(got, want) -> bool:
    """[mean, rms, min, max] equal to 1e-9 of the largest of them (a mean near zero or the
    minimum of a spectrum far below its peak carries no significant digits of its own)."""
    scale = max(abs(v) for v in want)
    return bool(np.allclose(got, want, rtol=0, atol=1e-9 * scale + 1e-300))


@pytest.fixture(scope="module")
def chain(tmp_path_factory):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return run_chain(tmp_path_factory.mktemp("golden"))


@pytest.fixture(scope="module")
def multiaxis_chain(tmp_path_factory):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return run_chain(tmp_path_factory.mktemp("golden-multiaxis"), MULTIAXIS_STAGES)


def compare(chain, golden_file) -> None:
    """Every artifact of ``chain`` against ``golden_file``'s digests: bit for bit where this
    platform has digests, else the float summaries to 1e-9 (and the test is skipped after)."""
    golden = json.loads(golden_file.read_text())
    bits = platform_digests(platform_fingerprint(), golden_file)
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
            elif bits is not None:
                if got[obj]["sha256"] != bits[name][obj]:
                    problems.append(f"{name}:{obj} is not bit-identical")
            elif ("summary" in want and obj.rsplit("/", 1)[-1] not in ILL_CONDITIONED
                  and not _summaries_agree(got[obj]["summary"], want["summary"])):
                problems.append(f"{name}:{obj} summary {got[obj]['summary']} != {want['summary']}")
    assert not problems, "\n".join(problems[:20])
    if bits is None:
        pytest.skip("golden digests were made on another platform: summaries agree to 1e-9, "
                    "bit-identity not checked")


def test_the_chain_reproduces_the_golden_artifacts(chain):
    compare(chain, GOLDEN_FILE)


def test_the_multi_axis_chain_reproduces_its_golden_artifacts(multiaxis_chain):
    compare(multiaxis_chain, MULTIAXIS_FILE)


def test_the_multi_axis_golden_covers_the_baseline_the_passes_and_the_identification():
    """What the multi-axis digests guard: each run's passes, the Y-held run's baseline, H⁺."""
    golden = json.loads(MULTIAXIS_FILE.read_text())["artifacts"]
    held, both = golden["biaxial-iterate-x.h5"], golden["biaxial-lab-iterate-xy.h5"]
    for objects in (held, both):
        assert {"passes/1/drive", "passes/2/acceleration", "impedance/H_inv"} <= set(objects)
    assert "baseline/acceleration" in held and "baseline/acceleration" not in both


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
    root = {"best_pass", "verdict", "acceptance", "noise_context"}  # noise_floor_measured: asked
    assert root <= ADDED and root <= set(attrs), root - set(attrs)
    assert "instantaneous_peak_error_fraction" in attrs["final_metrics"]
    assert attrs["best_pass"] == 1 and isinstance(attrs["verdict"]["passed"], bool)
