"""Small-baseline calibrated structure from motion (paper 000): Oliensis'
iteration for general motion, the linear-motion solvers, automatic choice of
the motion type. A thin call into src/smallbase: arrays are checked and passed
without copies, the workspace comes from the C size query, statuses become
subsfm.Error (errors) or fields of the result (ROTATION_ONLY, NOT_CONVERGED)."""
from __future__ import annotations

import collections
from typing import Optional

import numpy
from numpy.typing import ArrayLike

from . import _checks
from ._lib import as_array, as_bool, check, dptr, ffi, lib, set_flag, set_option as _set, workspace

MOTIONS = {
    "auto": lib.SUBSFM_MOTION_AUTO,
    "general": lib.SUBSFM_MOTION_GENERAL,
    "planar": lib.SUBSFM_MOTION_PLANAR,
    "linear": lib.SUBSFM_MOTION_LINEAR,
}
MOTION_NAMES = {
    lib.SUBSFM_MOTION_GENERAL: "general",
    lib.SUBSFM_MOTION_PLANAR: "planar",
    lib.SUBSFM_MOTION_LINEAR: "linear",
    lib.SUBSFM_MOTION_ROTATION: "rotation",
}
METHODS = {
    "auto": lib.SUBSFM_SB_METHOD_AUTO,
    "general": lib.SUBSFM_SB_METHOD_GENERAL,
    "linear": lib.SUBSFM_SB_METHOD_LINEAR,
    "linear_motion": lib.SUBSFM_SB_METHOD_LINEAR_MOTION,
    "single_b": lib.SUBSFM_SB_METHOD_SINGLE_B,
    "multiple_b": lib.SUBSFM_SB_METHOD_MULTIPLE_B,
    "intersection": lib.SUBSFM_SB_METHOD_INTERSECTION,
    "hybrid": lib.SUBSFM_SB_METHOD_HYBRID,
}
METHOD_NAMES = {v: k for k, v in METHODS.items()}

class SmallBaselineResult(collections.namedtuple(
        "SmallBaselineResult",
        "R T Z normal motion method singular_values iterations converged residual noise_level "
        "status far_points stages runner_up criterion_margin cost_before cost_after "
        "inliers hypotheses data_noise_level misfit answer_motion",
        defaults=(0, None, 0.0, 0.0, 0.0, None, 0, 0.0, False, None))):
    __slots__ = ()

    def points(self, x: ArrayLike) -> numpy.ndarray:
        """The 3-D points (np, 3) in frame-0 coordinates, Z_p (x_p, y_p, 1), for the
        normalised tracks x (nf, np, 2) that were solved (subsfm.io.points_frame0)."""
        from .io.cameras import points_frame0
        return points_frame0(x, self.Z)


SmallBaselineResult.__doc__ = """The answer of small_baseline(); .points(x) gives its 3-D points.

R (nf, 3, 3)          rotations, R[0] = I
T (nf, 3)             camera centres in frame-0 coordinates, T[0] = 0; mean(Z) = 1 sets the scale
Z (np,)               depths in frame 0
normal                (3,) unit normal of the plane of motion (planar), else None
motion                "general", "planar", "linear" or "rotation" (translation not measurable:
                      T = 0 and Z = 1 are placeholders)
method                the method used ("general", "linear", "linear_motion", ...)
singular_values (3,)  s1 >= s2 >= s3 of H D W at the last iteration
iterations, converged outer iterations run, whether the tolerance was met
residual              RMS re-projection distance in normalised units over frames 1..nf-1:
                      the C report's field (subsfm_sb_report.residual); after refine=True
                      subsfm_reprojection_rms of the R, T, Z returned (the same definition,
                      computed by the library: subsfm.reprojection_rms)
noise_level           the noise level detection used (normalised units; 0 if none)
status                the C status: 0 ok, 1 ROTATION_ONLY, 2 NOT_CONVERGED
far_points            points whose inverse depth sits at the floor (no parallax within the
                      noise, e.g. at the focus of expansion): they share the largest Z and
                      are left out of the mean(Z) = 1 scale (subsfm_sb_solve)
stages                the default solve's SUBSFM_SB_STAGE_* bits (0 on the forced paths)
runner_up             the motion type with the second-best criterion (None if none)
criterion_margin      the runner-up's criterion minus the chosen's (noise-variance units)
cost_before, cost_after  sum of squared residuals (normalised, every frame) of the chosen
                      model's start and of the answer
inliers               (np,) bool: the tracks the answer rests on (outlier tracks found by
                      the robust stage and tracks not counted are False; all True otherwise);
                      with stages & SUBSFM_SB_STAGE_SUSPECTS (128) the answer rests on every
                      track and False marks the robust stage's suspects, which did not move
                      the answer beyond the inliers' noise
hypotheses            consensus subset solves made by the robust stage, else 0
data_noise_level      the noise level the answer is judged against: noise_sigma, 0 when
                      not given (then misfit is False)
misfit                True when residual > SUBSFM_SB_OK_RESIDUAL_FACTOR x data_noise_level:
                      the best answer found does not fit the data (status 2, NOT_CONVERGED)
answer_motion         the model R, T were fitted under: the default solve returns the
                      unconstrained optimum ("general"; "planar" for 3 frames) whatever
                      motion it detects, or "rotation"; other paths: equal to motion"""


