"""The command-line tool on the fixtures: summary, written files, exit
statuses; bad files give a message naming the file and line, exit 2, no
traceback."""
import pathlib
import re
import subprocess
import sys

import numpy as np
import pytest

import subsfm.io as sio

FIX = pathlib.Path(__file__).resolve().parents[1] / "fixtures"


def run(*args):
    return subprocess.run([sys.executable, "-m", "subsfm", *map(str, args)], capture_output=True,
                          text=True, timeout=300)


def test_solve_writes_poses_and_points(tmp_path):
    c = FIX / "corridor"
    r = run("solve", c / "tracks.txt", "--cameras", c / "cameras", "--frames", "0-4",
            "--compare-to", c / "cameras", "--points", c / "points.txt", "--out", tmp_path)
    assert r.returncode == 0, r.stderr
    row = [l for l in r.stdout.splitlines() if l.startswith("| 0-4 ")][0].split("|")
    # a robot's forward motion on a floor: the default solve's criterion may call it planar
    assert row[2].strip() == "269" and row[3].strip() in ("general", "planar") and row[-2].strip() == "ok"
    rot, trans = (float(v) for v in row[6].split("/"))
    assert rot < 0.05 and trans < 0.5 and float(row[5]) < 1.0
    frames, R, T, doc = sio.read_poses_json(tmp_path / "poses-0-4.json")
    assert frames.tolist() == [0, 1, 2, 3, 4] and doc["motion"] == row[3].strip()
    assert np.allclose(R[0], np.eye(3)) and np.all(T[0] == 0)
    ply = (tmp_path / "points-0-4.ply").read_text().splitlines()
    assert "element vertex 269" in ply
    assert (tmp_path / "poses-0-4.csv").read_text().startswith("# subsfm window convention")


def test_windows_print_progress(tmp_path):
    c = FIX / "corridor"
    r = run("solve", c / "tracks.txt", "--cameras", c / "cameras", "--window", "3")
    assert r.returncode == 0, r.stderr
    assert "window 3/3 (frames 2-4)" in r.stderr
    assert sum(l.startswith("| %d-%d " % (a, a + 2)) for l in r.stdout.splitlines()
               for a in range(3)) == 3


def test_projective_compares_like_for_like():
    d = FIX / "dinosaur"
    r = run("projective", d / "tracks.txt", "--compare-to", d / "cameras")
    assert r.returncode == 0, r.stderr
    row = [l for l in r.stdout.splitlines() if l.startswith("| 21-23 ")][0].split("|")
    ours, provided = float(row[4]), float(row[6])
    assert abs(ours - 0.593) < 0.01 and abs(provided - 0.589) < 0.01


@pytest.mark.parametrize("content, message", [
    ("0 1 2 3\n0 2 oops 4\n", r"bad.txt:2: u 'oops' is not a number"),
    ("0 1 2 3 4\n", r"bad.txt:1: 5 columns, expected 4"),
])
def test_bad_file_exit_2_without_traceback(tmp_path, content, message):
    bad = tmp_path / "bad.txt"
    bad.write_text(content)
    r = run("solve", bad, "--K", "500,500,250,250")
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert r.stderr.startswith("subsfm: error: ") and re.search(message, r.stderr)


def test_bad_arguments_exit_2(tmp_path):
    c = FIX / "corridor"
    r = run("solve", c / "tracks.txt")
    assert r.returncode == 2 and "needs exactly one of --K, --K-file, --cameras" in r.stderr
    r = run("solve", c / "tracks.txt", "--K", "500,500")
    assert r.returncode == 2 and "expected fx,fy,cx,cy" in r.stderr
    r = run("solve", c / "tracks.txt", "--K", "500,500,250,250", "--frames", "2-9")
    assert r.returncode == 2 and "no frame 9" in r.stderr and "Traceback" not in r.stderr
    r = run("solve", tmp_path / "absent.txt", "--K", "500,500,250,250")
    assert r.returncode == 2 and "absent.txt" in r.stderr and "Traceback" not in r.stderr
    kf = tmp_path / "K.txt"
    kf.write_text("0 500 500 250\n")
    r = run("solve", c / "tracks.txt", "--K-file", kf)
    assert r.returncode == 2 and "K.txt:1: expected 'frame fx fy cx cy [skew]'" in r.stderr
