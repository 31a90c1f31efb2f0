"""The papers' "optimal" baselines: minimisation of the re-projection error with
scipy.optimize.least_squares, started from the ground truth (bench-only: needs scipy).

optimal_calibrated (paper 000, section 4):
    F(R, T, X) = sum_{i,p} || x_p^i - proj(R^i (X_p - T^i)) ||^2
  over R^1..R^(nf-1), T^1..T^(nf-1) and the points X_p (frame-0 coordinates), with frame 0
  fixed at R^0 = I, T^0 = 0 and the scale gauge fixed by holding the largest component of
  the largest initial T^i. Rotations are updated as exp([w]_x) R_start; the analytic
  Jacobian is assembled as a sparse matrix (its structure is what `sparsity_calibrated`
  returns, usable as jac_sparsity with finite differences). Returns R, T, Z = (X_p)_z in
  the subsfm convention (lambda x^i = R^i (x - T^i / Z), frame 0 the reference).

optimal_projective (paper 001): bundle adjustment over P_i (3x4) and homogeneous X_j in
  pixels, F = sum_{i,j} || u_ij - proj(P_i X_j) ||^2, on Hartley-normalised coordinates
  (residuals scaled back to pixels), the free scale of each P_i and X_j held by zero-cost
  constraint residuals ||P_i|| = 1, ||X_j|| = 1; the 15-parameter projective gauge is left
  to the trust region. Reports sigma-hat = sqrt(F / d), d = 2mn - 3n - 11m + 15 (001 (41)).

`python bench/optimal.py` runs the self-check: noise-free scenes recovered from a
perturbed start, agreement of the analytic and finite-difference Jacobians, the noisy
cost below the ground truth's, and the real-data windows.
"""
import time

import numpy as np
import scipy.optimize
import scipy.sparse

import common


# Up to this many parameters the trust-region steps are solved exactly on the dense
# Jacobian (fast for the papers' 20 x 8 scenes); above it, by LSMR on the sparse one
# (a 241-point window: 0.25 s instead of 1.1 s, the same cost to 1e-9).
DENSE_MAX = 300


class Result:
    """Fields depend on the solver: R, T, Z, X (calibrated) or P, X, sigma_hat
    (projective); always cost (F/2 as scipy reports it), rms (sqrt(mean ||r||^2) over the
    observations, in the input's units), nfev, seconds, status, message."""

    def __init__(self, **kw):
        self.__dict__.update(kw)

    def __repr__(self):
        return "Result(%s)" % ", ".join("%s=%s" % (k, np.shape(v) if np.ndim(v) else v)
                                        for k, v in self.__dict__.items())


def _residual_by_point(Y):
    """d (x - proj(Y)) / d Y for the points Y (k,3): (k,2,3), proj(Y) = Y[:2] / Y[2]."""
    z = Y[:, 2]
    D = np.zeros((len(z), 2, 3))
    D[:, 0, 0] = -1.0 / z
    D[:, 1, 1] = -1.0 / z
    D[:, 0, 2] = Y[:, 0] / z ** 2
    D[:, 1, 2] = Y[:, 1] / z ** 2
    return D


# ---- calibrated ------------------------------------------------------------------------

def _left_jacobian(w):
    """J_l(w): exp([w + d]_x) = exp([J_l(w) d]_x) exp([w]_x) to first order in d."""
    th = np.linalg.norm(w)
    W = common.skew(w)
    if th < 1e-6:
        return np.eye(3) + 0.5 * W + W @ W / 6.0
    return (np.eye(3) + (1.0 - np.cos(th)) / th ** 2 * W
            + (th - np.sin(th)) / th ** 3 * W @ W)


