"""Loading of the shared library through cffi (ABI mode) and the helpers every
Python API area uses: array coercion with shape checks, status -> exception.

No algorithm lives here: Python converts arrays and raises exceptions."""
import os
import pathlib

import cffi
import numpy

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


def _library_candidates():
    """Where the shared library is looked for, in order: $SUBSFM_LIBRARY; the
    checkout's build/ when running from a checkout (PYTHONPATH=bindings/python);
    the libdir `pip install` recorded from `pkg-config subsfm` (the library of
    `make install`); the system loader's search (LD_LIBRARY_PATH, ldconfig);
    the default PREFIX of `make install`, /usr/local/lib."""
    name = "libsubsfm.so.%d" % EXPECTED_MAJOR
    env = os.environ.get("SUBSFM_LIBRARY")
    if env:
        return [env]  # an explicit choice: no fallback hides a wrong path
    out = []
    if (_CHECKOUT / "include" / "subsfm.h").exists():
        out.append(str(_CHECKOUT / "build" / name))
    try:
        from ._build_config import LIBDIR  # written by `pip install` (setup.py)
    except ImportError:
        LIBDIR = None
    if LIBDIR:
        out.append(os.path.join(LIBDIR, name))
    out += [name, os.path.join("/usr/local/lib", name)]
    return out


def _open_library():
    """(cffi library, the path or name it was opened by)."""
    tried = []
    for path in _library_candidates():
        if os.sep in path and not os.path.exists(path):
            tried.append("%s (absent)" % path)
            continue
        try:
            return ffi.dlopen(path), path
        except OSError as exc:
            tried.append("%s (%s)" % (path, str(exc).split(":")[-1].strip()))
    raise ImportError("subsfm: cannot load the C library; tried: %s. Build and install it "
                      "with `make && make install` (then `ldconfig` for a system prefix), or "
                      "set SUBSFM_LIBRARY=/path/to/libsubsfm.so.%d" % ("; ".join(tried),
                                                                     EXPECTED_MAJOR))


# The library's small matrices run 10-200x slower on a threaded OpenBLAS, and
# its output bits depend on the BLAS thread count (README, "Determinism"): one
# thread unless the caller chose otherwise. Read by OpenBLAS when it loads,
# i.e. at the dlopen below (numpy's own BLAS is another library).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

ffi = cffi.FFI()
ffi.cdef(_cdef_text())
lib, LIBRARY = _open_library()

if lib.subsfm_version_number() // 10000 != EXPECTED_MAJOR:
    raise ImportError("subsfm: the bindings need major version %d, the library is %s"
                      % (EXPECTED_MAJOR, ffi.string(lib.subsfm_version_string()).decode()))


class Error(Exception):
    """A subsfm status other than success. `.status` is the numeric code,
    `.text` the library's own text for it, `.hint` what Python could add about
    the likely cause (may be empty)."""

    def __init__(self, status, context="", hint=""):
        self.status = int(status)
        text = ffi.string(lib.subsfm_status_string(self.status)).decode()
        self.text = text
        self.hint = hint
        msg = "%s (status %d)" % (text, self.status)
        if context:
            msg = "%s: %s" % (context, msg)
        if hint:
            msg = "%s: %s" % (msg, hint)
        super().__init__(msg)


def status_string(status):
    """The library's text for a status code."""
    return ffi.string(lib.subsfm_status_string(int(status))).decode()


def check(status, context="", hint=None):
    """Raise Error for a negative (error) status; return the status otherwise.
    hint: None or a function of the status returning text to add to the
    message (called only on error)."""
    status = int(status)
    if status < 0:
        raise Error(status, context, hint(status) if hint else "")
    return status


INT_MAX = 2**31 - 1


