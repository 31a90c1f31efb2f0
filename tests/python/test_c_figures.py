"""Issue 10: every figure the shim reports is computed by the C library (the
same bits as a direct call), and the visibility-mask rules are decided by C
statuses, mapped to messages that name the rule."""
import numpy as np
import pytest

import subsfm
from subsfm._lib import dptr, ffi, workspace

L = subsfm.lib


def _c_small_baseline(x, visible=None, **fields):
    """subsfm_sb_solve (or subsfm_sb_solve_visible when a mask is given) called
    directly through cffi: (R, T, Z, report)."""
    nf, np_ = x.shape[:2]
    x = np.ascontiguousarray(x, dtype=np.float64)
    opts = ffi.new("subsfm_sb_options *")
    L.subsfm_sb_options_init(opts)
    for key, value in fields.items():
        setattr(opts, key, value)
    size = ffi.new("size_t *")
    query = L.subsfm_sb_visible_workspace_size if visible is not None else L.subsfm_sb_workspace_size
    assert query(size, nf, np_, opts) == 0
    buf, ws = workspace(size[0])
    R, T, Z = np.empty((nf, 3, 3)), np.empty((nf, 3)), np.empty(np_)
    rep = ffi.new("subsfm_sb_report *")
    L.subsfm_sb_report_init(rep)
    if visible is not None:
        v = np.ascontiguousarray(visible, dtype=np.uint8)
        st = L.subsfm_sb_solve_visible(dptr(R), dptr(T), dptr(Z), ffi.NULL, rep, dptr(x),
                                       ffi.from_buffer("unsigned char[]", v), nf, np_, ffi.NULL,
                                       opts, ws, size[0])
    else:
        st = L.subsfm_sb_solve(dptr(R), dptr(T), dptr(Z), rep, dptr(x), nf, np_, ffi.NULL, opts,
                               ws, size[0])
    assert st >= 0
    del buf
    return R, T, Z, rep


def _c_reprojection_rms(x, R, T, Z):
    out = ffi.new("double *")
    nf, np_ = x.shape[:2]
    assert L.subsfm_reprojection_rms(out, dptr(np.ascontiguousarray(x)), ffi.NULL, dptr(R), dptr(T),
                                     dptr(Z), nf, np_) == 0
    return out[0]


# ---- small_baseline: the residual is the C report's, with and without refine -------------

@pytest.mark.parametrize("motion", ["general", "planar", "linear"])
@pytest.mark.parametrize("select", [True, False])
def test_residual_is_the_c_report_bit_for_bit(motion, select):
    s = subsfm.scene_small_baseline(seed=21, motion=motion, noise_px=1.0)
    a = subsfm.small_baseline(s.x, select=select)
    R, T, Z, rep = _c_small_baseline(s.x, select=int(select))
    np.testing.assert_array_equal(a.R, R)
    np.testing.assert_array_equal(a.Z, Z)
    assert a.residual == rep.residual          # the C report's field, not a recomputation
    assert a.cost_before == rep.cost_before and a.cost_after == rep.cost_after
    assert a.noise_level == rep.noise_level and a.far_points == rep.far_points
    # refine=True: the library's measure of the arrays returned (the report's definition)
    b = subsfm.small_baseline(s.x, select=select, refine=True)
    assert b.residual == _c_reprojection_rms(s.x, b.R, b.T, b.Z)
    assert b.residual == pytest.approx(a.residual, rel=0.5)   # the same kind of figure
    if not select:   # the algebraic answer: refinement lowers it (measured on this seed); the
        # default solve's answer is refined already, and the refinement's objective (every
        # frame, points free of the frame-0 rays) is not this figure: it may rise by 1e-9
        assert b.residual < a.residual


def test_residual_with_a_mask_is_the_c_report_bit_for_bit():
    s = subsfm.scene_small_baseline(seed=22, motion="general", noise_px=1.0)
    vis = np.ones(s.x.shape[:2], bool)
    vis[3, :5] = vis[6, 10:12] = False
    a = subsfm.small_baseline(s.x, visible=vis)
    R, T, Z, rep = _c_small_baseline(s.x, visible=vis)
    np.testing.assert_array_equal(a.T, T)
    assert a.residual == rep.residual and int(a.inliers.sum()) == rep.inliers


