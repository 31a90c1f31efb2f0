"""Projective iterative factorization (paper 001): batch solve, recursive
stream, and the evaluation helpers of its section 5 (scene generator,
Euclidean fit, five-point invariant). No algorithm lives here."""
from __future__ import annotations

import copy as _copy
from typing import Optional

import numpy as np
from numpy.typing import ArrayLike

from . import _checks, _lib
from ._lib import as_array, as_bool, check, dptr, ffi, lib, set_flag, set_option

_DEPTHS = {"balanced": lib.SUBSFM_PROJ_DEPTHS_BALANCED,
           "relative": lib.SUBSFM_PROJ_DEPTHS_RELATIVE,
           "kinetic": lib.SUBSFM_PROJ_DEPTHS_KINETIC}


class ProjectiveResult:
    """Result of projective() or of a ProjectiveStream: `.P` (m,3,4), `.X`
    (4,n), `.depths` (m,n), `.proximity` (sigma_5 of T), `.proximity_ratio`
    (sigma_5 / sigma_4), `.history` (proximity per iteration), `.sigma_hat`
    (pixels, eq. 41), `.iterations`, `.converged`, `.status`."""

    def __init__(self, P, X, depths, info, history, status):
        self.P = P
        self.X = X
        self.depths = depths
        self.proximity = float(info.proximity)
        self.proximity_ratio = float(info.proximity_ratio)
        self.sigma4 = float(info.sigma4)
        self.sigma_hat = float(info.sigma_hat)
        self.depth_change = float(info.depth_change)
        self.iterations = int(info.iterations)
        self.converged = bool(info.converged)
        self.history = history
        self.status = int(status)
        self.inliers = None   # robust mode: (n,) bool inlier mask
        self.inlier_count = int(info.inliers)

    def points(self) -> np.ndarray:
        """The points (n, 3) of X (4, n), divided by their last coordinate (a
        projective reconstruction: defined up to a 4 x 4 homography)."""
        return (self.X[:3] / self.X[3]).T

    def __repr__(self):
        return ("ProjectiveResult(m=%d, n=%d, iterations=%d, converged=%s, sigma_hat=%.4g, proximity=%.3g)"
                % (self.P.shape[0], self.X.shape[1], self.iterations, self.converged, self.sigma_hat,
                   self.proximity))


def _new_info():
    info = ffi.new("subsfm_proj_info *")
    info.struct_size = ffi.sizeof("subsfm_proj_info")
    return info


def _depths_code(kinetic, depths):
    if kinetic:
        return lib.SUBSFM_PROJ_DEPTHS_KINETIC
    if depths not in _DEPTHS:
        raise ValueError("depths must be one of %s, got %r" % (sorted(_DEPTHS), depths))
    return _DEPTHS[depths]


