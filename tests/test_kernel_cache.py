"""numba's cache: a freshly compiled kernel and one loaded from it give the same bits; old
versions' folders go."""

import os
import subprocess
import sys
import time

from shaketest.control import jit_cache, registry

SCRIPT = """
import hashlib, numpy as np
from shaketest.backends.sim import SimBackend
from shaketest.control import registry
from shaketest.plant import kernel
out = []
for ctrl in registry.names():  # every registered controller, whatever the registry holds
    b = SimBackend("lab", ctrl, seed=1)
    b.open()
    t = np.arange(1500) / 1000
    r = b.play(0.01 * np.sin(2 * np.pi * 2 * t) * np.clip(t, 0, 1))
    out.append(hashlib.sha256(r.channels["acceleration"].tobytes()).hexdigest())
hits = sum(kernel.run_frame.stats.cache_hits.values())
print(hits, *out)
"""


def test_compiled_and_cached_kernels_agree_bit_for_bit(tmp_path):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path))
    runs = [subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True,
                           text=True, check=True).stdout.split() for _ in range(2)]
    (hits_first, *first), (hits_second, *second) = runs
    assert hits_first == "0" and int(hits_second) > 0   # compiled, then loaded
    assert first == second
    assert len(first) == len(registry.names()) and len(set(first)) == len(first)


# --- old kernel versions' folders (docs/control-design.md, "The cache folder") ----------------

DAY = 24 * 3600.0


def _folder(path, age, content=True):
    path.mkdir()
    if content:
        (path / "kernel.run_frame-1.py312.nbi").write_bytes(b"index")
    os.utime(path, (time.time() - age,) * 2)
    return path


def test_a_new_process_removes_other_versions_unused_for_a_day_and_nothing_else(tmp_path):
    base = tmp_path / "numba"
    base.mkdir()
    current = _folder(base / f"kernel-{jit_cache.kernel_source_digest()}", 2 * DAY)
    stale = _folder(base / "kernel-0123456789abcdef", 2 * DAY)
    young = _folder(base / "kernel-fedcba9876543210", 0.5 * DAY)  # maybe in use elsewhere
    target = _folder(tmp_path / "elsewhere", 2 * DAY)
    (base / "kernel-2222222222222222").symlink_to(target)
    (base / "kernel-1111111111111111").write_bytes(b"a file")
    os.utime(base / "kernel-1111111111111111", (time.time() - 2 * DAY,) * 2)
    kept = [young, target, base / "kernel-2222222222222222", base / "kernel-1111111111111111"]
    for name in ("kernel-0123456789ABCDEF", "kernel-0123", "kernel-0123456789abcdefa",
                 "kernel-notahexdigest0", "mine", "kernel"):
        kept.append(_folder(base / name, 2 * DAY))
    env = dict(os.environ, NUMBA_CACHE_DIR=str(base))
    out = subprocess.run([sys.executable, "-c", "import numba, shaketest.plant; "
                          "print(numba.config.CACHE_DIR)"], env=env, capture_output=True,
                         text=True, check=True).stdout.strip()
    assert out == str(current)
    assert not stale.exists()
    assert current.is_dir() and time.time() - current.stat().st_mtime < DAY  # touched: in use
    assert all(p.exists() for p in kept)
    assert (target / "kernel.run_frame-1.py312.nbi").is_file()  # a link is not followed
    assert sorted(p.name for p in base.iterdir()) == sorted(
        [current.name, *(p.name for p in kept if p.parent == base)])


def test_a_removal_that_fails_is_skipped_and_its_leftover_goes_later(tmp_path, monkeypatch):
    stale = _folder(tmp_path / "kernel-0123456789abcdef", 2 * DAY)
    leftover = _folder(tmp_path / ".kernel-0123456789abcdee.removing-4242", 2 * DAY)

    def refuse(src, dst):
        raise PermissionError(13, "Permission denied", src)

    with monkeypatch.context() as m:
        m.setattr(jit_cache.os, "rename", refuse)
        assert jit_cache.prune_stale(tmp_path, "kernel-aaaaaaaaaaaaaaaa") == []
    assert stale.is_dir() and not leftover.exists()
    assert jit_cache.prune_stale(tmp_path, "kernel-aaaaaaaaaaaaaaaa") == [stale]
    assert list(tmp_path.iterdir()) == []
    assert jit_cache.prune_stale(tmp_path / "missing", "kernel-aaaaaaaaaaaaaaaa") == []


def test_the_age_decides(tmp_path):
    folder = _folder(tmp_path / "kernel-0123456789abcdef", 0.0)
    now = folder.stat().st_mtime
    assert jit_cache.prune_stale(tmp_path, "x", max_age=DAY, now=now + DAY - 1) == []
    assert jit_cache.prune_stale(tmp_path, "x", max_age=DAY, now=now + DAY) == [folder]
