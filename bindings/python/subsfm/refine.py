"""Re-projection error minimisation (src/refine): Levenberg-Marquardt over
cameras and points, calibrated (paper 000's "optimal" algorithm) and
projective (paper 001), with an optional robust loss.

Every function is a thin call into the C library: arrays are checked and
passed without copies, the workspace comes from the C size query, statuses
become subsfm.Error. Model, gauge and losses: include/subsfm.h, refine section."""
from __future__ import annotations

import collections
from typing import Optional

import numpy
from numpy.typing import ArrayLike

from . import _checks
from ._lib import as_array, as_bool, check, dptr, ffi, lib, set_flag, set_option, workspace

LOSSES = {
    "none": lib.SUBSFM_LOSS_NONE,
    "huber": lib.SUBSFM_LOSS_HUBER,
    "cauchy": lib.SUBSFM_LOSS_CAUCHY,
}

TERMINATIONS = {
    lib.SUBSFM_REFINE_STOP_COST: "cost",
    lib.SUBSFM_REFINE_STOP_STEP: "step",
    lib.SUBSFM_REFINE_STOP_GRADIENT: "gradient",
    lib.SUBSFM_REFINE_STOP_NO_DECREASE: "no_decrease",
    lib.SUBSFM_REFINE_STOP_MAX_ITERATIONS: "max_iterations",
    lib.SUBSFM_REFINE_STOP_UNCERTAINTY: "uncertainty",
}

Refinement = collections.namedtuple(
    "Refinement", "R T Z X normal cost initial_cost iterations accepted termination "
                  "converged history observed residual")
Refinement.__doc__ = """Result of refine().

R (nf, 3, 3), T (nf, 3)  cameras (R[0] = I, T[0] = 0), the scale of the start
Z (np,), X (np, 3)       depths in frame 0 and the points in frame-0 coordinates
normal (3,)              unit plane normal (planar=True), else None
cost, initial_cost       sum of rho(||r||^2) over the observed entries at the result
                         and at the start, r in normalised units
iterations, accepted     step attempts made and steps accepted
termination              "cost", "step", "gradient", "no_decrease", "max_iterations" or
                         "uncertainty" (the step left is below uncertainty_tolerance
                         standard errors)
converged                False only when max_iterations was reached
history                  (iterations + 1,) cost after each attempt (history=True), else None
observed                 entries the cost sums over (nf * np without a mask)
residual                 RMS re-projection distance in normalised units of the returned
                         (R, T, Z) (points on the frame-0 rays) over the observed entries
                         of frames 1..nf-1 (subsfm.reprojection_rms): the definition of
                         small_baseline()'s residual. `cost` is the minimised objective
                         (every frame, points X free), a different figure"""

ProjectiveRefinement = collections.namedtuple(
    "ProjectiveRefinement", "P X cost initial_cost iterations accepted termination converged "
                            "history")
ProjectiveRefinement.__doc__ = """Result of refine_projective().

P (m, 3, 4)   cameras (P[0] is the start's, held fixed; each P_i keeps its norm)
X (4, n)      homogeneous points (each column keeps its norm)
cost, ...     as Refinement, r in pixels"""


def _options(max_iterations, function_tolerance, step_tolerance, gradient_tolerance, loss,
             loss_scale_px, focal_px, planar, initial_damping, uncertainty_tolerance=0.0):
    if loss not in LOSSES:
        raise ValueError("loss must be one of %s, got %r" % (sorted(LOSSES), loss))
    opts = ffi.new("subsfm_refine_options *")
    lib.subsfm_refine_options_init(opts)
    set_option(opts, "max_iterations", max_iterations, int)
    set_option(opts, "function_tolerance", function_tolerance, float)
    set_option(opts, "step_tolerance", step_tolerance, float)
    set_option(opts, "gradient_tolerance", gradient_tolerance, float)
    opts.loss = LOSSES[loss]
    set_option(opts, "loss_scale_px", loss_scale_px, float)
    set_option(opts, "focal_px", focal_px, float)
    set_flag(opts, "planar", planar)
    set_option(opts, "initial_damping", initial_damping, float)
    set_option(opts, "uncertainty_tolerance", uncertainty_tolerance, float)
    return opts


def _report():
    rep = ffi.new("subsfm_refine_report *")
    lib.subsfm_refine_report_init(rep)
    return rep


