"""subsfm.refine and subsfm.refine_projective through the public Python API."""
import numpy as np
import pytest

import subsfm


def _rot(w):
    th = np.linalg.norm(w)
    if th == 0:
        return np.eye(3)
    k = np.asarray(w) / th
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(th) * K + (1 - np.cos(th)) * K @ K


def _scene(seed, nf=8, np_=20, planar=False, noise_px=0.0, f=250.0):
    g = np.random.default_rng(seed)
    z = g.uniform(100, 400, np_)
    X = np.column_stack([g.uniform(-z, z), g.uniform(-z, z), z])
    R = np.stack([np.eye(3)] + [_rot(g.normal(size=3) * 0.08) for _ in range(nf - 1)])
    T = np.vstack([np.zeros(3), g.normal(size=(nf - 1, 3))])
    n = np.array([0.3, -0.2, 0.93])
    n /= np.linalg.norm(n)
    if planar:
        T -= np.outer(T @ n, n)
    T *= 0.2 * z.min() / np.linalg.norm(T, axis=1).max()
    Y = np.einsum("iab,ipb->ipa", R, X[None, :, :] - T[:, None, :])
    x = Y[..., :2] / Y[..., 2:] + g.normal(size=(nf, np_, 2)) * noise_px / f
    return x, R, T, X, n


def _perturb(R, T, X, seed):
    g = np.random.default_rng(seed)
    R1 = R.copy()
    for i in range(1, len(R)):
        R1[i] = _rot(g.normal(size=3) * 0.02) @ R[i]
    return R1, T * (1 + 0.05 * g.normal(size=T.shape)), X * (1 + 0.02 * g.normal(size=X.shape))


def test_noise_free_calibrated_reaches_machine_precision():
    x, R, T, X, _ = _scene(1)
    R1, T1, X1 = _perturb(R, T, X, 2)
    inputs = [a.copy() for a in (x, R1, T1, X1)]
    out = subsfm.refine(x, R1, T1, X=X1, history=True)
    assert out.converged
    assert np.sqrt(out.cost / x.size) < 1e-14
    assert out.initial_cost > 1e-6
    s = out.Z[0] / X[0, 2]
    np.testing.assert_allclose(out.X, s * X, rtol=1e-9)
    np.testing.assert_allclose(out.T, s * T, atol=1e-9 * X[0, 2])
    np.testing.assert_allclose(out.R, R, atol=1e-12)
    assert out.normal is None
    assert out.history.shape == (out.iterations + 1,)
    assert np.all(np.diff(out.history) <= 0)
    for a, b in zip(inputs, (x, R1, T1, X1)):
        assert np.array_equal(a, b)


def test_start_from_depths_and_planar():
    x, R, T, X, n = _scene(3, planar=True)
    R1, T1, X1 = _perturb(R, T, X, 4)
    out = subsfm.refine(x, R1, T1, Z=X1[:, 2], planar=True)
    assert np.sqrt(out.cost / x.size) < 1e-14
    assert abs(abs(out.normal @ n) - 1) < 1e-12
    assert np.abs(out.T @ out.normal).max() < 1e-10


def _angle(a, b):
    a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
    return 2 * np.arctan2(np.linalg.norm(a - b), np.linalg.norm(a + b))


def test_robust_loss_ignores_gross_errors():
    """Two tracks of twenty with 20-50 px errors in every frame: with the
    Cauchy loss the clean depths and the translations are about as good as
    without the corruption; without it they are not."""
    e_clean = e_plain = e_robust = 0.0
    for seed in range(4):
        x, R, T, X, _ = _scene(20 + seed, noise_px=1.0)
        g = np.random.default_rng(seed)
        xb = x.copy()
        ang = g.uniform(0, 2 * np.pi, (8, 2))
        xb[:, :2] += g.uniform(20, 50, (8, 2, 1)) / 250.0 * np.stack([np.cos(ang), np.sin(ang)], -1)
        err = lambda o: _angle(o.Z[2:], X[2:, 2]) + _angle(o.T[1:].ravel(), T[1:].ravel())
        e_clean += err(subsfm.refine(x, R, T, X=X))
        e_plain += err(subsfm.refine(xb, R, T, X=X))
        e_robust += err(subsfm.refine(xb, R, T, X=X, loss="cauchy", loss_scale_px=2.0, focal_px=250.0))
    assert e_robust < 1.5 * e_clean
    assert e_plain > 3 * e_clean


