"""Golden artifacts: digests of what the single-axis chain writes, to prove a refactor changes
nothing; and, in a file of their own (:data:`MULTIAXIS_FILE`), of what the multi-axis chain
writes (:data:`MULTIAXIS_STAGES`).

The chain runs through the real entry point (``shaketest.cli.main.main``), so the digests do not
depend on where the code lives. Every dataset and attribute is digested, except what names the
run rather than its result: timestamps, the command line, file paths and file digests.

Regenerate (only when a change is *meant* to alter results, and say so in the commit):
    python tests/golden/golden.py --write
Record this platform's bit-level digests of the same results (run at the commit the reference
digests were made for, so that the code is the one they describe; see ``platforms/``):
    python tests/golden/golden.py --platform
Extend with the entries of keys added since (``ADDED``), every other entry kept as it is:
    python tests/golden/golden.py --extend
Write the multi-axis digests (the same format, its own platform; again only when a change is
meant to alter multi-axis results):
    python tests/golden/golden.py --write-multiaxis
"""

import hashlib
import json
import os
import platform
import sys
from pathlib import Path

import h5py
import numpy as np

GOLDEN_FILE = Path(__file__).with_name("digests.json")
# Bit-level digests of the reference results on other platforms (CPU, library versions): a CPU
# with other vector units rounds the kernel's last bits differently (responses agree to ~1e-12),
# so bit-identity can only be checked against digests made on the same platform.
PLATFORMS = Path(__file__).with_name("platforms")

# Keys that name the run, not its result (anywhere in an attribute, or in a JSON attribute).
VOLATILE = {"created", "command", "plant_source", "source_file", "file_digest", "impedance",
            "inverse", "pretest_file", "shaketest_version", "path", "file"}
# (artifact name, command line); each stage reads the artifacts written before it.
STAGES = {
    plant: [
        (f"{plant}-sine-bs.h5", ["sine", "--plant", plant, "-o", f"{plant}-sine-bs.h5"]),
        (f"{plant}-sine-pid.h5", ["sine", "--plant", plant, "--controller", "pid",
                                  "-o", f"{plant}-sine-pid.h5"]),
        (f"{plant}-pretest.h5", ["pretest", "--plant", plant, "--duration", "30",
                                 "-o", f"{plant}-pretest.h5"]),
        (f"{plant}-impedance.h5", ["identify", f"{plant}-pretest.h5",
                                   "-o", f"{plant}-impedance.h5"]),
        (f"{plant}-inverse.h5", ["invert", f"{plant}-impedance.h5", "-o", f"{plant}-inverse.h5"]),
        (f"{plant}-iterate.h5", ["iterate", "--record", "elcentro", "--plant", plant,
                                 "--inverse", f"{plant}-inverse.h5", "--iterations", "2",
                                 "-o", f"{plant}-iterate.h5"]),
    ]
    for plant in ("paper", "lab")
}

# The multi-axis chain, digested apart (made later than the single-axis digests, on another
# platform): a short biaxial run, backstepping, X driven by Northridge-Sylmar 090 with Y held
# (the pretest, the diagonal baseline and two matrix passes), and both components on the noisy
# biaxial-lab (every session seeded by its pass).
MULTIAXIS_FILE = Path(__file__).with_name("multiaxis.json")
MULTIAXIS_STAGES = {
    "biaxial": [
        ("biaxial-iterate-x.h5", ["iterate", "--plant", "biaxial", "--controller", "backstepping",
                                  "--record", "northridge-sylmar-090", "--pga", "0.1",
                                  "--axes", "x", "--iterations", "2", "--no-stop-on-stall",
                                  "-o", "biaxial-iterate-x.h5"]),
        ("biaxial-lab-iterate-xy.h5", ["iterate", "--plant", "biaxial-lab",
                                       "--controller", "backstepping", "--components",
                                       "x=northridge-sylmar-090,y=northridge-sylmar-360",
                                       "--pga", "0.1", "--iterations", "2",
                                       "--no-stop-on-stall", "-o", "biaxial-lab-iterate-xy.h5"]),
    ]
}


