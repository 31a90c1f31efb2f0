"""The evaluation tools of paper 000 (planar small baselines), section 4:
error measures in degrees, the outlier rule, and the Table 1 scene generator.

Every function is a thin call into src/eval: arrays are checked and passed
without copies, statuses become subsfm.Error."""
from __future__ import annotations

import collections
from typing import Optional, Tuple

import numpy
from numpy.typing import ArrayLike

from ._lib import as_array, as_float, check, dptr, ffi, iptr, lib, set_option

MOTIONS = {
    "general": lib.SUBSFM_MOTION_GENERAL,
    "planar": lib.SUBSFM_MOTION_PLANAR,
    "linear": lib.SUBSFM_MOTION_LINEAR,
}

SmallBaselineScene = collections.namedtuple("SmallBaselineScene", "x R T Z normal tau")
SmallBaselineScene.__doc__ = """A scene of scene_small_baseline() with its ground truth.

x (nf, np, 2)   normalised image coordinates (noisy if noise_px > 0)
R (nf, 3, 3)    rotations, R[0] = I
T (nf, 3)       camera centres in frame-0 coordinates, T[0] = 0
Z (np,)         depths in frame 0
normal (3,)     unit normal of the plane of motion (planar), a unit vector
                perpendicular to the line (linear), None for general motion
tau             the drawn max_i |T^i| / min_p Z_p"""


def _pair(value, name):
    """(lo, hi) from a pair or a single number (lo = hi)."""
    v = as_array(numpy.ravel(value), ("n",), name)
    if v.size == 1:
        return float(v[0]), float(v[0])
    if v.size != 2:
        raise ValueError("%s must be a number or a pair (lo, hi), got %r" % (name, value))
    return float(v[0]), float(v[1])


def scene_small_baseline(np: int = 20, nf: int = 8, motion: str = "general",
                         tau=(0.1, 0.2), noise_px: float = 0.0, fov_deg: float = 90.0,
                         depth=(100.0, 400.0), image_size_px: float = 500.0,
                         max_rotation_deg: float = 10.0, seed: int = 0) -> SmallBaselineScene:
    """Draws one synthetic scene of paper 000, Table 1 (defaults: Table 1 with
    tau in 0.1-0.2, no noise): np points uniform in the truncated pyramid of
    the field of view between depth[0] and depth[1] (units of focal length),
    nf frames with translations of rank 3, 2 or 1 ("general", "planar",
    "linear") scaled so that T_max / Z_min = tau (drawn uniformly in the pair
    `tau`), rotations up to max_rotation_deg, Gaussian pixel noise of std
    noise_px for an image of image_size_px pixels. The same arguments give the
    same arrays; the same seed with another noise_px gives the same geometry.
    Returns a SmallBaselineScene. Raises ValueError for an unknown motion and
    subsfm.Error (BAD_SIZE, BAD_OPTION, ...) for values the library rejects."""
    if motion not in MOTIONS:
        raise ValueError("motion must be one of %s, got %r" % (sorted(MOTIONS), motion))
    opts = ffi.new("subsfm_sb_scene_options *")
    lib.subsfm_sb_scene_options_init(opts)
    set_option(opts, "np", np, int)
    set_option(opts, "nf", nf, int)
    set_option(opts, "seed", seed, int)
    opts.motion = MOTIONS[motion]
    opts.tau_min, opts.tau_max = _pair(tau, "tau")
    opts.depth_min, opts.depth_max = _pair(depth, "depth")
    set_option(opts, "fov_deg", fov_deg, float)
    set_option(opts, "image_size_px", image_size_px, float)
    set_option(opts, "max_rotation_deg", max_rotation_deg, float)
    set_option(opts, "noise_px", noise_px, float)
    # Sizes the library rejects still get (tiny) buffers, so that the library
    # itself reports them.
    n_pts, n_frames = max(opts.np, 1), max(opts.nf, 1)
    x = numpy.empty((n_frames, n_pts, 2))
    R = numpy.empty((n_frames, 3, 3))
    T = numpy.empty((n_frames, 3))
    Z = numpy.empty(n_pts)
    normal = numpy.empty(3)
    tau_out = ffi.new("double *")
    check(lib.subsfm_sb_scene_generate(dptr(x), dptr(R), dptr(T), dptr(Z), dptr(normal),
                                       tau_out, opts), "scene_small_baseline")
    return SmallBaselineScene(x, R, T, Z, None if motion == "general" else normal, tau_out[0])


def _pair_of_arrays(a_true, a_est, shape, names):
    a = as_array(a_true, shape, names[0])
    bound = tuple((axis, size) if isinstance(axis, str) else axis
                  for axis, size in zip(shape, a.shape))
    b = as_array(a_est, bound, names[1])
    return a, b


