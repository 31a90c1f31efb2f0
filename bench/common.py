"""Helpers shared by the benchmarks (numpy only): trial counts, output folder, rotations,
the papers' error measures written to be accurate near zero, Markdown tables, timing and
a small numpy scene generator for checking the bench tools themselves.

The library's own evaluation measures and scene generators (src/eval, once they exist)
are the reference for the papers' tables; the ones here serve the bench tools (optimal.py,
peers.py) and their self-checks, and agree with the paper's definitions:

    rotation error    = angle of R_true R_est^T            (paper 000: acos((tr - 1) / 2))
    translation error = angle between T_true and T_est     (acos of the normalised dot product)
    depth error       = angle between Z_true and Z_est     (vectors over all points)
"""
import os
import pathlib
import time

import numpy as np


def quick():
    """True when SUBSFM_BENCH_QUICK is set (and not 0): benchmarks then run few trials."""
    return os.environ.get("SUBSFM_BENCH_QUICK", "0") not in ("", "0")


def trials(full, quick_count=None):
    """`full` trials, or `quick_count` (default max(5, full // 50)) in quick mode."""
    if quick():
        return quick_count if quick_count is not None else max(5, full // 50)
    return full


def out_dir():
    """Folder for plots and raw results ($SUBSFM_BENCH_OUT, default bench/out), created."""
    p = pathlib.Path(os.environ.get("SUBSFM_BENCH_OUT",
                                    pathlib.Path(__file__).resolve().parent / "out"))
    p.mkdir(parents=True, exist_ok=True)
    return p


# ---- rotations ------------------------------------------------------------------------

def skew(w):
    """[w]_x (3,3): skew(w) @ v == cross(w, v)."""
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def exp_so3(w):
    """Rotation matrix exp([w]_x) of the rotation vector w (3,) (Rodrigues)."""
    w = np.asarray(w, dtype=float)
    th = np.linalg.norm(w)
    W = skew(w)
    if th < 1e-8:
        return np.eye(3) + W + 0.5 * W @ W
    return np.eye(3) + np.sin(th) / th * W + (1.0 - np.cos(th)) / th ** 2 * W @ W


def log_so3(R):
    """Rotation vector w with exp([w]_x) = R (angle in [0, pi])."""
    R = np.asarray(R, dtype=float)
    v = 0.5 * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    s = np.linalg.norm(v)
    c = 0.5 * (np.trace(R) - 1.0)
    th = np.arctan2(s, c)
    if s < 1e-12:
        if c > 0:
            return v
        # angle pi: axis from the symmetric part
        M = 0.5 * (R + np.eye(3))
        k = int(np.argmax(np.diag(M)))
        axis = M[:, k] / np.sqrt(max(M[k, k], 1e-300))
        return np.pi * axis / np.linalg.norm(axis)
    return th / s * v


def random_rotation(rng, max_deg=None):
    """A rotation uniform on SO(3), or with a uniform axis and an angle uniform in
    [0, max_deg] degrees."""
    if max_deg is None:
        a, b, c, d = rng.normal(size=4)
        n = np.sqrt(a * a + b * b + c * c + d * d)
        a, b, c, d = a / n, b / n, c / n, d / n  # a uniform unit quaternion
        return np.array([[a*a + b*b - c*c - d*d, 2*(b*c - a*d), 2*(b*d + a*c)],
                         [2*(b*c + a*d), a*a - b*b + c*c - d*d, 2*(c*d - a*b)],
                         [2*(b*d - a*c), 2*(c*d + a*b), a*a - b*b - c*c + d*d]])
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    return exp_so3(np.radians(rng.uniform(0.0, max_deg)) * axis)


# ---- error measures (degrees) ---------------------------------------------------------

def rotation_error_deg(R_true, R_est):
    """Angle in degrees of R_true R_est^T, for (3,3) or stacked (k,3,3) inputs; computed
    with atan2 so that it stays accurate near zero."""
    Rt = np.asarray(R_true, dtype=float).reshape(-1, 3, 3)
    Re = np.asarray(R_est, dtype=float).reshape(-1, 3, 3)
    out = np.array([np.degrees(np.linalg.norm(log_so3(a @ b.T))) for a, b in zip(Rt, Re)])
    return out if np.ndim(R_true) == 3 else out[0]


def vector_angle_deg(a, b):
    """Angle in degrees between two vectors of any (equal) length, accurate near zero:
    2 atan2(|a^ - b^|, |a^ + b^|). NaN if either is zero."""
    a = np.ravel(np.asarray(a, dtype=float))
    b = np.ravel(np.asarray(b, dtype=float))
    na, nb = np.linalg.norm(a), np.linalg.norm(b)
    if na == 0 or nb == 0:
        return float("nan")
    a, b = a / na, b / nb
    return float(np.degrees(2.0 * np.arctan2(np.linalg.norm(a - b), np.linalg.norm(a + b))))


def motion_errors(R_true, T_true, Z_true, R_est, T_est, Z_est=None):
    """The paper-000 measures for one window, frame 0 the reference: mean rotation error
    over frames 1.., translation error of the stacked T^1..T^(nf-1), mean per-frame
    translation-direction error, and the depth error (None if Z_est is None)."""
    rot = rotation_error_deg(R_true[1:], R_est[1:])
    per_frame = [vector_angle_deg(a, b) for a, b in zip(T_true[1:], T_est[1:])]
    return {"rotation": float(np.mean(rot)),
            "translation": vector_angle_deg(T_true[1:], T_est[1:]),
            "translation_per_frame": float(np.mean(per_frame)),
            "depth": None if Z_est is None else vector_angle_deg(Z_true, Z_est)}


# ---- Markdown and timing --------------------------------------------------------------

def markdown_table(headers, rows):
    """A Markdown table: headers (list of str), rows (list of lists; floats printed with
    4 significant digits, everything else with str)."""
    def cell(v):
        if isinstance(v, (float, np.floating)):
            return "%.4g" % v
        return str(v)
    lines = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
    for r in rows:
        lines.append("| " + " | ".join(cell(v) for v in r) + " |")
    return "\n".join(lines)


def median_time(fn, repeat=21, min_total=0.0):
    """Median wall time in seconds of fn() over `repeat` calls (more calls until
    min_total seconds have been spent)."""
    times = []
    start = time.perf_counter()
    while len(times) < repeat or time.perf_counter() - start < min_total:
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


# ---- a small scene generator for the bench tools' self-checks -------------------------

def synthetic_scene(rng, nf=8, np_=20, tau=(0.1, 0.2), motion="general", noise_px=0.0,
                    focal=250.0, fov_deg=90.0, depth=(100.0, 400.0), max_rot_deg=10.0):
    """A calibrated small-baseline scene in the subsfm convention, in the spirit of paper
    000's Table 1 (20 points, 8 frames, 90 degree field of view, depths 100-400, image
    noise in pixels of a focal length of 250 px). Points are uniform in the truncated
    pyramid of the field of view; rotations have uniform axes and angles up to
    max_rot_deg; translations are random ("general"), in a random plane ("planar") or on
    a random line ("linear"), scaled so that max |T^i| / min Z = tau (a number or a
    range drawn uniformly).

    Returns a dict: x (nf,np,2) noisy normalised coordinates, x_true, R (nf,3,3),
    T (nf,3), Z (np,), X (np,3) points in frame 0, tau, focal."""
    lo, hi = depth
    half = np.tan(np.radians(fov_deg) / 2.0)
    Z = rng.uniform(lo, hi, size=np_)
    X = np.column_stack([rng.uniform(-half, half, np_) * Z, rng.uniform(-half, half, np_) * Z, Z])
    tau_v = rng.uniform(*tau) if np.ndim(tau) else float(tau)
    if motion == "general":
        T = rng.normal(size=(nf, 3))
    elif motion == "planar":
        basis = np.linalg.qr(rng.normal(size=(3, 2)))[0]
        T = rng.normal(size=(nf, 2)) @ basis.T
    elif motion == "linear":
        d = rng.normal(size=3)
        T = np.outer(rng.normal(size=nf), d / np.linalg.norm(d))
    else:
        raise ValueError("motion must be general, planar or linear")
    T[0] = 0.0
    T *= tau_v * Z.min() / np.max(np.linalg.norm(T, axis=1))
    R = np.stack([np.eye(3)] + [random_rotation(rng, max_rot_deg) for _ in range(nf - 1)])
    Y = np.einsum("fij,fpj->fpi", R, X[None] - T[:, None, :])
    x_true = Y[..., :2] / Y[..., 2:3]
    x = x_true + rng.normal(scale=noise_px / focal, size=x_true.shape)
    return {"x": x, "x_true": x_true, "R": R, "T": T, "Z": Z, "X": X, "tau": tau_v,
            "focal": focal}
