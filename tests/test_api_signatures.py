"""The API's stage calls introspect as their targets, not as ``(*args, **kwargs)`` (issue 23)."""

import inspect

import pytest

import shaketest


@pytest.mark.parametrize("name, first", [("pretest", "backend"), ("identify", "drive"),
                                         ("invert", "imp"), ("iterate", "test"),
                                         ("report", "paths")])
def test_stage_calls_have_their_targets_signature(name, first):
    call = getattr(shaketest, name)
    parameters = list(inspect.signature(call).parameters)
    assert parameters[0] == first
    assert not any(p.kind is p.VAR_POSITIONAL for p in inspect.signature(call).parameters.values())


def test_signature_binds_like_the_call():
    signature = inspect.signature(shaketest.iterate)
    bound = signature.bind("test", "run.h5")
    assert bound.arguments["output"] == "run.h5"
    with pytest.raises(TypeError):
        signature.bind()