def platform_fingerprint():
    """What a bit-identical float result depends on besides the code."""
    import llvmlite
    import numba
    import scipy

    cpu = ""
    if os.path.exists("/proc/cpuinfo"):
        for line in open("/proc/cpuinfo"):
            if line.startswith(("model name", "flags")):
                cpu += line
    return {"python": platform.python_version(), "numpy": np.__version__,
            "scipy": scipy.__version__, "numba": numba.__version__,
            "llvmlite": llvmlite.__version__, "machine": platform.machine(),
            "cpu": hashlib.sha256(cpu.encode()).hexdigest()[:16]}


# Keys added to the artifacts after the digests were made (the conditioning's judgement and the
# TRS against the record as given; the verdict: every pass's instantaneous peak error, the best
# pass, its verdict, the specification and the noise context it was judged with, and the
# floors measured by a replay, docs/acceptance.md). They are kept out of every object's digest,
# so the digests stay those of the artifacts as they were, and compared by value instead, as
# "<object>#<attribute><path>" entries (numbers to 1e-9): the golden file was extended with
# those entries, not regenerated. An added root attribute is an entry "<object>#<attribute>".
ADDED = {"judgement", "trs_given", "instantaneous_peak_error_fraction", "best_pass", "verdict",
         "acceptance", "noise_context", "noise_floor_measured"}


def platform_key(fingerprint):
    """A short name for a platform fingerprint (the file name under ``platforms/``)."""
    return hashlib.sha256(json.dumps(fingerprint, sort_keys=True).encode()).hexdigest()[:12]


def platform_digests(fingerprint, golden_file=GOLDEN_FILE):
    """{artifact: {object: sha256}} of ``golden_file``'s artifacts made on this platform, or
    None (the multi-axis file has no other platforms' digests yet)."""
    if json.loads(golden_file.read_text())["platform"] == fingerprint:
        golden = json.loads(golden_file.read_text())["artifacts"]
        return {a: {o: e["sha256"] for o, e in objs.items() if "sha256" in e}
                for a, objs in golden.items()}
    path = PLATFORMS / f"{platform_key(fingerprint)}.json"
    if golden_file == GOLDEN_FILE and path.exists():
        return json.loads(path.read_text())["sha256"]
    return None


def _scrub(value):
    if isinstance(value, dict):
        return {k: _scrub(v) for k, v in sorted(value.items())
                if k not in VOLATILE and k not in ADDED}
    if isinstance(value, list):
        return [_scrub(v) for v in value]
    return value


def _attr_text(key, value):
    if isinstance(value, bytes):
        value = value.decode()
    if isinstance(value, str):
        try:
            value = _scrub(json.loads(value))
        except ValueError:
            pass
        return json.dumps(value, sort_keys=True, default=str)
    return repr(np.asarray(value).tolist())


def _added(value, where):
    """(path, value) of every :data:`ADDED` key in a parsed attribute."""
    if isinstance(value, dict):
        for k, v in sorted(value.items()):
            if k in ADDED:
                yield f"{where}.{k}", _scrub(v)
            elif k not in VOLATILE:
                yield from _added(v, f"{where}.{k}")
    elif isinstance(value, list):
        for i, v in enumerate(value):
            yield from _added(v, f"{where}[{i}]")


def _added_entries(name, attrs):
    """{"<object>#<attribute><path>": {"value": ...}} of an object's :data:`ADDED` keys."""
    out = {}
    for key, value in sorted(attrs.items()):
        if isinstance(value, bytes):
            value = value.decode()
        if isinstance(value, str):
            try:
                value = json.loads(value)
            except ValueError:
                continue
        if key in ADDED:  # an attribute added whole
            out[f"{name}#{key}"] = {"value": _scrub(np.asarray(value).tolist()
                                                    if isinstance(value, np.generic) else value)}
            continue
        for where, found in _added(value, ""):
            out[f"{name}#{key}{where}"] = {"value": found}
    return out


