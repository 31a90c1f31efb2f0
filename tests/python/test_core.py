"""The shim itself: loading, version, status texts, errors."""
import numpy as np
import pytest

import subsfm
from subsfm import _lib


def test_version_matches_header():
    assert subsfm.version_number == _lib.lib.SUBSFM_VERSION_NUMBER
    major, minor, patch = (int(v) for v in subsfm.__version__.split("."))
    assert subsfm.version_number == major * 10000 + minor * 100 + patch
    assert major == _lib.EXPECTED_MAJOR


def test_status_strings():
    assert subsfm.status_string(0) == "ok"
    assert subsfm.status_string(999) == "unknown subsfm status"
    texts = {subsfm.status_string(s) for s in range(-19, 3)}
    assert len(texts) == 22


def test_error_carries_status_and_text():
    err = subsfm.Error(_lib.lib.SUBSFM_ERR_NONFINITE, "demo")
    assert err.status == -8
    assert "NaN" in str(err) and "demo" in str(err)
    with pytest.raises(subsfm.Error) as info:
        _lib.check(-5)
    assert info.value.status == -5
    assert _lib.check(2) == 2


def test_as_array_checks_shape_and_converts():
    a = _lib.as_array([[1, 2], [3, 4]], (2, 2), "a")
    assert a.dtype == np.float64 and a.flags.c_contiguous
    with pytest.raises(ValueError, match=r"x must have shape \(n, 3\)"):
        _lib.as_array(np.zeros((4, 2)), (None, 3), "x")
    with pytest.raises(ValueError):
        _lib.as_array("abc", (1,), "s")


def test_workspace_is_aligned():
    for n in (1, 17, 1000):
        buf, ptr = _lib.workspace(n)
        assert buf.ctypes.data % _lib.lib.SUBSFM_WORKSPACE_ALIGNMENT == 0
        assert buf.nbytes == n
