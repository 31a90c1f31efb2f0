"""Reconstructs a corridor window (the repository's fixture, VGG corridor frames
0-4) and draws the cameras and points to a PNG: a top view (x-z plane of frame 0)
and a side view (z-y), the solution in black and red, the provided cameras in blue.

matplotlib lives in the bench environment only (make bench creates .venv-bench):

    make lib && PYTHONPATH=bindings/python .venv-bench/bin/python examples/plot_corridor.py [OUT.png]
"""
import pathlib
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import subsfm  # noqa: E402
import subsfm.io as sio  # noqa: E402

FIX = pathlib.Path(__file__).resolve().parents[1] / "tests" / "fixtures" / "corridor"


def solve():
    tracks = sio.read_tracks(FIX / "tracks.txt")
    _, P = sio.read_camera_dir(FIX / "cameras")
    uv, _ = tracks.window(0, 4)
    P, _, _ = sio.unmirror(P[:5], sio.dehomogenize(sio.triangulate(P[:5], uv)))
    K, R, t = sio.decompose_cameras(P)
    x = sio.normalize(uv, K)
    r = subsfm.small_baseline(x)
    Rg, Tg, _ = sio.to_window(R, t)
    # the provided centres at the solution's scale (mean depth 1): T^i scaled to |T^4|
    Tg = Tg * np.linalg.norm(r.T[-1]) / np.linalg.norm(Tg[-1])
    return r, sio.points_frame0(x, r.Z), Tg, float(np.mean(K[:, 0, 0]))


def draw(ax, r, X, Tg, a, b, labels):
    ax.scatter(X[:, a], X[:, b], s=3, c="0.3", label="points (%d)" % len(X))
    ax.plot(r.T[:, a], r.T[:, b], "o-", c="red", ms=4, label="cameras (subsfm)")
    ax.plot(Tg[:, a], Tg[:, b], "x", c="blue", ms=7, label="provided cameras")
    for Ri, Ti in zip(r.R, r.T):   # optical axis: the third row of R^i, in frame-0 coordinates
        d = 0.15 * Ri[2]
        ax.plot([Ti[a], Ti[a] + d[a]], [Ti[b], Ti[b] + d[b]], c="red", lw=1)
    ax.set_xlabel(labels[0])
    ax.set_ylabel(labels[1])
    ax.set_aspect("equal", adjustable="datalim")


def main():
    out = sys.argv[1] if len(sys.argv) > 1 else "corridor-0-4.png"
    r, X, Tg, focal = solve()
    fig, axes = plt.subplots(1, 2, figsize=(11, 5))
    draw(axes[0], r, X, Tg, 0, 2, ("x (frame 0)", "z, depth (frame 0)"))
    axes[0].set_title("top view")
    draw(axes[1], r, X, Tg, 2, 1, ("z, depth (frame 0)", "y, down (frame 0)"))
    axes[1].invert_yaxis()
    axes[1].set_title("side view")
    axes[0].legend(loc="upper left", fontsize=8)
    fig.suptitle("VGG corridor frames 0-4: %s motion, %d iterations, residual %.2f px"
                 % (r.motion, r.iterations, r.residual * focal))
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    print("wrote %s (%d points, %d cameras)" % (out, len(X), len(r.R)))


if __name__ == "__main__":
    main()