def test_calibrated_bad_input():
    x, R, T, X, _ = _scene(7)
    with pytest.raises(ValueError, match=r"R must have shape \(nf=8, 3, 3\)"):
        subsfm.refine(x, R[:3], T, X=X)
    with pytest.raises(ValueError, match="Z"):
        subsfm.refine(x, R, T)
    with pytest.raises(ValueError, match="loss"):
        subsfm.refine(x, R, T, X=X, loss="l1")
    xn = x.copy()
    xn[0, 0, 0] = np.nan
    with pytest.raises(subsfm.Error) as e:
        subsfm.refine(xn, R, T, X=X)
    assert e.value.status == subsfm.lib.SUBSFM_ERR_NONFINITE
    with pytest.raises(subsfm.Error) as e:
        subsfm.refine(x, R, np.zeros_like(T), X=X)
    assert e.value.status == subsfm.lib.SUBSFM_ERR_DEGENERATE
    with pytest.raises(subsfm.Error) as e:
        subsfm.refine(x, R, T, X=-X)
    assert e.value.status == subsfm.lib.SUBSFM_ERR_POINT_AT_INFINITY
    with pytest.raises(subsfm.Error) as e:
        subsfm.refine(x, R, T, X=X, loss_scale_px=-1)
    assert e.value.status == subsfm.lib.SUBSFM_ERR_BAD_OPTION
    with pytest.raises(subsfm.Error) as e:
        subsfm.refine(x[:, :2], R, T, X=X[:2])
    assert e.value.status == subsfm.lib.SUBSFM_ERR_BAD_SIZE
    R1, T1, X1 = _perturb(R, T, X, 8)
    out = subsfm.refine(x, R1, T1, X=X1, max_iterations=1)
    assert not out.converged and out.termination == "max_iterations"



def test_uncertainty_tolerance_statistical_stop():
    """1 px noise: the default stops by the estimate's uncertainty (fewer
    attempts, within 0.1 standard errors of the exact minimum: the cost's
    excess over it at most 0.1^2 of sigma^2 = F / dof); 0 runs to the exact
    minimum; a negative tolerance is BAD_OPTION."""
    x, R, T, X, _ = _scene(11, noise_px=1.0)
    R1, T1, X1 = _perturb(R, T, X, 12)
    fast = subsfm.refine(x, R1, T1, X=X1, focal_px=250.0)
    exact = subsfm.refine(x, R1, T1, X=X1, focal_px=250.0, uncertainty_tolerance=0.0)
    assert fast.termination == "uncertainty" and fast.converged
    assert exact.termination != "uncertainty"
    assert fast.iterations < exact.iterations
    dof = x.size - (6 * 7 - 1) - 3 * 20
    assert 0 <= fast.cost - exact.cost <= 0.1 ** 2 * exact.cost / dof
    with pytest.raises(subsfm.Error) as e:
        subsfm.refine(x, R1, T1, X=X1, uncertainty_tolerance=-1.0)
    assert e.value.status == subsfm.lib.SUBSFM_ERR_BAD_OPTION


def _mask(seed, nf, np_, fraction=0.3):
    """About `fraction` of the entries of frames 1.. missing, repaired so that
    every point is in some frame >= 1 and every such frame has >= 3 points."""
    g = np.random.default_rng(seed)
    v = g.uniform(size=(nf, np_)) >= fraction
    v[0] = True
    for p in np.flatnonzero(v[1:].sum(axis=0) == 0):
        v[1 + p % (nf - 1), p] = True
    for i in range(1, nf):
        for p in np.flatnonzero(~v[i])[:max(0, 3 - v[i].sum())]:
            v[i, p] = True
    return v


def test_visible_mask_noise_free_and_unobserved_never_read():
    x, R, T, X, _ = _scene(31)
    R1, T1, X1 = _perturb(R, T, X, 32)
    v = _mask(33, *x.shape[:2])
    assert 0.2 < 1 - v[1:].mean() < 0.4
    xm = x.copy()
    xm[~v] = np.nan
    inputs = [a.copy() for a in (xm, v)]
    out = subsfm.refine(xm, R1, T1, X=X1, visible=v)
    assert out.converged and out.observed == v.sum()
    assert np.sqrt(out.cost / (2 * out.observed)) < 1e-14
    assert out.initial_cost > 1e-6
    s = out.Z[0] / X[0, 2]
    np.testing.assert_allclose(out.X, s * X, rtol=1e-9)
    np.testing.assert_allclose(out.R, R, atol=1e-12)
    assert np.array_equal(inputs[1], v)
    assert np.array_equal(np.isnan(inputs[0]), np.isnan(xm))
    # garbage instead of NaN, and a 0/1 integer mask: the same bits
    xg = x.copy()
    xg[~v] = 1e300
    out2 = subsfm.refine(xg, R1, T1, X=X1, visible=v.astype(np.int64))
    assert np.array_equal(out.R, out2.R) and np.array_equal(out.X, out2.X)
    assert out.cost == out2.cost