class _CalibratedProblem:
    def __init__(self, x, R0, T0, X0):
        self.x = np.asarray(x, dtype=float)
        self.nf, self.np, _ = self.x.shape
        self.R0 = np.asarray(R0, dtype=float).copy()
        self.T0 = np.asarray(T0, dtype=float).copy()
        k = int(np.argmax(np.linalg.norm(self.T0[1:], axis=1))) + 1
        c = int(np.argmax(np.abs(self.T0[k])))
        self.fixed = 3 * (k - 1) + c  # index in the stacked T^1..T^(nf-1) held constant
        self.fixed_value = self.T0[k, c]
        nt = 3 * (self.nf - 1)
        self.t_free = np.array([j for j in range(nt) if j != self.fixed], dtype=int)
        self.n_rot = nt
        self.n_t = nt - 1
        self.n_par = self.n_rot + self.n_t + 3 * self.np
        tfull = self.T0[1:].ravel()
        self.p0 = np.concatenate([np.zeros(nt), tfull[self.t_free], np.ravel(X0)])

    def unpack(self, p):
        w = p[:self.n_rot].reshape(-1, 3)
        tfull = np.empty(self.n_rot)
        tfull[self.t_free] = p[self.n_rot:self.n_rot + self.n_t]
        tfull[self.fixed] = self.fixed_value
        R = np.empty((self.nf, 3, 3))
        R[0] = np.eye(3)
        for i in range(1, self.nf):
            R[i] = common.exp_so3(w[i - 1]) @ self.R0[i]
        T = np.zeros((self.nf, 3))
        T[1:] = tfull.reshape(-1, 3)
        X = p[self.n_rot + self.n_t:].reshape(self.np, 3)
        return w, R, T, X

    def camera_points(self, R, T, X):
        return np.einsum("fij,fpj->fpi", R, X[None] - T[:, None, :])  # (nf, np, 3)

    def residuals(self, p):
        _, R, T, X = self.unpack(p)
        Y = self.camera_points(R, T, X)
        return (self.x - Y[..., :2] / Y[..., 2:3]).ravel()

    def _blocks(self):
        """Row and column index arrays of the nonzero 2x3 blocks: (frame, point) ->
        rotation, translation and point columns."""
        f, q = np.meshgrid(np.arange(self.nf), np.arange(self.np), indexing="ij")
        return f.ravel(), q.ravel()

    def jacobian(self, p):
        w, R, T, X = self.unpack(p)
        Y = self.camera_points(R, T, X).reshape(-1, 3)
        f, q = self._blocks()
        z = Y[:, 2]
        D = _residual_by_point(Y)
        Rf = R[f]
        JX = D @ Rf            # dY/dX = R
        JT = -JX               # dY/dT = -R
        Jl = np.stack([np.eye(3)] + [_left_jacobian(v) for v in w])
        Yx = np.zeros((len(z), 3, 3))
        Yx[:, 0, 1], Yx[:, 0, 2] = -Y[:, 2], Y[:, 1]
        Yx[:, 1, 0], Yx[:, 1, 2] = Y[:, 2], -Y[:, 0]
        Yx[:, 2, 0], Yx[:, 2, 1] = -Y[:, 1], Y[:, 0]
        Jw = D @ (-Yx @ Jl[f])  # dY/dw = -[Y]_x J_l(w)
        return self._assemble(f, q, Jw, JT, JX)

    def _assemble(self, f, q, Jw, JT, JX):
        rows, cols, vals = [], [], []
        base = 2 * np.arange(len(f))
        tcol = np.full(self.n_rot, -1)
        tcol[self.t_free] = self.n_rot + np.arange(self.n_t)
        moving = f > 0
        for r in range(2):
            for k in range(3):
                # rotation and translation of frame f (none for frame 0)
                rows.append(base[moving] + r)
                cols.append(3 * (f[moving] - 1) + k)
                vals.append(Jw[moving, r, k])
                tc = tcol[3 * (f[moving] - 1) + k]
                keep = tc >= 0
                rows.append(base[moving][keep] + r)
                cols.append(tc[keep])
                vals.append(JT[moving, r, k][keep])
                rows.append(base + r)
                cols.append(self.n_rot + self.n_t + 3 * q + k)
                vals.append(JX[:, r, k])
        return scipy.sparse.csr_matrix(
            (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
            shape=(2 * len(f), self.n_par))

    def sparsity(self):
        f, q = self._blocks()
        ones = np.ones((len(f), 2, 3))
        return self._assemble(f, q, ones, ones, ones)


def sparsity_calibrated(x, R, T, Z):
    """The sparsity structure (scipy.sparse, residuals x parameters) of the calibrated
    problem, as least_squares' jac_sparsity."""
    x = np.asarray(x, dtype=float)
    X0 = np.hstack([x[0], np.ones((x.shape[1], 1))]) * np.asarray(Z, dtype=float)[:, None]
    return _CalibratedProblem(x, R, T, X0).sparsity()


def optimal_calibrated(x, R, T, Z, X=None, jac="analytic", max_nfev=200, tol=1e-12):
    """Minimise F(R, T, X) from the start (R, T, Z) (normally the ground truth).

    x    (nf,np,2) normalised image coordinates, frame 0 the reference
    R    (nf,3,3) start rotations, R[0] = I;  T (nf,3) start centres, T[0] = 0
    Z    (np,) start depths in frame 0; the start points are X = Z (x^0, 1) unless X
         (np,3) is given (e.g. the ground-truth points)
    jac  "analytic" (sparse analytic Jacobian) or "2-point" (finite differences with
         jac_sparsity), for checking one against the other
    Returns Result with R (nf,3,3), T (nf,3), Z (np,), X (np,3) in the subsfm
    convention, cost, rms (normalised units), nfev, seconds, status, message."""
    x = np.asarray(x, dtype=float)
    nf, n, _ = x.shape
    if nf < 2 or n < 1:
        raise ValueError("need at least 2 frames and 1 point, got x of shape %s" % (x.shape,))
    if X is None:
        X = np.hstack([x[0], np.ones((n, 1))]) * np.asarray(Z, dtype=float)[:, None]
    prob = _CalibratedProblem(x, R, T, np.asarray(X, dtype=float))
    if abs(prob.fixed_value) == 0:
        raise ValueError("the start translations are all zero: no scale to hold")
    kw = dict(method="trf", x_scale="jac", ftol=tol, xtol=tol, gtol=tol, max_nfev=max_nfev)
    if jac == "analytic":
        kw["jac"] = prob.jacobian
        kw["tr_solver"] = "exact" if prob.n_par <= DENSE_MAX else "lsmr"
        if kw["tr_solver"] == "exact":
            kw["jac"] = lambda p: prob.jacobian(p).toarray()
    else:
        kw["jac"] = jac
        kw["jac_sparsity"] = prob.sparsity()
    t0 = time.perf_counter()
    sol = scipy.optimize.least_squares(prob.residuals, prob.p0, **kw)
    seconds = time.perf_counter() - t0
    _, Rh, Th, Xh = prob.unpack(sol.x)
    r = sol.fun.reshape(-1, 2)
    return Result(R=Rh, T=Th, Z=Xh[:, 2].copy(), X=Xh, cost=float(sol.cost),
                  rms=float(np.sqrt(np.mean(np.sum(r * r, axis=1)))), nfev=int(sol.nfev),
                  seconds=seconds, status=int(sol.status), message=sol.message)


# ---- projective ------------------------------------------------------------------------

def _hartley(u):
    """Per image: N (3,3) with N (u, 1) centred and of mean distance sqrt(2), and its scale."""
    c = u.mean(axis=0)
    s = np.sqrt(2.0) / np.mean(np.linalg.norm(u - c, axis=1))
    return np.array([[s, 0, -s * c[0]], [0, s, -s * c[1]], [0, 0, 1.0]]), s


def optimal_projective(u, P, X, max_nfev=200, tol=1e-12):
    """Projective bundle adjustment from the start (P, X) (normally the ground truth).

    u  (m,n,2) pixel coordinates, every point seen in every image
    P  (m,3,4) start cameras;  X (n,4) start homogeneous points (or (n,3) affine)
    Returns Result with P (m,3,4) and X (n,4) (each of unit Frobenius / Euclidean norm in
    the normalised coordinates, mapped back to pixels), rms (px, sqrt(mean ||r||^2)),
    sigma_hat (px, per coordinate with d = 2mn - 3n - 11m + 15 degrees of freedom),
    cost, nfev, seconds, status, message."""
    u = np.asarray(u, dtype=float)
    m, n, _ = u.shape
    if not np.all(np.isfinite(u)):
        raise ValueError("u must be complete (every point in every image) and finite")
    X = np.asarray(X, dtype=float)
    if X.shape == (n, 3):
        X = np.hstack([X, np.ones((n, 1))])
    N, s = zip(*(_hartley(u[i]) for i in range(m)))
    N = np.stack(N)
    s = np.array(s)
    # a 4x4 similarity that centres and scales the affine points
    Xa = X[:, :3] / X[:, 3:4]
    ctr = Xa.mean(axis=0)
    sc = np.sqrt(3.0) / np.mean(np.linalg.norm(Xa - ctr, axis=1))
    S = np.diag([sc, sc, sc, 1.0])
    S[:3, 3] = -sc * ctr
    Sinv = np.linalg.inv(S)
    Pn = np.einsum("mij,mjk,kl->mil", N, np.asarray(P, dtype=float), Sinv)
    Pn /= np.linalg.norm(Pn, axis=(1, 2))[:, None, None]
    Xn = X @ S.T
    Xn /= np.linalg.norm(Xn, axis=1)[:, None]
    un = np.einsum("mij,mpj->mpi", N, np.concatenate([u, np.ones((m, n, 1))], axis=2))[..., :2]
    wpx = 1.0 / s  # normalised residual -> pixels

    def unpack(p):
        return p[:12 * m].reshape(m, 3, 4), p[12 * m:].reshape(n, 4)

    def residuals(p):
        Pc, Xc = unpack(p)
        h = np.einsum("mij,pj->mpi", Pc, Xc)
        r = (un - h[..., :2] / h[..., 2:3]) * wpx[:, None, None]
        gauge = np.concatenate([np.sum(Pc ** 2, axis=(1, 2)) - 1.0, np.sum(Xc ** 2, axis=1) - 1.0])
        return np.concatenate([r.ravel(), gauge])

    def jacobian(p):
        Pc, Xc = unpack(p)
        h = np.einsum("mij,pj->mpi", Pc, Xc).reshape(-1, 3)
        f, q = (a.ravel() for a in np.meshgrid(np.arange(m), np.arange(n), indexing="ij"))
        z = h[:, 2]
        D = _residual_by_point(h) * wpx[f][:, None, None]
        JP = D[:, :, :, None] * Xc[q][:, None, None, :]        # (k,2,3,4): dh_a/dP_ab = X_b
        JX = D @ Pc[f]                                         # (k,2,4)
        base = 2 * np.arange(len(z))
        rows = [np.repeat(base + r, 12) for r in range(2)]
        cols = [(12 * f)[:, None] + np.arange(12)[None, :] for _ in range(2)]
        vals = [JP[:, r].reshape(-1, 12) for r in range(2)]
        rows += [np.repeat(base + r, 4) for r in range(2)]
        cols += [(12 * m + 4 * q)[:, None] + np.arange(4)[None, :] for _ in range(2)]
        vals += [JX[:, r] for r in range(2)]
        g0 = 2 * len(z)
        rows += [np.repeat(g0 + np.arange(m), 12), np.repeat(g0 + m + np.arange(n), 4)]
        cols += [np.arange(12 * m), 12 * m + np.arange(4 * n)]
        vals += [2.0 * Pc.reshape(-1), 2.0 * Xc.reshape(-1)]
        return scipy.sparse.csr_matrix(
            (np.concatenate([np.ravel(v) for v in vals]),
             (np.concatenate([np.ravel(r) for r in rows]), np.concatenate([np.ravel(c) for c in cols]))),
            shape=(g0 + m + n, 12 * m + 4 * n))

    p0 = np.concatenate([Pn.ravel(), Xn.ravel()])
    n_par = len(p0)
    kw = dict(method="trf", x_scale="jac", ftol=tol, xtol=tol, gtol=tol, max_nfev=max_nfev)
    if n_par <= DENSE_MAX:
        kw["jac"] = lambda p: jacobian(p).toarray()
        kw["tr_solver"] = "exact"
    else:
        kw["jac"] = jacobian
        kw["tr_solver"] = "lsmr"
    t0 = time.perf_counter()
    sol = scipy.optimize.least_squares(residuals, p0, **kw)
    seconds = time.perf_counter() - t0
    Pc, Xc = unpack(sol.x)
    Ppx = np.einsum("mij,mjk,kl->mil", np.linalg.inv(N), Pc, S)
    Xpx = Xc @ Sinv.T
    r = sol.fun[:2 * m * n].reshape(-1, 2)
    F = float(np.sum(r * r))
    d = 2 * m * n - 3 * n - 11 * m + 15
    return Result(P=Ppx, X=Xpx, cost=float(sol.cost), rms=float(np.sqrt(F / (m * n))),
                  sigma_hat=float(np.sqrt(F / d)) if d > 0 else float("nan"),
                  nfev=int(sol.nfev), seconds=seconds, status=int(sol.status),
                  message=sol.message)


# ---- self-check ------------------------------------------------------------------------

def _perturb_calibrated(rng, R, T, Z, deg=0.5, rel=0.05):
    R2 = R.copy()
    for i in range(1, len(R)):
        R2[i] = common.random_rotation(rng, deg) @ R[i]
    T2 = T * (1.0 + rel * rng.normal(size=T.shape))
    T2[0] = 0.0
    return R2, T2, Z * (1.0 + rel * rng.normal(size=Z.shape))


def _projective_scene(rng, m=10, n=30, noise_px=0.0):
    """Paper 001 section 5.1-like: points in a 400-unit box, cameras about 2000 away,
    focal about 1000 px."""
    X = rng.uniform(-200, 200, size=(n, 3))
    P = []
    for _ in range(m):
        R = common.random_rotation(rng)
        K = np.array([[1000 + 100 * rng.normal(), 0.2 * rng.normal(), 10 * rng.normal()],
                      [0, 1000 + 100 * rng.normal(), 10 * rng.normal()], [0, 0, 1]])
        P.append(K @ np.hstack([R, np.array([[0], [0], [2000.0]])]))
    P = np.stack(P)
    Xh = np.hstack([X, np.ones((n, 1))])
    h = np.einsum("mij,pj->mpi", P, Xh)
    u = h[..., :2] / h[..., 2:3]
    return u + rng.normal(scale=noise_px, size=u.shape), P, Xh


def _jacobian_check(rng, sc):
    """max |J_analytic - J_central| / max |J| at a point away from the start."""
    prob = _CalibratedProblem(sc["x"], sc["R"], sc["T"], sc["X"])
    scale = np.concatenate([np.full(prob.n_rot, 0.05), np.full(prob.n_t, 0.05 * np.abs(
        prob.fixed_value)), np.full(3 * prob.np, 1.0)])
    p = prob.p0 + scale * rng.normal(size=prob.p0.shape)
    J = prob.jacobian(p).toarray()
    Jn = np.empty_like(J)
    for k in range(len(p)):
        h = 1e-6 * max(1.0, abs(p[k]))
        e = np.zeros_like(p)
        e[k] = h
        Jn[:, k] = (prob.residuals(p + e) - prob.residuals(p - e)) / (2 * h)
    return float(np.abs(J - Jn).max() / np.abs(J).max())


def self_check():
    """Prints a Markdown table; returns False if a noise-free check fails."""
    rng = np.random.default_rng(2026)
    ok = True
    rows = []
    # calibrated, noise-free, from a perturbed start: the GT is recovered
    for nf, n in ((8, 20), (10, 100)):
        sc = common.synthetic_scene(rng, nf=nf, np_=n, tau=(0.1, 0.3))
        R0, T0, Z0 = _perturb_calibrated(rng, sc["R"], sc["T"], sc["Z"])
        res = optimal_calibrated(sc["x"], R0, T0, Z0)
        e = common.motion_errors(sc["R"], sc["T"], sc["Z"], res.R, res.T, res.Z)
        good = max(e["rotation"], e["translation"], e["depth"]) < 1e-6
        ok &= good
        rows.append(["calibrated %dx%d, 0 px, perturbed start" % (n, nf), e["rotation"],
                     e["translation"], e["depth"], res.rms * sc["focal"], res.nfev,
                     res.seconds * 1e3, "ok" if good else "FAIL"])
    # calibrated, 1 px: cost below the ground truth's; the analytic Jacobian equals
    # central differences (a finite-difference least_squares with jac_sparsity stalls at
    # max_nfev with this tolerance, hence this direct check)
    sc = common.synthetic_scene(rng, nf=8, np_=20, tau=(0.1, 0.2), noise_px=1.0)
    res = optimal_calibrated(sc["x"], sc["R"], sc["T"], sc["Z"], X=sc["X"])
    e = common.motion_errors(sc["R"], sc["T"], sc["Z"], res.R, res.T, res.Z)
    gt_rms = np.sqrt(np.mean(np.sum((sc["x"] - sc["x_true"]) ** 2, axis=2)))
    jac_err = _jacobian_check(rng, sc)
    good = res.rms < gt_rms and jac_err < 1e-6
    ok &= good
    rows.append(["calibrated 20x8, 1 px, GT start (Jacobian vs central differences: %.1e)"
                 % jac_err, e["rotation"], e["translation"], e["depth"],
                 res.rms * sc["focal"], res.nfev, res.seconds * 1e3,
                 "ok" if good else "FAIL"])
    # projective, noise-free from a perturbed start, and at 1 px from the GT
    for noise in (0.0, 1.0):
        u, P, X = _projective_scene(rng, noise_px=noise)
        P0, X0 = P, X
        if noise == 0:
            P0 = P * (1 + 1e-3 * rng.normal(size=P.shape))
            X0 = X * (1 + 1e-3 * rng.normal(size=X.shape))
        res = optimal_projective(u, P0, X0)
        good = res.rms < 1e-6 if noise == 0 else 0.8 < res.sigma_hat < 1.2
        ok &= good
        rows.append(["projective 30x10, %g px, %s start: sigma-hat %.3g px"
                     % (noise, "perturbed" if noise == 0 else "GT", res.sigma_hat),
                     "", "", "", res.rms, res.nfev, res.seconds * 1e3, "ok" if good else "FAIL"])
    print(common.markdown_table(["case", "rotation deg", "translation deg", "depth deg",
                                 "rms px", "evals", "ms", "check"], rows))
    return bool(ok)


def real_windows():
    """The calibrated optimum from the GT on a few real windows, and the projective one
    on a dinosaur window: a Markdown table."""
    import datasets
    if datasets.data_dir() is None:
        print("\n(no ../shared/data: real windows skipped)")
        return
    rows = []
    for name, start, nf in (("corridor", 0, 5), ("model_house", 0, 3),
                            ("wadham_college", 0, 5), ("merton_college_1", 0, 3)):
        w = datasets.window(name, start, nf)
        res = optimal_calibrated(w.x, w.R, w.T, w.Z, X=w.Z[:, None] * np.hstack(
            [w.model_points()[0], np.ones((w.n_points, 1))]))
        e = common.motion_errors(w.R, w.T, w.Z, res.R, res.T, res.Z)
        rows.append(["%s %d-%d (%d pts, tau %.2f)" % (name, start, start + nf - 1, w.n_points, w.tau),
                     e["rotation"], e["translation"], e["depth"],
                     res.rms * np.mean(w.K[:, 0, 0]), res.seconds * 1e3])
    print("\nCalibrated optimum started from the GT on real windows (errors against the GT; "
          "rms in px at the mean focal length):\n")
    print(common.markdown_table(["window", "rotation deg", "translation deg", "depth deg",
                                 "rms px", "ms"], rows))
    rows = []
    for name, start, nf in (("dinosaur", 21, 3), ("dinosaur", 20, 5), ("model_house", 0, 5)):
        w = datasets.window(name, start, nf)
        h = np.einsum("mij,pj->mpi", w.P, w.X)
        gt = np.sqrt(np.mean(np.sum((w.u - h[..., :2] / h[..., 2:3]) ** 2, axis=2)))
        res = optimal_projective(w.u, w.P, w.X)
        rows.append(["%s %d-%d (%d pts)" % (name, start, start + nf - 1, w.n_points),
                     gt, res.rms, res.sigma_hat, res.seconds * 1e3])
    print("\nProjective bundle adjustment started from the GT on real windows:\n")
    print(common.markdown_table(["window", "GT rms px", "BA rms px", "sigma-hat px", "ms"], rows))


if __name__ == "__main__":
    import sys
    print("Self-check of the optimal baselines (scipy least_squares, trf, analytic sparse "
          "Jacobian; synthetic scenes of common.synthetic_scene):\n")
    good = self_check()
    real_windows()
    sys.exit(0 if good else 1)