# ---- projective: sigma_hat (41) by the library, also refined and masked -----------------

def _masked_scene(noise_px=1.0):
    u, _, _ = subsfm.scene_projective(n=30, m=8, noise_px=noise_px, seed=4)
    rng = np.random.default_rng(3)
    vis = rng.random(u.shape[:2]) > 0.3
    vis[0, ::2] = vis[1, 1::2] = vis[2, :] = True
    return u, vis


def test_projective_sigma_hat_is_the_solvers_figure():
    u, vis = _masked_scene()
    a = subsfm.projective(u)
    assert subsfm.projective_sigma_hat(u, a.P, a.X) == pytest.approx(a.sigma_hat, rel=1e-12)
    m = subsfm.projective(u, visible=vis, max_iterations=2000)
    assert subsfm.projective_sigma_hat(u, m.P, m.X, visible=vis) == pytest.approx(m.sigma_hat,
                                                                                 rel=1e-12)
    with pytest.raises(subsfm.Error, match=r"d = 2mn - 3n - 11m \+ 15 = 0 must be > 0") as e:
        subsfm.projective_sigma_hat(u[:2, :7], a.P[:2], a.X[:, :7])
    assert e.value.status == L.SUBSFM_ERR_BAD_SIZE


def test_projective_refine_with_a_mask_measures_the_observed_entries():
    """projective(visible=, refine=True): sigma_hat is (41) over the observed entries (it
    had been taken over every entry, and an unobserved NaN raised NONFINITE)."""
    u, vis = _masked_scene()
    un = u.copy()
    un[~vis] = np.nan
    b = subsfm.projective(un, visible=vis, max_iterations=2000, refine=True)
    h = np.einsum("mij,jn->mni", b.P, b.X)
    r = h[..., :2] / h[..., 2:3] - u
    used = vis.sum(axis=0) >= 2
    d = 2 * vis[:, used].sum() - 3 * used.sum() - 11 * u.shape[0] + 15
    assert b.sigma_hat == pytest.approx(np.sqrt(np.sum((r * r)[vis & used]) / d), rel=1e-12)
    a = subsfm.projective(un, visible=vis, max_iterations=2000)
    assert b.sigma_hat < a.sigma_hat
    # a track seen in one image: the solve leaves it out (X column 0), and so does the
    # refinement (it had raised DEGENERATE: the refinement's mask rules refuse such a track)
    vis1 = vis.copy()
    vis1[1:, 5] = False
    c = subsfm.projective(un, visible=vis1, max_iterations=2000, refine=True)
    assert np.all(c.X[:, 5] == 0.0) and np.all(c.depths[:, 5] == 0.0)
    assert c.sigma_hat == pytest.approx(subsfm.projective_sigma_hat(u, c.P, c.X, visible=vis1),
                                        rel=0)
    assert c.sigma_hat < subsfm.projective(un, visible=vis1, max_iterations=2000).sigma_hat


# ---- mask rules: C statuses mapped to messages -------------------------------------------

def test_projective_mask_statuses_name_the_rule():
    u, vis = _masked_scene(noise_px=0.0)
    bad = vis.astype(np.uint8)
    bad[4, 7] = 3
    with pytest.raises(subsfm.Error, match="every entry must be 0 or 1") as e:
        subsfm.projective(u, visible=bad)
    assert e.value.status == L.SUBSFM_ERR_BAD_OPTION
    few = vis.copy()
    few[3, 5:] = False
    with pytest.raises(subsfm.Error, match="every image must see at least 6") as e:
        subsfm.projective(u, visible=few)
    assert e.value.status == L.SUBSFM_ERR_DEGENERATE
    with pytest.raises(subsfm.Error, match="kinetic") as e:
        subsfm.projective(u, visible=vis, kinetic=True)      # C refuses: no silent change
    assert e.value.status == L.SUBSFM_ERR_BAD_OPTION
    with pytest.raises(subsfm.Error, match="dual=True") as e:
        subsfm.projective(u, visible=vis, dual=True)
    assert e.value.status == L.SUBSFM_ERR_BAD_OPTION
    with pytest.raises(ValueError, match="robust=True does not take a visibility mask"):
        subsfm.projective(u, visible=vis, robust=True)
    un = u.copy()
    un[~vis] = np.nan
    un[2, 3, 0] = np.nan                                         # observed: image 2 is full
    with pytest.raises(subsfm.Error, match="not finite where visible marks it observed") as e:
        subsfm.projective(un, visible=vis)
    assert e.value.status == L.SUBSFM_ERR_NONFINITE