def digest_artifact(path):
    """{object name: {"sha256", and for float data "summary": [mean, rms, min, max]}}, and the
    :data:`ADDED` keys' values."""
    out = {}
    with h5py.File(path, "r") as f:
        def visit(name, obj):
            out.update(_added_entries(name, obj.attrs))
            entry = {}
            attrs = {k: _attr_text(k, v) for k, v in sorted(obj.attrs.items())
                     if k not in VOLATILE and k not in ADDED}
            h = hashlib.sha256(json.dumps(attrs, sort_keys=True).encode())
            if isinstance(obj, h5py.Dataset):
                data = np.ascontiguousarray(obj[()])
                h.update(str(data.dtype).encode() + str(data.shape).encode())
                h.update(data.tobytes())
                if data.dtype.kind in "fc" and data.size:
                    a = np.abs(data) if data.dtype.kind == "c" else data
                    entry["summary"] = [float(np.mean(a)), float(np.sqrt(np.mean(a * a))),
                                        float(np.min(a)), float(np.max(a))]
            entry["sha256"] = h.hexdigest()
            out[name] = entry
        visit("/", f)
        f.visititems(visit)
    return out


def run_chain(workdir, stages_of=None):
    """Run every stage of ``stages_of`` (default :data:`STAGES`) in ``workdir``; {artifact name:
    digest}."""
    from shaketest.cli.main import main

    here = os.getcwd()
    os.chdir(workdir)
    try:
        digests = {}
        for stages in (STAGES if stages_of is None else stages_of).values():
            for name, args in stages:
                try:
                    main(args + ["--json"])
                except SystemExit as exc:
                    if exc.code not in (0, None):
                        raise RuntimeError(
                            f"shaketest {' '.join(args)} exited {exc.code}") from None
                digests[name] = digest_artifact(name)
        return digests
    finally:
        os.chdir(here)


if __name__ == "__main__":
    import tempfile

    if not {"--write", "--extend", "--platform", "--write-multiaxis"} & set(sys.argv):
        sys.exit("usage: python tests/golden/golden.py --write | --extend | --platform | "
                 "--write-multiaxis")
    if "--write-multiaxis" in sys.argv:
        with tempfile.TemporaryDirectory() as tmp:
            digests = run_chain(tmp, MULTIAXIS_STAGES)
        MULTIAXIS_FILE.write_text(json.dumps({"platform": platform_fingerprint(),
                                              "artifacts": digests}, indent=1,
                                             sort_keys=True) + "\n")
        print(f"wrote {MULTIAXIS_FILE} ({sum(len(d) for d in digests.values())} objects)")
        sys.exit(0)
    with tempfile.TemporaryDirectory() as tmp:
        digests = run_chain(tmp)
    if "--platform" in sys.argv:
        fingerprint = platform_fingerprint()
        PLATFORMS.mkdir(exist_ok=True)
        path = PLATFORMS / f"{platform_key(fingerprint)}.json"
        path.write_text(json.dumps({"platform": fingerprint, "sha256": {
            a: {o: e["sha256"] for o, e in objs.items() if "sha256" in e}
            for a, objs in digests.items()}}, indent=1, sort_keys=True) + "\n")
        print(f"wrote {path}")
        sys.exit(0)
    if "--extend" in sys.argv:  # add the ADDED keys' entries; every other entry is kept as is
        golden = json.loads(GOLDEN_FILE.read_text())
        added = 0
        for name, objects in digests.items():
            for obj, entry in objects.items():
                if "#" in obj and obj not in golden["artifacts"][name]:
                    golden["artifacts"][name][obj] = entry
                    added += 1
        GOLDEN_FILE.write_text(json.dumps(golden, indent=1, sort_keys=True) + "\n")
        print(f"extended {GOLDEN_FILE} by {added} entries")
        sys.exit(0)
    GOLDEN_FILE.write_text(json.dumps({"platform": platform_fingerprint(), "artifacts": digests},
                                      indent=1, sort_keys=True) + "\n")
    print(f"wrote {GOLDEN_FILE} ({sum(len(d) for d in digests.values())} objects)")
