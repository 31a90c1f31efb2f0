"""Peer libraries for the calibrated benchmarks (bench-only: opencv-python-headless and
poselib from .venv-bench). Each estimates the relative pose of every frame pair (0, i)
of a window of normalised image coordinates and returns it in the subsfm convention.

    res = peers.opencv_relative_poses(x)     # cv2.findEssentialMat (5-point RANSAC) + recoverPose
    res = peers.poselib_relative_poses(x)    # poselib.estimate_relative_pose (RANSAC + refinement)
    res.R (nf,3,3), res.T (nf,3) unit directions, res.seconds, res.inliers, res.ok,
    res.Z (np,) depths triangulated from the pair with the largest parallax (up to scale)

Conventions. Both libraries return (R, t) with X_i = R X_0 + t for a point X_0 in camera-0
coordinates. subsfm's model lambda x^i = R^i (x - T^i / Z) says X_i ~ R^i (X_0 - T^i), so
R^i = R and the centre T^i = -R^T t, known only up to scale: every T^i is returned with
unit norm (pairs carry independent scales, so compare directions frame by frame, not the
stacked vector). R[0] = I and T[0] = 0.

Thresholds are given in pixels, `threshold_px`, with `focal` the number of pixels per
normalised unit used to convert them (250 px for paper 000's Table 1; a real window's mean
K_i[0,0]). OpenCV gets the normalised coordinates with an identity camera matrix and the
threshold threshold_px / focal; PoseLib gets focal * x with a PINHOLE camera of that focal
length, so that its pixel thresholds (RANSAC and the Cauchy loss of its refinement) mean
what they say. Timing is the wall time of the library calls for the whole window.

`python bench/peers.py` runs the self-check: noise-free synthetic scenes (rotation and
translation-direction errors ~0), 1 px scenes, and a real window.
"""
import time

import numpy as np

import common


class PeerResult:
    """R (nf,3,3), T (nf,3) unit centre directions (subsfm convention), seconds (wall time
    of the window), inliers (nf,) RANSAC inlier counts (np for frame 0), ok (nf,) bool
    (False: the library found no pose for that pair; R = I, T = 0 there), method,
    Z (np,) depths in frame 0 triangulated from one pair (see pair_depths; not part of the
    timing), or None if no pair succeeded."""

    def __init__(self, R, T, seconds, inliers, ok, method, x):
        self.R, self.T, self.seconds, self.inliers, self.ok = R, T, seconds, inliers, ok
        self.method = method
        self.Z = pair_depths(x, R, T, ok)

    def __repr__(self):
        return "PeerResult(%s, %d frames, %.2f ms, %d failed pairs)" % (
            self.method, len(self.R), 1e3 * self.seconds, int(np.sum(~self.ok)))


def pair_depths(x, R, T, ok):
    """Depths (np,) in frame 0 from the successful pair (0, k) with the largest median
    parallax |x^k - proj(R^k x)| (the rotation-compensated displacement): each point's
    Z minimises |x^k_h x R^k (Z x_h - T^k)|, i.e. Z = (a . b) / (a . a) with
    a = x^k_h x R^k x_h and b = x^k_h x R^k T^k. In units of |T^k| = 1 (pairs carry their
    own scales), so compare depths as directions (the paper's depth error). None if no
    pair succeeded."""
    nf, n, _ = x.shape
    xh = np.concatenate([x, np.ones((nf, n, 1))], axis=2)
    best, best_par = None, -1.0
    for k in np.flatnonzero(ok[1:]) + 1:
        y = xh[0] @ R[k].T
        par = np.median(np.linalg.norm(x[k] - y[:, :2] / y[:, 2:3], axis=1))
        if par > best_par:
            best, best_par = k, par
    if best is None:
        return None
    a = np.cross(xh[best], xh[0] @ R[best].T)
    b = np.cross(xh[best], R[best] @ T[best])
    return np.sum(a * b, axis=1) / np.sum(a * a, axis=1)


def _check_x(x):
    x = np.ascontiguousarray(x, dtype=np.float64)
    if x.ndim != 3 or x.shape[2] != 2 or x.shape[0] < 2 or x.shape[1] < 5:
        raise ValueError("x must have shape (nf >= 2, np >= 5, 2), got %s" % (x.shape,))
    return x


def to_subsfm(R, t):
    """(R, t) of X_i = R X_0 + t -> (R^i, unit T^i) with T^i = -R^T t / |t|."""
    c = -np.asarray(R).T @ np.ravel(t)
    n = np.linalg.norm(c)
    return np.asarray(R, dtype=float), (c / n if n > 0 else c)


