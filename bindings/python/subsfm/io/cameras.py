"""Cameras and their conventions: P matrices, (K, R, t), and the library's
window convention (paper 000, equation (1)), both ways.

World conventions (those of P = K [R | t]): a world point X has camera-i
coordinates R_i X + t_i, the camera centre is C_i = -R_i^T t_i.

The library's convention for a window of frames 0..nf-1 (include/subsfm.h):
frame 0 is the reference; lambda x^i = R^i (x - T^i / Z) with
    R^i = R_i R_0^T,   T^i = R_0 (C_i - C_0)   (the centre of camera i in frame-0
                                                coordinates, T^0 = 0),
    Z_p = (R_0 X_p + t_0)_3                    (the depth of point p in frame 0),
and the 3-D points in frame-0 coordinates are Z_p (x_p, y_p, 1) with (x_p, y_p)
the normalised frame-0 observation. T and Z share one unknown scale (the
solver returns mean(Z) = 1)."""
from __future__ import annotations

from typing import Optional, Tuple

import numpy
from numpy.typing import ArrayLike


def decompose_P(P: ArrayLike) -> Tuple[numpy.ndarray, numpy.ndarray, numpy.ndarray]:
    """P (3, 4) -> (K, R, t) with P ~ K [R | t] by the RQ decomposition: K upper
    triangular with a positive diagonal and K[2, 2] = 1, R a rotation (det +1).
    P's overall sign is free (a camera matrix is defined up to scale): it is
    chosen so that det P[:, :3] > 0. A P whose world frame is mirrored (see
    subsfm.io.read_vgg) gives points behind the camera; fix the frame first."""
    P = numpy.asarray(P, dtype=float)
    if P.shape != (3, 4):
        raise ValueError("P must have shape (3, 4), got %s" % (P.shape,))
    M = P[:, :3]
    s = -1.0 if numpy.linalg.det(M) < 0 else 1.0
    flip = numpy.eye(3)[::-1]
    # (flip M)^T = Q U  =>  M = (flip U^T flip)(flip Q^T): upper triangular times orthogonal
    Q, U = numpy.linalg.qr((flip @ (s * M)).T)
    K = flip @ U.T @ flip
    R = flip @ Q.T
    D = numpy.diag(numpy.sign(numpy.diag(K)))
    K, R = K @ D, D @ R
    t = numpy.linalg.solve(K, s * P[:, 3])
    return K / K[2, 2], R, t


def compose_P(K: ArrayLike, R: ArrayLike, t: ArrayLike) -> numpy.ndarray:
    """K [R | t] (3, 4)."""
    return numpy.asarray(K, float) @ numpy.hstack([numpy.asarray(R, float),
                                                   numpy.asarray(t, float).reshape(3, 1)])


def decompose_cameras(P: ArrayLike):
    """decompose_P of every camera of P (m, 3, 4): (K (m,3,3), R (m,3,3), t (m,3))."""
    parts = [decompose_P(p) for p in numpy.asarray(P, dtype=float)]
    return tuple(numpy.stack(a) for a in zip(*parts))


def centres(R: ArrayLike, t: ArrayLike) -> numpy.ndarray:
    """Camera centres C_i = -R_i^T t_i (m, 3)."""
    return -numpy.einsum("mji,mj->mi", numpy.asarray(R, float), numpy.asarray(t, float))


def to_window(R: ArrayLike, t: ArrayLike, points: Optional[ArrayLike] = None):
    """World cameras R (nf, 3, 3), t (nf, 3) (and optional world points (np, 3))
    -> the library's convention with frame 0 the reference: (R^i (nf, 3, 3),
    T^i (nf, 3), Z (np,) or None). Module docstring."""
    R = numpy.asarray(R, float)
    t = numpy.asarray(t, float)
    C = centres(R, t)
    Rw = numpy.einsum("fij,kj->fik", R, R[0])
    Tw = (C - C[0]) @ R[0].T
    Rw[0], Tw[0] = numpy.eye(3), 0.0
    Z = None
    if points is not None:
        Z = (numpy.asarray(points, float) @ R[0].T + t[0])[:, 2]
    return Rw, Tw, Z