def projective(u: ArrayLike, max_iterations: int = 200, tolerance: float = 1e-10,
               dual: bool = False, kinetic: bool = False, depths: str = "balanced",
               refine: bool = False, refine_options: Optional[dict] = None,
               acceleration: Optional[int] = None, visible: Optional[ArrayLike] = None,
               robust: bool = False, robust_seed: int = 0, robust_threshold: float = 3.0,
               robust_subsets: int = 100) -> ProjectiveResult:
    """Projective structure and motion from pixel tracks u of shape (m, n, 2)
    (m >= 2 images, n >= 6 points, 2mn - 3n - 11m + 15 > 0). `depths`:
    "balanced" (default: each point's depths balanced to unit rms, a fixed
    gauge), "relative" (as printed) or "kinetic" (36); kinetic=True is the
    same as depths="kinetic". dual=True uses the n x n dual form (n <= 1000).
    Returns a ProjectiveResult; raises subsfm.Error on a C error status and
    ValueError on a bad shape. A result with .converged False reached
    max_iterations. refine=True: then minimise the re-projection error in
    pixels from the answer (subsfm.refine_projective, refine_options a dict of
    its keyword arguments): P, X, depths (= (P_i X_j)_3) and sigma_hat are
    the refined ones. `acceleration`: Anderson acceleration depth of the
    depth iteration, 0 for the plain iteration (None: the C default, 5);
    the same fixed point in far fewer iterations.
    Raises ValueError for (-1, -1) missing-data markers; an error status on
    a u with more images than points mentions a likely transposition.
    `visible` (m, n) bool or 0/1: incomplete tracks (subsfm_proj_solve_visible):
    u[i, j] is read only where visible; tracks seen in fewer than 2 images
    are left out (X column and depths 0); every image must see >= 6 counted
    tracks; proximity is then the masked objective per image. The library
    decides the mask rules (its statuses raise subsfm.Error naming the
    rule); it takes no kinetic depths, dual form or robust mode with a mask.
    refine=True with a mask refines the tracks the solve reconstructed over
    their observed entries (the left-out ones keep X column and depths 0) and
    sigma_hat is (41) over them (subsfm.projective_sigma_hat(..., visible=)).
    robust=True: outlier tracks found by consensus over `robust_subsets`
    random track subsets (seeded by robust_seed: deterministic) and left out
    (C: subsfm_proj_options.robust); `.inliers` is then the (n,) bool mask,
    `.inlier_count` its count, sigma_hat over the inliers."""
    if visible is not None:
        return _projective_visible(u, visible, max_iterations, tolerance, depths, refine,
                                   refine_options, dual, kinetic, acceleration, robust)
    u = as_array(u, ("m", "n", 2), "u")
    m, n = u.shape[0], u.shape[1]
    _checks.refuse_missing_markers(u, "u", "projective")
    refine = as_bool(refine, "refine")
    opts = _batch_options(refine_options, max_iterations, tolerance, kinetic, depths, dual,
                          acceleration)
    mask = None
    if as_bool(robust, "robust"):
        opts.robust = 1
        set_option(opts, "robust_seed", robust_seed, int)
        set_option(opts, "robust_threshold", robust_threshold, float)
        set_option(opts, "robust_subsets", robust_subsets, int)
        mask = np.zeros(n, dtype=np.uint8)
        opts.inlier_mask = ffi.from_buffer("unsigned char[]", mask)
    size = ffi.new("size_t *")
    hint = _checks.track_hint(u, "u", ("m", "n"), " (the solver needs m >= 2 images, n >= 6 "
                              "points and 2mn - 3n - 11m + 15 > 0)")
    check(lib.subsfm_proj_workspace_size(size, m, n, opts), "projective", hint)
    buf, work = _lib.workspace(size[0])
    P = np.empty((m, 3, 4))
    X = np.empty((4, n))
    lam = np.empty((m, n))
    hist = np.empty(max(opts.max_iterations, 1))
    info = _new_info()
    st = check(lib.subsfm_proj_solve(dptr(P), dptr(X), dptr(lam), dptr(hist), info, dptr(u), m, n,
                                     opts, work, size[0]), "projective", hint)
    result = ProjectiveResult(P, X, lam, info, hist[:info.iterations].copy(), st)
    if mask is not None:
        result.inliers = mask.astype(bool)
    if refine:
        from .refine import _refine_projective_result
        _refine_projective_result(result, u, refine_options)
    return result


def _batch_options(refine_options, max_iterations, tolerance, kinetic, depths, dual, acceleration):
    """subsfm_proj_options from the keywords both batch entry points share."""
    if refine_options is not None and not isinstance(refine_options, dict):
        raise ValueError("projective: refine_options must be a dict of refine_projective() "
                         "keyword arguments, got %r" % (refine_options,))
    opts = ffi.new("subsfm_proj_options *")
    lib.subsfm_proj_options_init(opts)
    set_option(opts, "max_iterations", max_iterations, int)
    set_option(opts, "tolerance", tolerance, float)
    opts.depths = _depths_code(as_bool(kinetic, "kinetic"), depths)
    set_flag(opts, "dual", dual)
    if acceleration is not None:
        set_option(opts, "acceleration", acceleration, int)
    return opts