def _history(opts, want):
    if not as_bool(want, "history"):
        return None, ffi.NULL
    h = numpy.empty(max(opts.max_iterations, 0) + 1)
    return h, dptr(h)


def _visibility(visible, nf, np_):
    """The mask `visible` (nf, np) as a C-contiguous uint8 array for the library,
    which checks its rules (subsfm_refine_solve_visible()); entries other than
    0 and 1 become 2, so that no integer wraps to a valid byte."""
    try:
        v = numpy.asarray(visible)
    except (TypeError, ValueError) as exc:
        raise ValueError("visible must be a bool or 0/1 integer array of shape (nf=%d, np=%d): %s"
                         % (nf, np_, exc))
    if v.dtype.kind not in "biu":
        raise ValueError("visible must be a bool or 0/1 integer array of shape (nf=%d, np=%d), got "
                         "dtype %s" % (nf, np_, v.dtype))
    if v.shape != (nf, np_):
        raise ValueError("visible must have shape (nf=%d, np=%d) like x without its last axis, "
                         "got %s" % (nf, np_, v.shape))
    if v.dtype.kind != "b":
        v = numpy.where((v == 0) | (v == 1), v, 2)
    return numpy.ascontiguousarray(v, dtype=numpy.uint8)


def _uint8_ptr(arr):
    return ffi.cast("unsigned char *", ffi.from_buffer(arr)) if arr is not None else ffi.NULL


def _residual(x, vis, R, T, Z, context):
    """subsfm_reprojection_rms of (R, T, Z) on x (with the mask vis or None)."""
    out = ffi.new("double *")
    check(lib.subsfm_reprojection_rms(out, dptr(x), _uint8_ptr(vis), dptr(R), dptr(T), dptr(Z),
                                      x.shape[0], x.shape[1]), context)
    return float(out[0])


def refine(x: ArrayLike, R: ArrayLike, T: ArrayLike, Z: Optional[ArrayLike] = None,
           X: Optional[ArrayLike] = None, planar: bool = False,
           normal: Optional[ArrayLike] = None, loss: str = "none", loss_scale_px: float = 1.0,
           focal_px: float = 1.0, max_iterations: int = 100, function_tolerance: float = 1e-12,
           step_tolerance: float = 1e-12, gradient_tolerance: float = 1e-12,
           initial_damping: float = 1e-4, history: bool = False,
           visible: Optional[ArrayLike] = None,
           uncertainty_tolerance: float = 0.1) -> Refinement:
    """Minimises the calibrated re-projection error of paper 000 (its
    "optimal" algorithm) from the start (R, T, Z) or (R, T, X).

    x (nf, np, 2) normalised image coordinates, frame 0 included; R (nf, 3, 3)
    and T (nf, 3) the start cameras (frame 0 is taken as I, 0); Z (np,) start
    depths (points on the frame-0 rays) or X (np, 3) start points. planar=True
    keeps the camera centres in a plane through frame 0's, with the start
    normal `normal` (3,) or, if None, the direction of least spread of T.
    loss "none", "huber" or "cauchy" with scale loss_scale_px pixels, converted
    with focal_px pixels per normalised unit. visible (nf, np) bool or 0/1
    array, None for all: which entries of x were observed (tracks that drop
    out); the others are never read (NaN is fine there) and contribute
    nothing. Frame 0 must observe every point, every point some other frame,
    every other frame at least 3 points (subsfm_refine_solve_visible()).
    uncertainty_tolerance (loss "none"): stop once the Gauss-Newton step left
    is at most this many standard errors of the estimate (every unknown then
    within about that fraction of its standard error of the exact minimum);
    0 runs to the exact minimum (the tolerances above).
    Returns a Refinement (the outputs are new arrays; the inputs are not
    modified). Raises ValueError for wrong shapes, an unknown loss or a bad
    mask and subsfm.Error for statuses the library returns (BAD_SIZE,
    NONFINITE, POINT_AT_INFINITY, DEGENERATE, ...)."""
    x = as_array(x, ("nf", "np", 2), "x")
    nf, np_ = x.shape[0], x.shape[1]
    vis = _visibility(visible, nf, np_) if visible is not None else None
    if vis is None:
        _checks.refuse_missing_markers(x, "x", "refine")
    _checks.refuse_pixels(x[numpy.broadcast_to(vis[..., None] == 1, x.shape)]
                          if vis is not None else x, "x", "refine")
    R = as_array(R, (("nf", nf), 3, 3), "R")
    T = as_array(T, (("nf", nf), 3), "T")
    if X is None and Z is None:
        raise ValueError("refine needs start depths Z (np,) or start points X (np, 3)")
    Xa = as_array(X, (("np", np_), 3), "X") if X is not None else None
    Za = as_array(Z, (("np", np_),), "Z") if Xa is None else None
    na = as_array(normal, (3,), "normal") if normal is not None else None
    opts = _options(max_iterations, function_tolerance, step_tolerance, gradient_tolerance, loss,
                    loss_scale_px, focal_px, planar, initial_damping, uncertainty_tolerance)
    size = ffi.new("size_t *")
    check(lib.subsfm_refine_workspace_size(size, nf, np_, opts), "refine")
    buf, ptr = workspace(size[0])
    R_out = numpy.empty((nf, 3, 3))
    T_out = numpy.empty((nf, 3))
    Z_out = numpy.empty(np_)
    X_out = numpy.empty((np_, 3))
    n_out = numpy.empty(3)
    rep = _report()
    hist, hptr = _history(opts, history)
    vptr = _uint8_ptr(vis)
    hint = _checks.visibility_hint if vis is not None else _checks.track_hint(x, "x")
    status = check(lib.subsfm_refine_solve_visible(
        dptr(R_out), dptr(T_out), dptr(Z_out), dptr(X_out), dptr(n_out), rep, hptr, dptr(x),
        vptr, dptr(R), dptr(T), dptr(Za) if Za is not None else ffi.NULL,
        dptr(Xa) if Xa is not None else ffi.NULL, dptr(na) if na is not None else ffi.NULL,
        nf, np_, opts, ptr, size[0]), "refine", hint)
    del buf
    return Refinement(R_out, T_out, Z_out, X_out, n_out if opts.planar else None, rep.final_cost,
                      rep.initial_cost, rep.iterations, rep.accepted,
                      TERMINATIONS.get(rep.termination, "unknown"),
                      status == lib.SUBSFM_OK,
                      hist[:rep.iterations + 1].copy() if hist is not None else None,
                      int(vis.sum()) if vis is not None else nf * np_,
                      _residual(x, vis, R_out, T_out, Z_out, "refine"))


