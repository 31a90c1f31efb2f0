"""Loading of the shared library through cffi (ABI mode) and the helpers every
Python API area uses: array coercion with shape checks, status -> exception.

No algorithm lives here: Python converts arrays and raises exceptions."""
import os
import pathlib

import cffi
import numpy as np

_HERE = pathlib.Path(__file__).resolve().parent
_CHECKOUT = _HERE.parent.parent.parent  # bindings/python/subsfm -> repository root

# The bindings are written against this major version of the C library.
EXPECTED_MAJOR = 0


def _cdef_text():
    """The cdef text derived from include/subsfm.h by the build (make writes
    _cdef.h); in a checkout without a build it is derived here the same way."""
    generated = _HERE / "_cdef.h"
    if generated.exists():
        return generated.read_text()
    header = _CHECKOUT / "include" / "subsfm.h"
    script = _CHECKOUT / "scripts" / "header_to_cdef.sh"
    if header.exists() and script.exists():
        import subprocess
        return subprocess.run(["sh", str(script), str(header)], check=True,
                              capture_output=True, text=True).stdout
    raise ImportError("subsfm: no cdef text: run 'make' in the checkout first")


def _library_path():
    env = os.environ.get("SUBSFM_LIBRARY")
    if env:
        return env
    built = _CHECKOUT / "build" / ("libsubsfm.so.%d" % EXPECTED_MAJOR)
    if built.exists():
        return str(built)
    return "libsubsfm.so.%d" % EXPECTED_MAJOR  # the system's loader search path


ffi = cffi.FFI()
ffi.cdef(_cdef_text())
lib = ffi.dlopen(_library_path())

if lib.subsfm_version_number() // 10000 != EXPECTED_MAJOR:
    raise ImportError("subsfm: the bindings need major version %d, the library is %s"
                      % (EXPECTED_MAJOR, ffi.string(lib.subsfm_version_string()).decode()))


class Error(Exception):
    """A subsfm status other than success. `.status` is the numeric code and the
    message is the library's own text for it."""

    def __init__(self, status, context=""):
        self.status = int(status)
        text = ffi.string(lib.subsfm_status_string(self.status)).decode()
        self.text = text
        msg = "%s (status %d)" % (text, self.status)
        if context:
            msg = "%s: %s" % (context, msg)
        super().__init__(msg)


def status_string(status):
    """The library's text for a status code."""
    return ffi.string(lib.subsfm_status_string(int(status))).decode()


def check(status, context=""):
    """Raise Error for a negative (error) status; return the status otherwise."""
    status = int(status)
    if status < 0:
        raise Error(status, context)
    return status


def as_array(value, shape, name):
    """`value` as a C-contiguous float64 array of `shape`, where None in the
    shape matches any size. Real numbers only: integer and floating inputs are
    converted; complex, boolean, string and object inputs are refused (a cast
    would drop an imaginary part or parse text silently). Raises ValueError
    naming the expected shape."""
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError) as exc:
        raise ValueError("%s must be a float array of shape %s: %s" % (name, _shape_text(shape), exc))
    if arr.dtype.kind not in "fiu":
        raise ValueError("%s must be a real float array of shape %s, got dtype %s"
                         % (name, _shape_text(shape), arr.dtype))
    arr = np.ascontiguousarray(arr, dtype=np.float64)
    if arr.ndim != len(shape) or any(s is not None and s != a for s, a in zip(shape, arr.shape)):
        raise ValueError("%s must have shape %s, got %s" % (name, _shape_text(shape), arr.shape))
    return arr


def _number(value, name, cast):
    """cast(value) for cast int or float; ValueError naming `name` for text,
    complex values and (cast int) fractions."""
    if isinstance(value, (str, bytes, complex, np.complexfloating)):
        raise ValueError("%s must be a number, got %r" % (name, value))
    if cast is int and isinstance(value, (float, np.floating)) and not float(value).is_integer():
        raise ValueError("%s must be an integer, got %r" % (name, value))
    try:
        return cast(value)
    except (OverflowError, TypeError, ValueError) as exc:
        raise ValueError("%s: %s" % (name, exc))


def as_int(value, name):
    """value as a Python int that fits a C int (an integral float is accepted);
    ValueError naming `name` for text, complex values, fractions and values
    outside the range of a C int."""
    v = _number(value, name, int)
    if not -2**31 <= v < 2**31:
        raise ValueError("%s: %d does not fit a C int" % (name, v))
    return v


def set_option(opts, name, value, cast):
    """opts.name = cast(value) for a field of a cffi options struct (cast int or
    float). A value that is not a real number of the field's C type (text,
    complex, a fraction for an integer field, out of range) raises ValueError
    naming the field."""
    v = _number(value, name, cast)
    try:
        setattr(opts, name, v)
    except (OverflowError, TypeError, ValueError) as exc:
        raise ValueError("%s: %s" % (name, exc))


def _shape_text(shape):
    return "(" + ", ".join("n" if s is None else str(s) for s in shape) + ")"


def dptr(arr):
    """A `double *` into a C-contiguous float64 array, without a copy."""
    assert arr.dtype == np.float64 and arr.flags.c_contiguous
    return ffi.cast("double *", ffi.from_buffer(arr))


def iptr(arr):
    """An `int *` into a C-contiguous int32 array, without a copy."""
    assert arr.dtype == np.int32 and arr.flags.c_contiguous
    return ffi.cast("int *", ffi.from_buffer(arr))


def workspace(nbytes):
    """A buffer of nbytes aligned to SUBSFM_WORKSPACE_ALIGNMENT, as a cffi pointer
    kept alive by the returned numpy array (return both, keep the array)."""
    align = lib.SUBSFM_WORKSPACE_ALIGNMENT
    raw = np.empty(int(nbytes) + align, dtype=np.uint8)
    offset = (-raw.ctypes.data) % align
    buf = raw[offset:offset + int(nbytes)]
    return buf, ffi.cast("void *", ffi.from_buffer(buf))