def _projective_visible(u, visible, max_iterations, tolerance, depths, refine, refine_options,
                        dual, kinetic, acceleration, robust):
    from .refine import _visibility
    u = as_array(u, ("m", "n", 2), "u")
    m, n = u.shape[0], u.shape[1]
    vis8 = _visibility(visible, m, n)   # the library checks the rules (hints: _checks)
    refine = as_bool(refine, "refine")
    opts = _batch_options(refine_options, max_iterations, tolerance, kinetic, depths, dual,
                          acceleration)
    if as_bool(robust, "robust"):
        # subsfm_proj_solve_visible() has no robust mode (it would ignore the flag)
        raise ValueError("projective: robust=True does not take a visibility mask yet; pass "
                         "complete tracks (visible=None) or robust=False")
    size = ffi.new("size_t *")
    hint = _checks.proj_visibility_hint(_checks.track_hint(u, "u", ("m", "n")), vis8)
    check(lib.subsfm_proj_visible_workspace_size(size, m, n, opts), "projective", hint)
    buf, work = _lib.workspace(size[0])
    P = np.empty((m, 3, 4))
    X = np.empty((4, n))
    lam = np.empty((m, n))
    hist = np.empty(max(opts.max_iterations, 1))
    info = _new_info()
    st = check(lib.subsfm_proj_solve_visible(dptr(P), dptr(X), dptr(lam), dptr(hist), info, dptr(u),
                                             ffi.from_buffer("unsigned char[]", vis8), m, n, opts, work,
                                             size[0]), "projective", hint)
    result = ProjectiveResult(P, X, lam, info, hist[:info.iterations].copy(), st)
    if refine:
        from .refine import _refine_projective_result
        _refine_projective_result(result, u, refine_options, vis8)
    return result


class ProjectiveStream:
    """Recursive projective reconstruction (paper 001, section 4): frames of
    shape (n, 2) are added one at a time with add_frame(); after each, the
    depths of the latest `window` frames are updated. The state lives in one
    aligned buffer owned by this object. Properties (available from 2 frames
    on): P, X, depths, proximity, proximity_ratio, sigma_hat, iterations (steps
    in the last add_frame), converged (always False: a stream never stops),
    history (proximity after each frame from the second on, length frames-1),
    sigma_hat_history (likewise), and frames."""

    def __init__(self, n_points: int, window: int = 10, capacity: int = 100,
                 iterations_per_frame: int = 1, depths: str = "balanced"):
        self.n_points = _lib.as_int(n_points, "n_points")
        self.capacity = _lib.as_int(capacity, "capacity")
        size = ffi.new("size_t *")
        check(lib.subsfm_proj_stream_state_size(size, self.n_points, self.capacity), "ProjectiveStream")
        self._buf, self._state = _lib.workspace(size[0])
        self._size = size[0]
        opts = ffi.new("subsfm_proj_stream_options *")
        lib.subsfm_proj_stream_options_init(opts)
        set_option(opts, "window", window, int)
        set_option(opts, "iterations_per_frame", iterations_per_frame, int)
        opts.depths = _depths_code(False, depths)
        check(lib.subsfm_proj_stream_init(self._state, self._size, self.n_points, self.capacity, opts),
              "ProjectiveStream")
        self._cached = None

    def __copy__(self):
        """An independent stream with the same frames: the state buffer is
        copied (the C state is position independent: a plain memcpy of it is a
        working stream, include/subsfm.h)."""
        new = object.__new__(type(self))
        new.__dict__.update(self.__dict__)
        new._buf, new._state = _lib.workspace(self._size)
        new._buf[:] = self._buf
        new._cached = None
        return new

    def __deepcopy__(self, memo):
        new = self.__copy__()
        memo[id(self)] = new
        for key, value in self.__dict__.items():
            if key not in ("_buf", "_state", "_cached"):
                setattr(new, key, _copy.deepcopy(value, memo))
        return new

    def add_frame(self, u: ArrayLike) -> "ProjectiveStream":
        """Adds one frame of pixel coordinates, shape (n_points, 2). On error
        (subsfm.Error or ValueError) the stream is unchanged."""
        u = as_array(u, (("n_points", self.n_points), 2), "u")
        check(lib.subsfm_proj_stream_add_frame(self._state, dptr(u), self.n_points), "add_frame")
        self._cached = None
        return self

    @property
    def frames(self):
        k = ffi.new("int *")
        check(lib.subsfm_proj_stream_frames(k, self._state), "frames")
        return int(k[0])

    def result(self):
        """The current ProjectiveResult (history: the proximity after each frame)."""
        if self._cached is None:
            k = self.frames
            P = np.empty((k, 3, 4))
            X = np.empty((4, self.n_points))
            lam = np.empty((k, self.n_points))
            info = _new_info()
            check(lib.subsfm_proj_stream_result(dptr(P), dptr(X), dptr(lam), info, self._state), "result")
            prox = np.empty(k - 1)
            shat = np.empty(k - 1)
            check(lib.subsfm_proj_stream_history(dptr(prox), dptr(shat), self._state), "history")
            self._cached = ProjectiveResult(P, X, lam, info, prox, 0)
            self._cached.sigma_hat_history = shat
        return self._cached

    P = property(lambda self: self.result().P)
    X = property(lambda self: self.result().X)
    depths = property(lambda self: self.result().depths)
    proximity = property(lambda self: self.result().proximity)
    proximity_ratio = property(lambda self: self.result().proximity_ratio)
    sigma_hat = property(lambda self: self.result().sigma_hat)
    iterations = property(lambda self: self.result().iterations)
    converged = property(lambda self: self.result().converged)
    history = property(lambda self: self.result().history)
    sigma_hat_history = property(lambda self: self.result().sigma_hat_history)