def refine_projective(u: ArrayLike, P: ArrayLike, X: ArrayLike, loss: str = "none",
                      loss_scale_px: float = 1.0, max_iterations: int = 100,
                      function_tolerance: float = 1e-12, step_tolerance: float = 1e-12,
                      gradient_tolerance: float = 1e-12, initial_damping: float = 1e-4,
                      history: bool = False,
                      visible: Optional[ArrayLike] = None) -> ProjectiveRefinement:
    """Minimises the projective re-projection error in pixels from the start
    cameras P (m, 3, 4) and homogeneous points X (4, n), for the pixel
    coordinates u (m, n, 2). Gauge: P[0] fixed, each P_i and X_j on the sphere
    of its start norm, 4 directions of P[1] fixed (include/subsfm.h). loss and
    loss_scale_px as refine(). visible (m, n) bool or 0/1 marks the observed
    entries (u may be NaN elsewhere; every point seen in >= 2 images, every
    image but the first sees >= 6 points:
    subsfm_refine_projective_solve_visible()); the cost then sums over them.
    Returns a ProjectiveRefinement. Raises ValueError for wrong shapes and
    subsfm.Error for library statuses (a mask breaking the rules: DEGENERATE,
    BAD_SIZE)."""
    u = as_array(u, ("m", "n", 2), "u")
    m, n = u.shape[0], u.shape[1]
    vis = _visibility(visible, m, n) if visible is not None else None
    if vis is None:
        _checks.refuse_missing_markers(u, "u", "refine_projective")
    P = as_array(P, (("m", m), 3, 4), "P")
    X = as_array(X, (4, ("n", n)), "X")
    opts = _options(max_iterations, function_tolerance, step_tolerance, gradient_tolerance, loss,
                    loss_scale_px, 1.0, False, initial_damping)
    size = ffi.new("size_t *")
    check(lib.subsfm_refine_projective_visible_workspace_size(size, _uint8_ptr(vis), m, n, opts),
          "refine_projective", _checks.refine_projective_visibility_hint if vis is not None
          else _checks.track_hint(u, "u", ("m", "n")))
    buf, ptr = workspace(size[0])
    P_out = numpy.empty((m, 3, 4))
    X_out = numpy.empty((4, n))
    rep = _report()
    hist, hptr = _history(opts, history)
    status = check(lib.subsfm_refine_projective_solve_visible(
        dptr(P_out), dptr(X_out), rep, hptr, dptr(u), _uint8_ptr(vis), dptr(P), dptr(X), m, n,
        opts, ptr, size[0]), "refine_projective",
        _checks.refine_projective_visibility_hint if vis is not None
        else _checks.track_hint(u, "u", ("m", "n")))
    del buf
    return ProjectiveRefinement(P_out, X_out, rep.final_cost, rep.initial_cost, rep.iterations,
                                rep.accepted, TERMINATIONS.get(rep.termination, "unknown"),
                                status == lib.SUBSFM_OK,
                                hist[:rep.iterations + 1].copy() if hist is not None else None)


