"""The writer's string attributes (HDF5's own calls) are the attributes h5py's ``attrs[k] = v``
makes: the same HDF5 type, space and value, read back alike; other values go through h5py."""

import h5py
import numpy as np
import pytest

from shaketest.artifacts.writer import set_attr

VALUES = ["m/s²", "", '{"a": [1, 2.5], "b": "ü"}', "line\nbreak", "x" * 100_000, 3.5, 7,
          np.float64(0.1), True, np.arange(3.0), "null"]


def _described(attrs, name):
    at = attrs.get_id(name)
    t = at.get_type()
    info = (str(at.dtype), at.shape, t.get_class(), at.get_space().get_simple_extent_type())
    if t.get_class() == h5py.h5t.STRING:
        info += (t.is_variable_str(), t.get_cset(), t.get_strpad())
    value = attrs[name]
    return info, (type(value), value.tolist() if isinstance(value, np.ndarray) else value)


@pytest.mark.parametrize("value", VALUES, ids=range(len(VALUES)))
def test_set_attr_makes_what_h5py_makes(tmp_path, value):
    with h5py.File(tmp_path / "a.h5", "w") as f:
        for obj in (f, f.create_dataset("d", data=np.zeros(2))):
            obj.attrs["theirs"] = value
            set_attr(obj, "ours", value)
            set_attr(obj, "twice", "first")
            set_attr(obj, "twice", value)  # replaces, as attrs[k] = v does
    with h5py.File(tmp_path / "a.h5") as f:
        for obj in (f, f["d"]):
            assert _described(obj.attrs, "ours") == _described(obj.attrs, "theirs")
            assert _described(obj.attrs, "twice") == _described(obj.attrs, "theirs")
            assert sorted(obj.attrs) == ["ours", "theirs", "twice"]