def as_array(value, shape, name):
    """`value` as a C-contiguous float64 array of `shape`. Each entry of
    `shape` is an int (that size exactly), a str naming a free axis ("nf",
    "np", ...), a (name, size) pair (an axis whose size another argument set)
    or None (a free axis called "n"). Real numbers only: integer and floating
    inputs are converted; complex, boolean, string and object inputs are
    refused (a cast would drop an imaginary part or parse text silently).
    A 0-d input is never promoted to 1-d. Raises ValueError naming the axes,
    e.g. "x must have shape (nf, np, 2), got (20, 8, 3)", and for an axis above
    INT_MAX (the library counts in C int) before any copy is made."""
    try:
        arr = numpy.asarray(value)
    except (TypeError, ValueError) as exc:
        raise ValueError("%s must be a float array of shape %s: %s" % (name, _shape_text(shape), exc))
    if arr.dtype.kind not in "fiu":
        raise ValueError("%s must be a real float array of shape %s, got dtype %s"
                         % (name, _shape_text(shape), arr.dtype))
    if arr.ndim != len(shape) or any(not _axis_matches(s, a) for s, a in zip(shape, arr.shape)):
        raise ValueError("%s must have shape %s, got %s" % (name, _shape_text(shape), arr.shape))
    for axis, size in zip(shape, arr.shape):
        if size > INT_MAX:
            raise ValueError("%s: axis %s has %d entries; the library counts in C int (at most %d)"
                             % (name, _axis_text(axis), size, INT_MAX))
    return numpy.ascontiguousarray(arr, dtype=numpy.float64)


def _axis_matches(axis, size):
    if axis is None or isinstance(axis, str):
        return True
    if isinstance(axis, tuple):
        return axis[1] == size
    return axis == size


def _axis_text(axis):
    if axis is None:
        return "n"
    if isinstance(axis, tuple):
        return "%s=%d" % axis
    return str(axis)


def _shape_text(shape):
    return "(" + ", ".join(_axis_text(a) for a in shape) + ("," if len(shape) == 1 else "") + ")"


def as_bool(value, name):
    """value as 0/1 for a C int flag: only True, False and numpy booleans are
    accepted ("no", 2, None raise ValueError naming `name`)."""
    if isinstance(value, (bool, numpy.bool_)):
        return 1 if value else 0
    raise ValueError("%s must be True or False, got %r" % (name, value))


def _number(value, name, cast):
    """cast(value) for cast int or float. Accepted: Python and numpy integers
    and floats (and 0-d arrays of them); ValueError naming `name` for text,
    booleans, None, complex values, arrays of any size, and (cast int) fractions."""
    if isinstance(value, numpy.ndarray) and value.ndim == 0:
        value = value[()]
    if isinstance(value, (bool, numpy.bool_)) or not isinstance(
            value, (int, float, numpy.integer, numpy.floating)):
        raise ValueError("%s must be a number, got %r" % (name, value))
    if cast is int and isinstance(value, (float, numpy.floating)) and not float(value).is_integer():
        raise ValueError("%s must be an integer, got %r" % (name, value))
    try:
        return cast(value)
    except (OverflowError, TypeError, ValueError) as exc:
        raise ValueError("%s: %s" % (name, exc))


def as_float(value, name):
    """value as a Python float (the rules of set_option); ValueError naming `name`."""
    return _number(value, name, float)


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
    a boolean, complex, a fraction for an integer field, out of range) raises
    ValueError naming the field."""
    v = _number(value, name, cast)
    try:
        setattr(opts, name, v)
    except (OverflowError, TypeError, ValueError) as exc:
        raise ValueError("%s: %s" % (name, exc))


def set_flag(opts, name, value):
    """opts.name = 1 or 0 for a boolean keyword (as_bool)."""
    setattr(opts, name, as_bool(value, name))


def dptr(arr):
    """A `double *` into a C-contiguous float64 array, without a copy."""
    assert arr.dtype == numpy.float64 and arr.flags.c_contiguous
    return ffi.cast("double *", ffi.from_buffer(arr))


def iptr(arr):
    """An `int *` into a C-contiguous int32 array, without a copy."""
    assert arr.dtype == numpy.int32 and arr.flags.c_contiguous
    return ffi.cast("int *", ffi.from_buffer(arr))


def workspace(nbytes):
    """A buffer of nbytes aligned to SUBSFM_WORKSPACE_ALIGNMENT, as a cffi pointer
    kept alive by the returned numpy array (return both, keep the array)."""
    align = lib.SUBSFM_WORKSPACE_ALIGNMENT
    raw = numpy.empty(int(nbytes) + align, dtype=numpy.uint8)
    offset = (-raw.ctypes.data) % align
    buf = raw[offset:offset + int(nbytes)]
    return buf, ffi.cast("void *", ffi.from_buffer(buf))