# ---- refine=True of small_baseline() and projective() ------------------------------------

def _options_kwargs(options, caller):
    if options is None:
        return {}
    if not isinstance(options, dict):
        raise ValueError("%s: refine_options must be a dict of refine() keyword arguments" % caller)
    return dict(options)


def _refine_small_baseline(x, R, T, Z, normal, options):
    """The refinement small_baseline(refine=True) applies: subsfm.refine from the
    solver's R, T, Z (planar model with its normal when it found planar motion), rescaled
    to the solver's scale convention (the same mean depth). Returns (R, T, Z, normal,
    residual), residual subsfm_reprojection_rms of the returned R, T, Z (the definition of
    the C report's field, computed by the library on the arrays returned)."""
    kw = _options_kwargs(options, "small_baseline")
    kw.setdefault("planar", normal is not None)
    if kw["planar"] and normal is not None:
        kw.setdefault("normal", normal)
    out = refine(x, R, T, Z=Z, **kw)
    s = float(numpy.mean(Z)) / float(numpy.mean(out.Z))
    T, Z = out.T * s, out.Z * s
    vis = _visibility(kw["visible"], *x.shape[:2]) if kw.get("visible") is not None else None
    return (out.R, T, Z, out.normal if kw["planar"] else normal,
            _residual(x, vis, out.R, T, Z, "small_baseline"))


def projective_sigma_hat(u: ArrayLike, P: ArrayLike, X: ArrayLike,
                         visible: Optional[ArrayLike] = None) -> float:
    """sigma-hat of paper 001, (41), in pixels, for cameras P (m, 3, 4) and
    homogeneous points X (4, n) on the tracks u (m, n, 2): the figure
    projective() reports (subsfm_proj_sigma_hat). visible (m, n) bool or 0/1:
    the observed entries (u is not read elsewhere); the sum and the degrees of
    freedom d = 2 n_obs - 3 n_used - 11 m + 15 then count the observations of
    the tracks seen in at least 2 images, as projective(visible=) does.
    Raises subsfm.Error: BAD_SIZE when d <= 0, BAD_OPTION for a mask entry
    other than 0 or 1, NONFINITE, POINT_AT_INFINITY."""
    ua = as_array(u, ("m", "n", 2), "u")
    m, n = ua.shape[0], ua.shape[1]
    Pa = as_array(P, (("m", m), 3, 4), "P")
    Xa = as_array(X, (4, ("n", n)), "X")
    vis = _visibility(visible, m, n) if visible is not None else None
    out = ffi.new("double *")
    check(lib.subsfm_proj_sigma_hat(out, dptr(ua), _uint8_ptr(vis), dptr(Pa), dptr(Xa), m, n),
          "projective_sigma_hat", _checks.sigma_hat_hint(m, n, vis))
    return float(out[0])



