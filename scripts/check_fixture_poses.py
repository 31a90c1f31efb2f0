"""Checks poses of corridor frames 0-4 (a poses JSON written by `subsfm solve`,
and a Python solve) against the fixture's provided cameras, within the accuracy
the README states: rotation < 0.05 and translation < 0.5 degrees (measured
0.0198 and 0.189). Usage: check_fixture_poses.py FIXTURE_DIR POSES_JSON"""
import sys

import subsfm
import subsfm.io as sio

ROTATION_DEG, TRANSLATION_DEG = 0.05, 0.5


def main(fixture, poses):
    tracks = sio.read_tracks(fixture + "/tracks.txt")
    ids, P = sio.read_camera_dir(fixture + "/cameras")
    uv, _ = tracks.window(0, 4)
    P, _, _ = sio.unmirror(P[:5], sio.dehomogenize(sio.triangulate(P[:5], uv)))
    K, R, t = sio.decompose_cameras(P)
    Rg, Tg, _ = sio.to_window(R, t)
    frames, Rw, Tw, doc = sio.read_poses_json(poses)
    r = subsfm.small_baseline(sio.normalize(uv, K))
    for name, (Re, Te) in (("subsfm solve (%s)" % poses, (Rw, Tw)), ("Python solve", (r.R, r.T))):
        rot, tr = subsfm.rotation_error_mean(Rg, Re), subsfm.translation_error(Tg, Te)
        print("check-fixture-poses: %s: rotation %.4f deg, translation %.3f deg against the "
              "provided cameras" % (name, rot, tr))
        if not (rot < ROTATION_DEG and tr < TRANSLATION_DEG):
            sys.exit("check-fixture-poses: FAIL: above %g / %g degrees" % (ROTATION_DEG,
                                                                           TRANSLATION_DEG))


if __name__ == "__main__":
    main(*sys.argv[1:])
