"""The single-axis simulator stopped in a chosen frame of a chosen session, for the tests that
kill a run part-way and resume it (tests/test_iterate.py, tests/test_levels.py).

``Failing.sessions`` counts the sessions opened since a test set it to 0 (1 is the pretest's);
a session number below 1 never fails.
"""

import dataclasses

from shaketest.backends.sim import SimBackend
from shaketest.chain.earthquake import EarthquakeTest


class Failing(SimBackend):
    """The simulator, raising ``exc`` (a lost link, or a Ctrl-C) before frame ``fail_frame``
    of session ``fail_session`` plays."""

    sessions = 0

    def __init__(self, *args, fail_session, fail_frame, exc, **kw):
        super().__init__(*args, **kw)
        self.fail_session, self.fail_frame, self.exc = fail_session, fail_frame, exc

    def open(self):
        type(self).sessions += 1
        self.frames = 0
        return super().open()

    def play(self, drive):
        if type(self).sessions == self.fail_session and self.frames == self.fail_frame:
            raise self.exc
        self.frames += 1
        return super().play(drive)


@dataclasses.dataclass(frozen=True)
class FailingTest(EarthquakeTest):
    """An earthquake test whose backend is :class:`Failing`."""

    fail_session: int = 0
    fail_frame: int = 0
    exc: BaseException = RuntimeError("link lost")

    def new_backend(self):
        return Failing(self.plant, self.controller, seed=self.seed,
                       fail_session=self.fail_session, fail_frame=self.fail_frame, exc=self.exc)