def triangulate_projective(u: ArrayLike, P: ArrayLike, visible: Optional[ArrayLike] = None,
                           X_start: Optional[ArrayLike] = None):
    """Optimal triangulation with the cameras P (m, 3, 4) fixed
    (subsfm_proj_triangulate_visible): for every track of u (m, n, 2) seen in
    >= 2 images (visible (m, n) bool or 0/1, None: all), the point of least
    re-projection error: the global optimum for two views (Hartley-Sturm), the
    best of several starts for more (never worse than X_start (4, n) when
    given). Returns (X (4, n) unit-norm, zero for tracks left out;
    track_cost (n,) sums of squared errors in pixels^2)."""
    ua = as_array(u, ("m", "n", 2), "u")
    m, n = ua.shape[0], ua.shape[1]
    Pa = as_array(P, (("m", m), 3, 4), "P")
    vis = _visibility(visible, m, n) if visible is not None else None
    if vis is None:
        _checks.refuse_missing_markers(ua, "u", "triangulate_projective")
    Xs = as_array(X_start, (4, ("n", n)), "X_start") if X_start is not None else None
    size = ffi.new("size_t *")
    check(lib.subsfm_proj_triangulate_workspace_size(size, m, n), "triangulate_projective")
    buf, ptr = workspace(size[0])
    X = numpy.empty((4, n))
    cost = numpy.empty(n)
    check(lib.subsfm_proj_triangulate_visible(dptr(X), dptr(cost), dptr(ua), _uint8_ptr(vis), dptr(Pa),
                                              dptr(Xs) if Xs is not None else ffi.NULL, m, n, ptr, size[0]),
          "triangulate_projective")
    del buf
    return X, cost


def reconstruct_projective(u: ArrayLike, visible: ArrayLike, max_iterations: int = 500,
                           function_tolerance: float = 1e-12, step_tolerance: float = 1e-12,
                           gradient_tolerance: float = 1e-12) -> ProjectiveRefinement:
    """The library's chain for incomplete tracks (subsfm_proj_reconstruct_visible):
    the masked factorization of the tracks seen in >= 3 images, every track
    triangulated optimally, a Cauchy refinement, then least-squares rounds in
    rotating gauges with the optimal triangulation after each, until the cost
    stalls. u (m, n, 2) pixels, read only where visible (m, n) bool or 0/1.
    Returns a ProjectiveRefinement (P, X, cost = the final sum of squared
    errors in pixels^2, initial_cost after the first triangulation,
    iterations and accepted summed over the refinements, converged False
    when 12 rounds did not settle). max_iterations and the tolerances apply
    to each refinement."""
    ua = as_array(u, ("m", "n", 2), "u")
    m, n = ua.shape[0], ua.shape[1]
    vis = _visibility(visible, m, n)
    opts = _options(max_iterations, function_tolerance, step_tolerance, gradient_tolerance, "none",
                    1.0, 1.0, False, 1e-4)
    size = ffi.new("size_t *")
    hint = _checks.proj_visibility_hint(_checks.track_hint(ua, "u", ("m", "n")), vis)
    check(lib.subsfm_proj_reconstruct_visible_workspace_size(size, _uint8_ptr(vis), m, n),
          "reconstruct_projective", hint)
    buf, ptr = workspace(size[0])
    P = numpy.empty((m, 3, 4))
    X = numpy.empty((4, n))
    rep = _report()
    status = check(lib.subsfm_proj_reconstruct_visible(dptr(P), dptr(X), rep, dptr(ua), _uint8_ptr(vis), m, n,
                                                       opts, ptr, size[0]), "reconstruct_projective", hint)
    del buf
    return ProjectiveRefinement(P, X, rep.final_cost, rep.initial_cost, rep.iterations, rep.accepted,
                                TERMINATIONS.get(rep.termination, "unknown"), status == lib.SUBSFM_OK, None)

def _refine_projective_result(result, u, options, visible=None):
    """The refinement projective(refine=True) applies to a ProjectiveResult, in place:
    P and X from subsfm.refine_projective (over the mask `visible` when given),
    depths = (P_i X_j)_3, sigma_hat (41) of the refined P, X as the library
    computes it (subsfm_proj_sigma_hat: the squared distances over the counted
    observations, also when the refinement used a robust loss). Returns the result."""
    kw = _options_kwargs(options, "projective")
    kept = slice(None)
    if visible is not None:
        # the tracks the masked solve reconstructed: it leaves the others out with a zero
        # X column (tracks seen in one image), which the refinement's rules would refuse
        kept = numpy.any(result.X != 0.0, axis=0)
        kw["visible"] = visible[:, kept]
    out = refine_projective(u[:, kept], result.P, result.X[:, kept], **kw)
    result.P = out.P
    result.X = numpy.zeros_like(result.X)
    result.X[:, kept] = out.X
    result.depths = numpy.einsum("mk,kn->mn", out.P[:, 2, :], result.X)
    result.sigma_hat = projective_sigma_hat(u, out.P, result.X, visible)
    return result
