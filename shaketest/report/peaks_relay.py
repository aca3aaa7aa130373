"""The response spectra's peaks computed once for the two processes that build a report.

The PDF is written by a forked child (:mod:`.pdf_process`) started before the analysis, so
that its imports run while the parent analyses; then both processes run the same analysis.
The one part of it that costs more to start than to run is the response spectrum's compiled
loop (:func:`shaketest.signals.sdof_peaks.peak_displacements`: numba's start-up, a few tenths
of a second, for some 20 ms of work on an earthquake run). While the analysis runs, each
process sees a stand-in for that module (:class:`Relay`): the parent's computes every peak
with the real loop and keeps it under a digest of its inputs, and sends them all to the child
once its analysis is done; the child's returns the parent's peaks for the same inputs. An
input the child was not sent is computed by the real loop there, so its numbers are the
loop's whatever the parent sent.
"""

from __future__ import annotations

import hashlib
import sys
import types
from contextlib import contextmanager

import numpy as np

#: the module the relay stands in for
MODULE = "shaketest.signals.sdof_peaks"


def inputs_key(b, a, p) -> bytes:
    """A digest of ``peak_displacements``' inputs (shapes and bytes, as float64)."""
    h = hashlib.blake2b(digest_size=20)
    for x in (b, a, p):
        x = np.ascontiguousarray(x, dtype=float)
        h.update(repr(x.shape).encode())
        h.update(x.data)
    return h.digest()


def _real_module():
    """signals/sdof_peaks.py itself: the one imported already, else loaded from its file
    (importing it by name would find the stand-in)."""
    import importlib.machinery
    import importlib.util

    from .. import signals

    spec = importlib.machinery.PathFinder.find_spec(MODULE, signals.__path__)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


class Relay(types.ModuleType):
    """Stands in for :data:`MODULE` while a report's analysis runs.

    Parameters
    ----------
    real : module, optional
        The real module if it was imported already.
    receive : Connection, optional
        In the child: where the parent's peaks come from (read at the first call).
    """

    def __init__(self, real=None, receive=None):
        super().__init__(MODULE)
        self.real = real
        self.known: dict = {}
        #: peaks this process computed itself (in the child: those it was not sent)
        self.computed = 0
        self._receive = receive

    def peak_displacements(self, b, a, p) -> np.ndarray:
        """The real :func:`~shaketest.signals.sdof_peaks.peak_displacements`, or its result
        sent by the parent for the same inputs."""
        if self._receive is not None:
            try:
                self.known.update(self._receive.recv() or {})
            except (EOFError, OSError):  # the parent sent nothing: compute here
                pass
            self._receive.close()
            self._receive = None
        key = inputs_key(b, a, p)
        out = self.known.get(key)
        if out is None:
            if self.real is None:
                self.real = _real_module()
            out = self.known[key] = self.real.peak_displacements(b, a, p)
            self.computed += 1
        return out.copy()


@contextmanager
def relayed(receive=None):
    """Run the block with :class:`Relay` as :data:`MODULE`; yields it (its ``known`` peaks
    are what the parent sends). Afterwards the module is the real one if the block loaded
    it, else as it was."""
    before = sys.modules.get(MODULE)
    relay = Relay(before if isinstance(before, types.ModuleType) and not
                  isinstance(before, Relay) else None, receive)
    sys.modules[MODULE] = relay
    try:
        yield relay
    finally:
        if relay.real is not None:
            sys.modules[MODULE] = relay.real
        elif before is not None:
            sys.modules[MODULE] = before
        else:
            sys.modules.pop(MODULE, None)
