"""Track files in, poses and points out (Python only: the C library does no
I/O). Track formats and the Tracks object: subsfm.io.tracks; the Oxford VGG
layout: subsfm.io.vgg; camera conventions (P, (K, R, t), the library's
window convention) both ways: subsfm.io.cameras; writers: subsfm.io.writers.
docs/python.md describes the formats."""
from .cameras import (centres, compose_P, decompose_cameras, decompose_P, dehomogenize,
                      from_window, intrinsics, normalize, points_frame0, to_window, triangulate)
from .tracks import (FormatError, Tracks, read_tracks, read_tracks_csv, read_tracks_npz,
                     read_tracks_text, tracks_from_observations, write_tracks)
from .vgg import (VGGSequence, read_camera_dir, read_cameras, read_corners, read_nview, read_P,
                  read_points, read_vgg, read_viff, unmirror)
from .writers import (read_poses_json, write_cameras_json, write_ply, write_poses_csv,
                      write_poses_json)
