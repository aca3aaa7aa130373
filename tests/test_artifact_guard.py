"""An artifact never overwrites the file it was made from."""

import numpy as np
import pytest

from shaketest.artifacts import Artifact, file_digest, read_artifact, write_artifact
from shaketest.errors import InputError


def test_output_equal_to_input_is_refused_and_the_input_kept(tmp_path):
    first = Artifact("impedance")
    first.add("frequency", np.arange(4.0), "Hz")
    path = write_artifact(tmp_path / "x.h5", first)
    before = file_digest(path)
    derived = Artifact("inverse")
    derived.add("h_inv", np.ones(3), "s^2")
    derived.attrs["source"] = {"input": str(tmp_path / "." / "x.h5")}  # same file, other spelling
    with pytest.raises(InputError, match=r"the output is this stage's input"):
        write_artifact(path, derived)
    assert file_digest(path) == before and read_artifact(path).kind == "impedance"
    write_artifact(tmp_path / "y.h5", derived)  # another output is fine