def small_baseline(x: ArrayLike, motion: str = "auto", method: Optional[str] = None,
                   max_iterations: int = 100, tolerance: float = 1e-9,
                   correct_approximation: bool = True, initial_rotations: Optional[ArrayLike] = None,
                   noise_sigma: Optional[float] = None, seed: int = 0, whiten: bool = True,
                   refit_steps: int = 1, known_normal: Optional[ArrayLike] = None,
                   multiple_b_count: int = 3, multiple_b_alpha_deg: float = 37.0,
                   refine: bool = False, refine_options: Optional[dict] = None,
                   planar_restarts: int = 6, select: bool = True,
                   refine_iterations: int = 20, robust="auto", robust_hypotheses: int = 200,
                   visible: Optional[ArrayLike] = None) -> SmallBaselineResult:
    """Small-baseline SfM of x (nf, np, 2) normalised image coordinates, frame 0
    the reference (subsfm_sb_solve in include/subsfm.h documents every step).

    motion: "auto" (detect), "general", "planar" or "linear". method: None or
    "auto" (the best for the motion type), "general", "linear",
    "linear_motion" (the paper's baseline), "single_b", "multiple_b",
    "intersection", "hybrid". correct_approximation: rescale the displacements
    by (1 - T_z/Z) (off reproduces the paper as printed). initial_rotations:
    (nf, 3, 3) rotations replacing the first rotation step. noise_sigma: image
    noise std in normalised units (pixels / focal length); with it a window
    whose translation is below the noise comes back as motion "rotation".
    seed, known_normal, multiple_b_*: the planar methods. planar_restarts: solves
    from other cone phases when a planar solution re-projects worse than 4 x the
    noise level (0 to 32; 0 bounds the time).
    refine=True: then minimise the re-projection error from the answer
    (subsfm.refine; the planar model with its normal for planar motion; the
    same mean depth), refine_options a dict of refine() keyword arguments;
    residual is then the library's measure of the refined R, T, Z (the same
    definition as the report's). Not applied to motion "rotation" nor with
    robust= or visible= (their C solve ends with the refinement already).
    select (motion and method "auto"): the default solve, every motion type fitted and
    the model chosen by its re-projection fit (subsfm_sb_solve); False: the paper's
    detection. refine_iterations: the default solve's refinement steps (0: the bare
    algebraic answers).
    robust="auto" (default): the default solve, then a test of its per-track
    residuals; only when a track fails it, the robust stage: find gross outlier
    tracks (a consensus over subsets of 8 tracks, at most robust_hypotheses
    solves, seeded by seed), solve on the inliers and refine with the Huber loss
    (result.stages has SUBSFM_SB_STAGE_OUTLIERS, 64); result.inliers marks the
    tracks kept. That answer is returned only when the tracks it sets aside move
    the inliers' fit beyond their noise; else the all-track answer, with
    SUBSFM_SB_STAGE_SUSPECTS (128) and result.inliers marking the suspects.
    robust=True: the robust stage on every window; False: no test.
    visible (nf, np) bool or 0/1: the observed entries (frame 0 must see every
    track; a track counts when it is seen in another frame too): the solve on the
    complete tracks, then the masked refinement over every counted track
    (subsfm_sb_solve_visible). x is never read where visible is 0. With
    visible= or robust=True, initial_rotations is refused (the C solve does
    not use it yet).
    Returns a SmallBaselineResult. Raises ValueError for an unknown name, a
    wrong shape or type, (-1, -1) missing-data markers and pixel coordinates
    (|x| > 10); subsfm.Error for every error status of the library, with a
    hint where Python can tell the likely cause. Warns (subsfm.InputWarning)
    when x has more frames than points (likely transposed)."""
    xa = as_array(x, ("nf", "np", 2), "x")
    nf, np_ = xa.shape[0], xa.shape[1]
    vis = None
    if visible is not None:
        from .refine import _visibility
        vis = _visibility(visible, nf, np_)
        xa = numpy.where(vis[:, :, None] == 1, xa, 0.0)  # unobserved entries never reach C
    _checks.refuse_missing_markers(xa, "x", "small_baseline")
    _checks.refuse_pixels(xa, "x", "small_baseline")
    _checks.warn_if_transposed(xa, "x", "small_baseline")
    refine = as_bool(refine, "refine")
    if isinstance(robust, str) and robust != "auto":
        raise ValueError("robust must be True, False or \"auto\", got %r" % (robust,))
    robust = lib.SUBSFM_SB_ROBUST_AUTO if isinstance(robust, str) else as_bool(robust, "robust")
    if refine_options is not None and not isinstance(refine_options, dict):
        raise ValueError("small_baseline: refine_options must be a dict of refine() keyword "
                         "arguments, got %r" % (refine_options,))
    if motion not in MOTIONS:
        raise ValueError("motion must be one of %s, got %r" % (sorted(MOTIONS), motion))
    if method is None:
        method = "auto"
    if method not in METHODS:
        raise ValueError("method must be one of %s, got %r" % (sorted(METHODS), method))
    opts = ffi.new("subsfm_sb_options *")
    lib.subsfm_sb_options_init(opts)
    opts.motion = MOTIONS[motion]
    opts.method = METHODS[method]
    _set(opts, "max_iterations", max_iterations, int)
    _set(opts, "tolerance", tolerance, float)
    set_flag(opts, "correct_approximation", correct_approximation)
    set_flag(opts, "whiten", whiten)
    _set(opts, "refit_steps", refit_steps, int)
    _set(opts, "noise_sigma", 0.0 if noise_sigma is None else noise_sigma, float)
    _set(opts, "seed", seed, int)
    _set(opts, "planar_restarts", planar_restarts, int)
    set_flag(opts, "select", select)
    _set(opts, "refine_iterations", refine_iterations, int)
    opts.robust = robust
    _set(opts, "robust_hypotheses", robust_hypotheses, int)
    _set(opts, "multiple_b_count", multiple_b_count, int)
    _set(opts, "multiple_b_alpha_deg", multiple_b_alpha_deg, float)
    if known_normal is not None:
        n = as_array(known_normal, (3,), "known_normal")
        opts.use_known_normal = 1
        for i in range(3):
            opts.known_normal[i] = n[i]
    R_init = ffi.NULL
    if initial_rotations is not None and (robust == 1 or vis is not None):
        # subsfm_sb_solve_visible() does not use R_init yet: it would be ignored silently
        raise ValueError("small_baseline: initial_rotations is not used with visible= or "
                         "robust=True yet (subsfm_sb_solve_visible starts every solve from its "
                         "own rotation step); leave it out, or solve complete tracks")
    if initial_rotations is not None:
        Ri = as_array(initial_rotations, (("nf", nf), 3, 3), "initial_rotations")
        R_init = dptr(Ri)
    size = ffi.new("size_t *")
    hint = _checks.track_hint(xa, "x", minimum=" (the solvers need nf >= 2, np >= %d; forced "
                              "general or planar motion more frames)" % lib.SUBSFM_SB_MIN_POINTS)
    masked = robust == 1 or vis is not None
    tracks = masked or robust == lib.SUBSFM_SB_ROBUST_AUTO  # auto: for the inlier mask
    if tracks:
        check(lib.subsfm_sb_visible_workspace_size(size, nf, np_, opts), "small_baseline", hint)
    else:
        check(lib.subsfm_sb_workspace_size(size, nf, np_, opts), "small_baseline", hint)
    buf, ws = workspace(size[0])
    R = numpy.empty((max(nf, 1), 3, 3))
    T = numpy.empty((max(nf, 1), 3))
    Z = numpy.empty(max(np_, 1))
    inl = numpy.ones(max(np_, 1), dtype=numpy.uint8)
    rep = ffi.new("subsfm_sb_report *")
    lib.subsfm_sb_report_init(rep)
    if tracks:
        vptr = ffi.cast("unsigned char *", ffi.from_buffer(vis)) if vis is not None else ffi.NULL
        status = check(lib.subsfm_sb_solve_visible(
            dptr(R), dptr(T), dptr(Z), ffi.cast("unsigned char *", ffi.from_buffer(inl)), rep,
            dptr(xa), vptr, nf, np_, R_init, opts, ws, size[0]), "small_baseline",
            _checks.sb_visibility_hint(hint) if vis is not None else hint)
    else:
        status = check(lib.subsfm_sb_solve(dptr(R), dptr(T), dptr(Z), rep, dptr(xa), nf, np_,
                                           R_init, opts, ws, size[0]), "small_baseline", hint)
    del buf
    motion_used = MOTION_NAMES.get(rep.motion, "general")
    normal = None
    if motion_used == "planar":
        normal = numpy.array([rep.normal[i] for i in range(3)])
    residual = float(rep.residual)
    answer_motion = MOTION_NAMES.get(rep.answer_motion, motion_used)
    if refine and motion_used != "rotation" and not masked and not rep.stages & lib.SUBSFM_SB_STAGE_OUTLIERS:
        from .refine import _refine_small_baseline
        R, T, Z, plane, residual = _refine_small_baseline(
            xa, R, T, Z, normal if answer_motion == "planar" else None, refine_options)
        if answer_motion == "planar":
            normal = plane
    return SmallBaselineResult(
        R, T, Z, normal, motion_used, METHOD_NAMES.get(rep.method, "auto"),
        numpy.array([rep.singular_values[i] for i in range(3)]), int(rep.iterations),
        bool(rep.converged), residual, float(rep.noise_level), int(status), int(rep.far_points),
        int(rep.stages), MOTION_NAMES.get(rep.runner_up_motion), float(rep.criterion_margin),
        float(rep.cost_before), float(rep.cost_after), inl[:np_].astype(bool), int(rep.hypotheses),
        float(rep.data_noise_level), bool(rep.misfit), answer_motion)

