"""Give freed memory back to the operating system between the stages of a long run.

glibc's allocator raises its mmap threshold once a large block has been freed (up to 32 MB),
so the arrays of a long record (3.6 M samples = 29 MB each for one hour at 1 kHz) are then
served from the heap, and the temporaries of one stage (conditioning, a pass) stay in the
process's resident memory, free but not returned, under the next stage's own peak.
:func:`release_free_memory` asks glibc to return them (``malloc_trim``); it changes no result.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools


@functools.cache
def _malloc_trim():
    name = ctypes.util.find_library("c")
    try:
        libc = ctypes.CDLL(name) if name else None
        return libc.malloc_trim if libc is not None else None
    except (OSError, AttributeError):  # not glibc (macOS, musl): nothing to do
        return None


def release_free_memory() -> bool:
    """Return the heap's free pages to the operating system; True if it could (glibc)."""
    trim = _malloc_trim()
    return bool(trim(0)) if trim is not None else False


def available_bytes() -> float | None:
    """Memory a new allocation can get now, bytes: the system's available memory (Linux
    ``MemAvailable``, else free physical pages), capped by the process's address-space limit;
    None where neither can be read."""
    free = None
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    free = float(line.split()[1]) * 1024
                    break
    except OSError:
        pass
    if free is None:
        import os

        try:
            free = float(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
        except (ValueError, OSError, AttributeError):
            free = None
    try:
        import resource

        soft, _ = resource.getrlimit(resource.RLIMIT_AS)
        if soft != resource.RLIM_INFINITY:
            free = float(soft) if free is None else min(free, float(soft))
    except (ImportError, ValueError, OSError):
        pass
    return free