def from_window(Rw: ArrayLike, Tw: ArrayLike, R0: Optional[ArrayLike] = None,
                t0: Optional[ArrayLike] = None):
    """The inverse of to_window: window poses R^i, T^i and the world pose of
    frame 0 (R0, t0; default the identity, i.e. the world is frame 0) ->
    world cameras (R (nf, 3, 3), t (nf, 3)) with R_i = R^i R_0, C_i = C_0 +
    R_0^T T^i, t_i = -R_i C_i."""
    Rw = numpy.asarray(Rw, float)
    Tw = numpy.asarray(Tw, float)
    R0 = numpy.eye(3) if R0 is None else numpy.asarray(R0, float)
    t0 = numpy.zeros(3) if t0 is None else numpy.asarray(t0, float)
    C0 = -R0.T @ t0
    R = numpy.einsum("fij,jk->fik", Rw, R0)
    C = C0 + Tw @ R0
    t = -numpy.einsum("fij,fj->fi", R, C)
    return R, t


def normalize(u: ArrayLike, K: ArrayLike) -> numpy.ndarray:
    """Pixel coordinates u (nf, np, 2) (or (np, 2)) -> normalised coordinates
    K_i^-1 (u, v, 1) with K (3, 3) for every frame or (nf, 3, 3) per frame."""
    u = numpy.asarray(u, float)
    K = numpy.asarray(K, float)
    single = u.ndim == 2
    if single:
        u = u[None]
    if u.ndim != 3 or u.shape[2] != 2:
        raise ValueError("u must have shape (nf, np, 2) or (np, 2), got %s" % (u.shape,))
    if K.shape == (3, 3):
        K = numpy.broadcast_to(K, (u.shape[0], 3, 3))
    if K.shape != (u.shape[0], 3, 3):
        raise ValueError("K must have shape (3, 3) or (nf=%d, 3, 3), got %s" % (u.shape[0], K.shape))
    uh = numpy.concatenate([u, numpy.ones(u.shape[:2] + (1,))], axis=2)
    xh = numpy.einsum("fij,fpj->fpi", numpy.linalg.inv(K), uh)
    x = xh[..., :2] / xh[..., 2:3]
    return x[0] if single else x


def intrinsics(fx: float, fy: float, cx: float, cy: float, skew: float = 0.0) -> numpy.ndarray:
    """K (3, 3) from focal lengths and principal point, pixels."""
    return numpy.array([[fx, skew, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])


def points_frame0(x: ArrayLike, Z: ArrayLike) -> numpy.ndarray:
    """3-D points (np, 3) in frame-0 coordinates of a calibrated solution: Z_p
    (x_p, y_p, 1) for the normalised frame-0 observations x (nf, np, 2) (or
    (np, 2)) and depths Z (np,)."""
    x = numpy.asarray(x, float)
    x0 = x[0] if x.ndim == 3 else x
    Z = numpy.asarray(Z, float)
    return numpy.column_stack([x0 * Z[:, None], Z])


def dehomogenize(X: ArrayLike) -> numpy.ndarray:
    """Homogeneous points X (4, n) (as projective() returns) -> (n, 3)."""
    X = numpy.asarray(X, float)
    return (X[:3] / X[3]).T


def triangulate(P: ArrayLike, u: ArrayLike) -> numpy.ndarray:
    """Linear (DLT) triangulation of every track of u (m, n, 2) through the
    cameras P (m, 3, 4): homogeneous X (4, n) with X[3] = 1 (rows u P_3 - P_1,
    v P_3 - P_2 of each view, unweighted)."""
    P = numpy.asarray(P, float)
    u = numpy.asarray(u, float)
    A = numpy.concatenate([u[..., 0:1] * P[:, None, 2, :] - P[:, None, 0, :],
                           u[..., 1:2] * P[:, None, 2, :] - P[:, None, 1, :]], axis=0)
    X = numpy.linalg.svd(A.transpose(1, 0, 2))[2][:, -1, :]
    return (X / X[:, 3:4]).T