def rotation_error(R_true: ArrayLike, R_est: ArrayLike):
    """Angle of R_true R_est^T in degrees. For (3, 3) inputs a float; for
    stacks (n, 3, 3) an array of n angles (frame 0 included)."""
    Rt = numpy.asarray(R_true)
    shape = (3, 3) if Rt.ndim == 2 else ("n", 3, 3)
    a, b = _pair_of_arrays(R_true, R_est, shape, ("R_true", "R_est"))
    out = ffi.new("double *")
    if a.ndim == 2:
        check(lib.subsfm_rotation_error(out, dptr(a), dptr(b)), "rotation_error")
        return out[0]
    errs = numpy.empty(a.shape[0])
    for i in range(a.shape[0]):
        check(lib.subsfm_rotation_error(out, dptr(a[i]), dptr(b[i])), "rotation_error")
        errs[i] = out[0]
    return errs


def rotation_error_mean(R_true: ArrayLike, R_est: ArrayLike) -> float:
    """Mean rotation error in degrees over frames 1..nf-1 of (nf, 3, 3) stacks."""
    a, b = _pair_of_arrays(R_true, R_est, ("nf", 3, 3), ("R_true", "R_est"))
    out = ffi.new("double *")
    check(lib.subsfm_rotation_error_mean(out, dptr(a), dptr(b), a.shape[0]), "rotation_error_mean")
    return out[0]


def vector_angle_error(v_true: ArrayLike, v_est: ArrayLike) -> float:
    """Angle in degrees between two vectors of equal length (not sign invariant)."""
    a, b = _pair_of_arrays(v_true, v_est, ("n",), ("v_true", "v_est"))
    out = ffi.new("double *")
    check(lib.subsfm_vector_angle_error(out, dptr(a), dptr(b), a.shape[0]), "vector_angle_error")
    return out[0]


def translation_error(T_true: ArrayLike, T_est: ArrayLike) -> float:
    """Angle in degrees between the stacked translations of frames 1..nf-1 of
    (nf, 3) arrays: invariant to a positive global scale, 180 for a sign flip."""
    a, b = _pair_of_arrays(T_true, T_est, ("nf", 3), ("T_true", "T_est"))
    out = ffi.new("double *")
    check(lib.subsfm_translation_error(out, dptr(a), dptr(b), a.shape[0]), "translation_error")
    return out[0]


def depth_error(Z_true: ArrayLike, Z_est: ArrayLike) -> float:
    """Angle in degrees between the depth vectors (np,): 180 for a sign flip."""
    a, b = _pair_of_arrays(Z_true, Z_est, ("np",), ("Z_true", "Z_est"))
    out = ffi.new("double *")
    check(lib.subsfm_depth_error(out, dptr(a), dptr(b), a.shape[0]), "depth_error")
    return out[0]


def normal_error(n_true: ArrayLike, n_est: ArrayLike) -> float:
    """Angle in [0, 90] degrees between the lines of two plane normals (3,)."""
    a, b = _pair_of_arrays(n_true, n_est, (3,), ("n_true", "n_est"))
    out = ffi.new("double *")
    check(lib.subsfm_normal_error(out, dptr(a), dptr(b)), "normal_error")
    return out[0]


def outliers(errors: ArrayLike, k_sigma: float = 8.0) -> Tuple[numpy.ndarray, int]:
    """The outlier rule of paper 000, section 4.1, on errors (ntrials, nparams):
    a trial is an outlier when any of its errors exceeds that parameter's mean
    by k_sigma standard deviations (non-finite errors are outliers). Returns
    (mask, count) with mask a boolean array (ntrials,)."""
    e = as_array(errors, ("ntrials", "nparams"), "errors")
    k = as_float(k_sigma, "k_sigma")
    flags = numpy.empty(e.shape[0], dtype=numpy.int32)
    count = ffi.new("int *")
    check(lib.subsfm_outliers(iptr(flags), count, dptr(e), e.shape[0], e.shape[1], k), "outliers")
    return flags.astype(bool), count[0]


def reprojection_rms(x: ArrayLike, R: ArrayLike, T: ArrayLike, Z: ArrayLike,
                     visible: Optional[ArrayLike] = None) -> float:
    """RMS re-projection distance, in normalised units, of the calibrated
    solution R (nf, 3, 3), T (nf, 3), Z (np,) on x (nf, np, 2), over the
    observed entries of frames 1..nf-1 under paper 000's model (1) (frame 0
    holds the rays): subsfm_reprojection_rms, the figure small_baseline() and
    refine() report as `residual`. visible (nf, np) bool mask or None; frame 0
    must observe every point. Multiply by the focal length for pixels."""
    from .refine import _residual, _visibility
    xa = as_array(x, ("nf", "np", 2), "x")
    nf, np_ = xa.shape[0], xa.shape[1]
    Ra = as_array(R, (("nf", nf), 3, 3), "R")
    Ta = as_array(T, (("nf", nf), 3), "T")
    Za = as_array(Z, (("np", np_),), "Z")
    vis = _visibility(visible, nf, np_) if visible is not None else None
    return _residual(xa, vis, Ra, Ta, Za, "reprojection_rms")
