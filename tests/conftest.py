"""Fixtures shared by the suite."""

import os
import signal

import pytest


def pytest_collection_modifyitems(config, items):
    """Tests marked ``slow`` run only with ``SHAKETEST_SLOW=1`` (the full README walk)."""
    if os.environ.get("SHAKETEST_SLOW") == "1":
        return
    skip = pytest.mark.skip(reason="slow: set SHAKETEST_SLOW=1 to run it")
    for item in items:
        if "slow" in item.keywords:
            item.add_marker(skip)


@pytest.fixture
def sigint():
    """SIGINT raises KeyboardInterrupt, as Ctrl-C in a terminal does, for this test only.

    A suite started with SIGINT ignored (``nohup``, a background job of a script) would
    otherwise swallow every simulated Ctrl-C: ``_thread.interrupt_main`` does nothing for an
    ignored signal, and a child process inherits the ignored disposition (a handled one is
    reset to the default on exec, so children started inside this fixture get Ctrl-C).
    """
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