def test_refine_projective_mask_statuses_name_the_rule():
    u, vis = _masked_scene(noise_px=0.5)
    a = subsfm.projective(u, visible=vis, max_iterations=2000)
    alone = vis.copy()
    alone[1:, 0] = False                                         # point 0 seen in image 0 only
    alone[0, 0] = True
    with pytest.raises(subsfm.Error, match="every point must be observed in at least 2 images") as e:
        subsfm.refine_projective(u, a.P, a.X + 1e-3, visible=alone)
    assert e.value.status == L.SUBSFM_ERR_DEGENERATE
    bad = vis.astype(np.uint8) * 2
    with pytest.raises(subsfm.Error, match="every entry must be 0 or 1") as e:
        subsfm.refine_projective(u, a.P, a.X, visible=bad)
    assert e.value.status == L.SUBSFM_ERR_BAD_OPTION


def test_small_baseline_refuses_what_the_masked_solve_would_ignore():
    s = subsfm.scene_small_baseline(seed=23, motion="general", noise_px=0.5)
    vis = np.ones(s.x.shape[:2], bool)
    for kw in ({"visible": vis}, {"robust": True}):
        with pytest.raises(ValueError, match="initial_rotations is not used with visible= or "
                                             "robust=True"):
            subsfm.small_baseline(s.x, initial_rotations=s.R, **kw)
    subsfm.small_baseline(s.x, initial_rotations=s.R)   # the plain solve uses them


def test_c_refuses_what_python_refuses_with_its_own_message():
    """The options Python refuses above are refused by C too (BAD_OPTION, not
    ignored): R_init where no solve starts from it, robust with a mask."""
    s = subsfm.scene_small_baseline(seed=23, motion="general", noise_px=0.5)
    nf, np_ = s.x.shape[:2]
    x = np.ascontiguousarray(s.x)
    R_init = np.ascontiguousarray(s.R)
    opts = ffi.new("subsfm_sb_options *")
    L.subsfm_sb_options_init(opts)
    opts.robust = L.SUBSFM_SB_ROBUST_ALWAYS
    size = ffi.new("size_t *")
    assert L.subsfm_sb_visible_workspace_size(size, nf, np_, opts) == 0
    buf, ws = workspace(size[0])
    R, T, Z = np.empty((nf, 3, 3)), np.empty((nf, 3)), np.empty(np_)
    vis = np.ones((nf, np_), np.uint8)
    st = L.subsfm_sb_solve(dptr(R), dptr(T), dptr(Z), ffi.NULL, dptr(x), nf, np_, dptr(R_init), opts,
                           ws, size[0])
    assert st == L.SUBSFM_ERR_BAD_OPTION
    opts.robust = L.SUBSFM_SB_ROBUST_AUTO
    st = L.subsfm_sb_solve_visible(dptr(R), dptr(T), dptr(Z), ffi.NULL, ffi.NULL, dptr(x),
                                   ffi.from_buffer("unsigned char[]", vis), nf, np_, dptr(R_init),
                                   opts, ws, size[0])
    assert st == L.SUBSFM_ERR_BAD_OPTION
    del buf
    u, pvis = _masked_scene(noise_px=0.0)
    popts = ffi.new("subsfm_proj_options *")
    L.subsfm_proj_options_init(popts)
    popts.robust = 1
    assert L.subsfm_proj_visible_workspace_size(size, u.shape[0], u.shape[1], popts) == \
        L.SUBSFM_ERR_BAD_OPTION
    with pytest.raises(ValueError, match="robust=True does not take a visibility mask"):
        subsfm.projective(u, visible=pvis, robust=True)