def test_visible_all_ones_is_dense_bit_for_bit():
    x, R, T, X, _ = _scene(41, noise_px=1.0)
    R1, T1, X1 = _perturb(R, T, X, 42)
    a = subsfm.refine(x, R1, T1, X=X1, history=True)
    b = subsfm.refine(x, R1, T1, X=X1, history=True, visible=np.ones(x.shape[:2], bool))
    for f in ("R", "T", "Z", "X", "history"):
        assert np.array_equal(getattr(a, f), getattr(b, f))
    assert a.cost == b.cost and a.observed == b.observed == x.shape[0] * x.shape[1]


def test_visible_bad_masks():
    x, R, T, X, _ = _scene(51)
    nf, np_ = x.shape[:2]
    ones = np.ones((nf, np_), bool)
    with pytest.raises(ValueError, match=r"visible must have shape \(nf=8, np=20\)"):
        subsfm.refine(x, R, T, X=X, visible=ones[:, :5])
    with pytest.raises(ValueError, match="dtype"):
        subsfm.refine(x, R, T, X=X, visible=ones.astype(float))
    # the rules are checked by the library; its statuses get the rule as a hint
    L = subsfm.lib
    for bad in (ones * 2, ones.astype(np.int64) * 257, -ones.astype(np.int16)):
        with pytest.raises(subsfm.Error, match="every entry must be 0 or 1") as e:
            subsfm.refine(x, R, T, X=X, visible=bad)
        assert e.value.status == L.SUBSFM_ERR_BAD_OPTION
    v = ones.copy()
    v[0, 3] = False
    with pytest.raises(subsfm.Error, match=r"frame 0 must observe every point") as e:
        subsfm.refine(x, R, T, X=X, visible=v)
    assert e.value.status == L.SUBSFM_ERR_BAD_OPTION
    v = ones.copy()
    v[1:, 7] = False
    with pytest.raises(subsfm.Error, match=r"every point must be observed in a frame besides 0") as e:
        subsfm.refine(x, R, T, X=X, visible=v)
    assert e.value.status == L.SUBSFM_ERR_DEGENERATE
    v = ones.copy()
    v[5, 2:] = False
    with pytest.raises(subsfm.Error, match=r"every frame besides 0 must observe at least 3 points") as e:
        subsfm.refine(x, R, T, X=X, visible=v)
    assert e.value.status == L.SUBSFM_ERR_DEGENERATE
    # every per-frame and per-point rule met, yet fewer residuals than unknowns
    v = np.zeros((nf, np_), bool)
    v[0] = True
    for i in range(1, nf):
        v[i, [(3 * (i - 1) + k) % np_ for k in range(3)]] = True
    with pytest.raises(subsfm.Error) as e:
        subsfm.refine(x, R, T, X=X, visible=v)
    assert e.value.status == subsfm.lib.SUBSFM_ERR_BAD_SIZE
    # an observed NaN is still refused
    v = _mask(52, nf, np_)
    xm = x.copy()
    xm[~v] = np.nan
    i, p = np.argwhere(v[1:])[0]
    xm[i + 1, p, 1] = np.nan
    with pytest.raises(subsfm.Error) as e:
        subsfm.refine(xm, R, T, X=X, visible=v)
    assert e.value.status == subsfm.lib.SUBSFM_ERR_NONFINITE