def opencv_relative_poses(x, focal=250.0, threshold_px=1.0, confidence=0.999,
                          max_iters=1000, seed=0, distance_thresh=1e6):
    """OpenCV's 5-point RANSAC essential matrix (cv2.findEssentialMat, method RANSAC,
    identity camera matrix) and cv2.recoverPose (cheirality) for every pair (0, i).

    x (nf,np,2) normalised coordinates. When findEssentialMat returns several candidate
    matrices, the one with the most points passing recoverPose's cheirality test is kept;
    a pair where no point passes it is reported as failed (ok False).
    distance_thresh: recoverPose's overload with it is used because its default (50
    baselines) drops every point of a small-baseline pair as "at infinity" and then picks
    the twisted-pair rotation (180 degrees off); 1e6 keeps them.
    cv2.setRNGSeed(seed) before each pair makes the run repeatable."""
    import cv2
    x = _check_x(x)
    nf, n, _ = x.shape
    R = np.tile(np.eye(3), (nf, 1, 1))
    T = np.zeros((nf, 3))
    inliers = np.zeros(nf, dtype=int)
    inliers[0] = n
    ok = np.ones(nf, dtype=bool)
    K = np.eye(3)
    thr = threshold_px / focal
    elapsed = 0.0
    for i in range(1, nf):
        cv2.setRNGSeed(seed)
        t0 = time.perf_counter()
        E, mask = cv2.findEssentialMat(x[0], x[i], K, method=cv2.RANSAC, prob=confidence,
                                       threshold=thr, maxIters=max_iters)
        best = None
        if E is not None and E.shape[0] >= 3:
            for k in range(E.shape[0] // 3):
                cnt, Rk, tk, _, _ = cv2.recoverPose(E[3 * k:3 * k + 3], x[0], x[i], K,
                                                    distanceThresh=distance_thresh,
                                                    mask=mask.copy())
                if cnt > 0 and (best is None or cnt > best[0]):
                    best = (cnt, Rk, tk)
        elapsed += time.perf_counter() - t0
        if best is None:
            ok[i] = False
            continue
        R[i], T[i] = to_subsfm(best[1], best[2])
        inliers[i] = int(best[0])
    return PeerResult(R, T, elapsed, inliers, ok, "opencv", x)


def poselib_relative_poses(x, focal=250.0, threshold_px=1.0, seed=0, ransac=None,
                           bundle=None):
    """PoseLib's poselib.estimate_relative_pose (5-point LO-RANSAC and a robust non-linear
    refinement) for every pair (0, i), on focal * x with PINHOLE cameras of focal length
    `focal` (max_epipolar_error = threshold_px). `ransac` / `bundle`: extra option dicts
    (poselib.RansacOptions / BundleOptions keys)."""
    import poselib
    x = _check_x(x)
    nf, n, _ = x.shape
    cam = {"model": "PINHOLE", "width": 0, "height": 0, "params": [focal, focal, 0.0, 0.0]}
    ropt = {"max_epipolar_error": threshold_px, "seed": seed}
    ropt.update(ransac or {})
    bopt = dict(bundle or {})
    px = x * focal
    R = np.tile(np.eye(3), (nf, 1, 1))
    T = np.zeros((nf, 3))
    inliers = np.zeros(nf, dtype=int)
    inliers[0] = n
    ok = np.ones(nf, dtype=bool)
    elapsed = 0.0
    for i in range(1, nf):
        t0 = time.perf_counter()
        pose, info = poselib.estimate_relative_pose(px[0], px[i], cam, cam, ropt, bopt)
        elapsed += time.perf_counter() - t0
        count = int(info.get("num_inliers", 0))
        if count < 5:
            ok[i] = False
            continue
        R[i], T[i] = to_subsfm(pose.R, pose.t)
        inliers[i] = count
    return PeerResult(R, T, elapsed, inliers, ok, "poselib", x)


PEERS = {"opencv": opencv_relative_poses, "poselib": poselib_relative_poses}

# Noise-free rotation error bounds (degrees) of the self-check. OpenCV returns the E of its
# best minimal 5-point sample without refinement: on small-baseline pairs that is exact
# only to about 1e-4 degrees (measured: max 7e-5 over 140 pairs); PoseLib refines on all
# inliers and reaches machine precision.
NOISE_FREE_TOL = {"opencv": 1e-3, "poselib": 1e-9}


def direction_errors(R_true, T_true, res):
    """Mean rotation error and mean per-frame translation-direction error (degrees) over
    frames 1.. where the peer found a pose, and the number of failed pairs."""
    good = np.flatnonzero(res.ok[1:]) + 1
    if len(good) == 0:
        return float("nan"), float("nan"), len(res.ok) - 1
    rot = common.rotation_error_deg(R_true[good], res.R[good])
    tr = [common.vector_angle_deg(T_true[i], res.T[i]) for i in good]
    return float(np.mean(rot)), float(np.mean(tr)), int(np.sum(~res.ok[1:]))


def peer_errors(R_true, T_true, Z_true, res):
    """direction_errors plus the depth error (degrees, the angle between Z_true and
    res.Z; NaN without depths): a dict rotation, translation_per_frame, depth, failed."""
    rot, tr, failed = direction_errors(R_true, T_true, res)
    depth = float("nan") if res.Z is None else common.vector_angle_deg(Z_true, res.Z)
    return {"rotation": rot, "translation_per_frame": tr, "depth": depth, "failed": failed}


def self_check(trials=None):
    """Prints a Markdown table; returns False if a noise-free check fails."""
    rng = np.random.default_rng(7)
    trials = trials or common.trials(20, 3)
    rows = []
    ok = True
    for noise in (0.0, 1.0):
        for name, fn in PEERS.items():
            rng = np.random.default_rng(7 + int(10 * noise))  # the same scenes for both peers
            rot, tr, dep, fails, secs = [], [], [], 0, []
            for _ in range(trials):
                sc = common.synthetic_scene(rng, nf=8, np_=20, tau=(0.1, 0.2),
                                            noise_px=noise)
                # noise-free: a tiny threshold, else with small parallax a wrong E can fit
                # every point within 1 px and OpenCV's RANSAC (first best count) keeps it
                res = fn(sc["x"], focal=sc["focal"], threshold_px=2.0 * noise if noise else 1e-3)
                e = peer_errors(sc["R"], sc["T"], sc["Z"], res)
                rot.append(e["rotation"])
                tr.append(e["translation_per_frame"])
                dep.append(e["depth"])
                fails += e["failed"]
                secs.append(res.seconds)
            good = True
            if noise == 0:
                tol = NOISE_FREE_TOL[name]
                good = fails == 0 and max(rot) < tol and max(tr) < 10 * tol and max(dep) < 10 * tol
                ok &= good
            rows.append(["%s, 20x8, tau 0.1-0.2, %g px" % (name, noise), trials,
                         float(np.mean(rot)), float(np.max(rot)), float(np.mean(tr)),
                         float(np.mean(dep)), fails,
                         1e3 * float(np.median(secs)), "ok" if good else "FAIL"])
    print("Threshold 1e-3 px noise-free, 2 sigma otherwise.\n")
    print(common.markdown_table(["case", "trials", "mean rotation deg", "max rotation deg",
                                 "mean translation-direction deg", "mean depth deg",
                                 "failed pairs", "median ms / window", "check"], rows))
    return bool(ok)


def real_window():
    import datasets
    if datasets.data_dir() is None:
        print("\n(no ../shared/data: real window skipped)")
        return
    rows = []
    for name, start, nf in (("corridor", 0, 5), ("model_house", 0, 3)):
        w = datasets.window(name, start, nf)
        f = float(np.mean(w.K[:, 0, 0]))
        for peer, fn in PEERS.items():
            res = fn(w.x, focal=f, threshold_px=1.0)
            e = peer_errors(w.R, w.T, w.Z, res)
            rows.append(["%s %d-%d (%d pts, tau %.2f)" % (name, start, start + nf - 1,
                                                          w.n_points, w.tau),
                         peer, e["rotation"], e["translation_per_frame"], e["depth"],
                         e["failed"], 1e3 * res.seconds])
    print("\nReal windows (errors against the GT per pair (0, i), threshold 1 px at the mean "
          "focal length):\n")
    print(common.markdown_table(["window", "peer", "mean rotation deg",
                                 "mean translation-direction deg", "depth deg",
                                 "failed pairs", "ms"], rows))


if __name__ == "__main__":
    import sys
    import cv2
    import poselib
    print("Self-check of the peers (OpenCV %s, PoseLib %s; pairs (0, i); synthetic scenes "
          "of common.synthetic_scene):\n" % (cv2.__version__, poselib.__version__))
    good = self_check()
    real_window()
    sys.exit(0 if good else 1)