def scene_projective(n: int = 15, m: int = 10, slowly_varying: bool = False,
                     noise_px: float = 0.0, seed: int = 0, **params):
    """A scene of paper 001, section 5.1 (slowly_varying=False) or 5.2. Extra
    keyword arguments set the other fields of subsfm_proj_scene_options
    (box_side, distance, focal_mean, focal_std, skew_mean, skew_std,
    aspect_mean, aspect_std, pp_mean, pp_std, step_deg). Returns (u (m,n,2),
    P (m,3,4), X (4,n))."""
    opts = ffi.new("subsfm_proj_scene_options *")
    lib.subsfm_proj_scene_options_init(opts)
    set_option(opts, "n", n, int)
    set_option(opts, "m", m, int)
    set_flag(opts, "slowly_varying", slowly_varying)
    set_option(opts, "noise_px", noise_px, float)
    set_option(opts, "seed", seed, int)
    for key, value in params.items():
        if key in ("struct_size",) or not hasattr(opts, key):
            raise TypeError("scene_projective: unknown parameter %r" % key)
        set_option(opts, key, value, float)
    if opts.n < 1 or opts.m < 1:
        check(lib.SUBSFM_ERR_BAD_SIZE, "scene_projective")
    u = np.empty((opts.m, opts.n, 2))
    P = np.empty((opts.m, 3, 4))
    X = np.empty((4, opts.n))
    check(lib.subsfm_proj_scene_generate(dptr(u), dptr(P), dptr(X), opts), "scene_projective")
    return u, P, X


def euclidean_fit(X_hat: ArrayLike, X_true: ArrayLike):
    """Least-squares fit M X_hat = X_true diag(gamma) (paper 001, section 5.1).
    X_hat, X_true of shape (4, n), X_true with a non-zero last row. Returns
    (rms, M (4,4), X_fit (3,n))."""
    X_hat = as_array(X_hat, (4, "n"), "X_hat")
    n = X_hat.shape[1]
    X_true = as_array(X_true, (4, ("n", n)), "X_true")
    rms = ffi.new("double *")
    M = np.empty((4, 4))
    X_fit = np.empty((3, n))
    check(lib.subsfm_proj_euclidean_fit(rms, dptr(M), dptr(X_fit), dptr(X_hat), dptr(X_true), n),
          "euclidean_fit")
    return float(rms[0]), M, X_fit


def projective_invariant(X: ArrayLike) -> float:
    """x6 / z6 after mapping the first five points of X (4, n), n >= 6, to the
    canonical projective basis."""
    X = as_array(X, (4, "n"), "X")
    v = ffi.new("double *")
    check(lib.subsfm_proj_invariant(v, dptr(X), X.shape[1]), "projective_invariant")
    return float(v[0])
