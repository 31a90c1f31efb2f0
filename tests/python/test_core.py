"""The shim itself: loading, version, status texts, errors."""
import os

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


@pytest.mark.parametrize("value", [
    np.array([1.0 + 2.0j, 3.0]),       # a cast would drop the imaginary part
    np.array([True, False]),
    np.array(["1.5", "2.5"]),          # a cast would parse the text
    np.array([1.0, None], dtype=object),
])
def test_as_array_refuses_non_real_dtypes(value):
    with pytest.raises(ValueError, match=r"v must be a real float array of shape \(2,\)"):
        _lib.as_array(value, (2,), "v")


def test_as_array_accepts_integer_and_float32_input():
    for value in (np.array([1, 2], dtype=np.int64), np.array([1, 2], dtype=np.uint8),
                  np.array([1.5, 2.5], dtype=np.float32)):
        a = _lib.as_array(value, (2,), "v")
        assert a.dtype == np.float64 and a.tolist() == value.astype(np.float64).tolist()


def test_public_functions_refuse_complex_arrays():
    x = np.zeros((4, 20, 2), dtype=complex)
    with pytest.raises(ValueError, match="x must be a real float array"):
        subsfm.small_baseline(x)
    with pytest.raises(ValueError, match="u must be a real float array"):
        subsfm.projective(np.zeros((3, 10, 2), dtype=complex))
    with pytest.raises(ValueError, match="R_true must be a real float array"):
        subsfm.rotation_error(np.eye(3) + 0j, np.eye(3))


def test_option_values_must_be_numbers_of_the_c_type():
    with pytest.raises(ValueError, match="tolerance must be a number"):
        subsfm.projective(np.zeros((3, 10, 2)), tolerance="1e-9")
    with pytest.raises(ValueError, match="max_iterations"):
        subsfm.projective(np.zeros((3, 10, 2)), max_iterations=2 ** 40)
    with pytest.raises(ValueError, match="max_iterations"):
        subsfm.refine(np.zeros((2, 10, 2)), np.tile(np.eye(3), (2, 1, 1)), np.zeros((2, 3)),
                      Z=np.ones(10), max_iterations=2 ** 40)
    with pytest.raises(ValueError, match="noise_px must be a number"):
        subsfm.scene_small_baseline(noise_px="0.1")
    with pytest.raises(ValueError, match="window"):
        subsfm.ProjectiveStream(10, window=2 ** 40)
    with pytest.raises(ValueError, match="max_iterations must be an integer"):
        subsfm.small_baseline(np.zeros((4, 20, 2)), max_iterations=10.5)
    with pytest.raises(ValueError, match="seed must be an integer"):
        subsfm.scene_projective(seed=1.5)
    with pytest.raises(ValueError, match="n_points must be an integer"):
        subsfm.ProjectiveStream(10.5)
    assert subsfm.ProjectiveStream(10.0, capacity=4.0).capacity == 4


def test_workspace_is_aligned():
    for n in (1, 17, 1000):
        buf, ptr = _lib.workspace(n)
        assert buf.ctypes.data % _lib.lib.SUBSFM_WORKSPACE_ALIGNMENT == 0
        assert buf.nbytes == n


def test_missing_library_says_where_it_looked(tmp_path):
    import subprocess
    import sys
    env = dict(os.environ, SUBSFM_LIBRARY=str(tmp_path / "libsubsfm.so.0"))
    r = subprocess.run([sys.executable, "-c", "import subsfm"], capture_output=True, text=True,
                       env=env)
    assert r.returncode != 0
    assert ("cannot load the C library; tried: %s (absent). Build and install it with "
            "`make && make install`" % (tmp_path / "libsubsfm.so.0")) in r.stderr


def test_openblas_pinned_to_one_thread_unless_set():
    import subprocess
    import sys
    code = "import os, subsfm; print(os.environ['OPENBLAS_NUM_THREADS'])"
    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert out.stdout.strip() == "1", out.stderr
    env["OPENBLAS_NUM_THREADS"] = "2"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert out.stdout.strip() == "2", out.stderr