def _projective_scene(seed, m=5, n=15, noise_px=0.0):
    g = np.random.default_rng(seed)
    X = np.vstack([g.uniform(-1, 1, (3, n)) + np.array([[0], [0], [6]]), np.ones((1, n))])
    K = np.array([[500, 0, 320], [0, 500, 240], [0, 0, 1.0]])
    P = []
    for i in range(m):
        Ri = _rot(g.normal(size=3) * 0.15)
        c = np.zeros(3) if i == 0 else g.uniform(-1.5, 1.5, 3)
        P.append(K @ Ri @ np.hstack([np.eye(3), -c[:, None]]))
    P = np.array(P)
    y = np.einsum("iab,bj->ija", P, X)
    u = y[..., :2] / y[..., 2:] + g.normal(size=(m, n, 2)) * noise_px
    return u, P, X


def test_projective_noise_free_and_contract():
    u, P, X = _projective_scene(9)
    g = np.random.default_rng(10)
    P1 = P + 0.3 * g.normal(size=P.shape)
    P1[0] = P[0]
    X1 = X + 0.01 * g.normal(size=X.shape)
    keep = (u.copy(), P1.copy(), X1.copy())
    out = subsfm.refine_projective(u, P1, X1, history=True)
    assert out.converged
    assert np.sqrt(out.cost / u.size) < 1e-9
    assert np.array_equal(out.P[0], P1[0])
    np.testing.assert_allclose(np.linalg.norm(out.X, axis=0), np.linalg.norm(X1, axis=0), rtol=1e-12)
    y = np.einsum("iab,bj->ija", out.P, out.X)
    np.testing.assert_allclose(y[..., :2] / y[..., 2:], u, atol=1e-8)
    assert np.all(np.diff(out.history) <= 0)
    for a, b in zip(keep, (u, P1, X1)):
        assert np.array_equal(a, b)


def test_projective_bad_input():
    u, P, X = _projective_scene(11)
    with pytest.raises(ValueError, match=r"X must have shape \(4, n=15\), got \(15, 4\)"):
        subsfm.refine_projective(u, P, X.T)
    Pd = P.copy()
    Pd[1] = 2 * P[0]
    with pytest.raises(subsfm.Error) as e:
        subsfm.refine_projective(u, Pd, X)
    assert e.value.status == subsfm.lib.SUBSFM_ERR_DEGENERATE
    with pytest.raises(subsfm.Error) as e:
        subsfm.refine_projective(u[:, :5], P, X[:, :5])
    assert e.value.status == subsfm.lib.SUBSFM_ERR_BAD_SIZE


def test_small_baseline_refine_option():
    """small_baseline(refine=True) is the solver's answer refined: the same as
    subsfm.refine from it (planar model for planar motion), at the solver's
    mean depth, with a residual no larger than the solver's."""
    for motion, seed in (("general", 31), ("planar", 32)):
        sc = subsfm.scene_small_baseline(motion=motion, tau=(0.1, 0.2), noise_px=1.0, seed=seed)
        a = subsfm.small_baseline(sc.x, motion=motion)
        b = subsfm.small_baseline(sc.x, motion=motion, refine=True)
        planar = a.normal is not None
        r = subsfm.refine(sc.x, a.R, a.T, Z=a.Z, planar=planar, normal=a.normal)
        s = a.Z.mean() / r.Z.mean()
        np.testing.assert_allclose(b.Z, s * r.Z, rtol=1e-12)
        np.testing.assert_allclose(b.T, s * r.T, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(b.R, r.R, atol=1e-15)
        assert b.residual <= a.residual
        assert abs(b.Z.mean() - a.Z.mean()) < 1e-12 * a.Z.mean()
        assert (b.normal is None) == (not planar)
        if planar:
            assert np.abs(b.T @ b.normal).max() < 1e-12
    with pytest.raises(ValueError, match="refine_options"):
        subsfm.small_baseline(sc.x, refine=True, refine_options=3)


def test_projective_refine_option():
    u, P, X = subsfm.scene_projective(n=15, m=10, noise_px=1.0, seed=5)
    a = subsfm.projective(u)
    b = subsfm.projective(u, refine=True, refine_options={"max_iterations": 50})
    r = subsfm.refine_projective(u, a.P, a.X, max_iterations=50)
    np.testing.assert_array_equal(b.P, r.P)
    np.testing.assert_array_equal(b.X, r.X)
    d = 2 * 10 * 15 - 3 * 15 - 11 * 10 + 15
    assert b.sigma_hat == pytest.approx(np.sqrt(r.cost / d), rel=1e-12)
    assert b.sigma_hat < a.sigma_hat
    y = np.einsum("iab,bj->ija", b.P, b.X)
    np.testing.assert_allclose(b.depths, y[..., 2], rtol=1e-12)
