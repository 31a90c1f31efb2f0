"""Smoke test of the C examples (examples/*.c): each binary, built by `make examples`
(which `make test` runs), exits 0 and prints the lines a reader of the example looks
for. Builds nothing itself: a binary that is absent is skipped."""
import os
import pathlib
import re
import subprocess

import pytest


def _examples_dir():
    lib = os.environ.get("SUBSFM_LIBRARY")
    if lib:  # make test-python sets it to $(BUILD)/libsubsfm.so.N
        return pathlib.Path(lib).resolve().parent / "examples"
    return pathlib.Path(__file__).resolve().parents[2] / "build" / "examples"


def run(name):
    exe = _examples_dir() / name
    if not exe.is_file():
        pytest.skip("%s not built (make examples)" % exe)
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    proc = subprocess.run([str(exe)], capture_output=True, text=True, timeout=60, env=env)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return proc.stdout


def test_demo():
    out = run("demo")
    assert "status: ok" in out
    assert "motion detected: general" in out
    assert "paper 000 error measures (degrees)" in out


def test_projective_stream():
    out = run("projective_stream")
    # one line per frame from the second on: frame, sigma-hat, proximity, ratio
    rows = re.findall(r"^\s+(\d+)\s+([0-9.]+)\s+([0-9.e+-]+)\s+([0-9.]+)$", out, re.M)
    assert [int(r[0]) for r in rows] == list(range(1, 12))
    sigma_hat = [float(r[1]) for r in rows]
    # 0.5 px of noise: once the window holds enough frames sigma-hat estimates it
    assert all(0.3 < s < 0.8 for s in sigma_hat[4:]), sigma_hat
    assert "frame 12: the stream already holds its capacity of frames" in out
    assert "12 frames held" in out
    assert "add_frame on a zeroed buffer: the state buffer was not initialised" in out
    assert "copy of the state: ok, 12 frames" in out
    assert "copy with its first byte overwritten: the state buffer was not initialised" in out


def test_refine_window():
    out = run("refine_window")
    assert re.search(r"^hybrid: ok", out, re.M)
    m = re.search(r"^refine: (ok|not converged[^,]*), .* rms ([0-9.]+) -> ([0-9.]+) px", out, re.M)
    assert m, out
    assert float(m.group(3)) <= float(m.group(2))  # refinement never raises the cost
    before = re.search(r"^hybrid\s+([0-9.]+)\s+([0-9.]+)\s+([0-9.]+)\s+([0-9.]+)$", out, re.M)
    after = re.search(r"^hybrid \+ refine\s+([0-9.]+)\s+([0-9.]+)\s+([0-9.]+)\s+([0-9.]+)$", out, re.M)
    assert before and after, out
    # 1 px noise at tau 0.1-0.2: rotation errors of a few tenths of a degree (README-planar)
    assert float(before.group(1)) < 1.0 and float(after.group(1)) < 1.0


def test_gyro_prior():
    out = run("gyro_prior")
    assert out.count(": ok\n") == 2
    gyro = float(re.search(r"gyroscope rotation error ([0-9.]+) deg", out).group(1))
    errors = [float(e) for e in re.findall(r"iterations, motion .*, rotation error ([0-9.]+) deg", out)]
    assert len(errors) == 3
    assert abs(errors[0] - errors[1]) < 1e-3  # the prior does not change the answer
    assert "noise_sigma = 1 px / 250 px: rotation only" in out
    assert "motion rotation only" in out and "placeholders" in out
    assert errors[2] < gyro  # better than the gyroscope it started from


def test_dinosaur_projective_script():
    """examples/dinosaur_projective.py on its default window (real data; skipped without it)."""
    import sys
    root = pathlib.Path(__file__).resolve().parents[2]
    sys.path.insert(0, str(root / "bench"))
    import datasets
    if datasets.data_dir() is None:
        pytest.skip("needs the full Oxford VGG data sets: set SUBSFM_DATA to their folder (bench/datasets.py names the files); tests/fixtures covers corridor 0-4 and dinosaur 21-23 without them")
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    proc = subprocess.run([sys.executable, str(root / "examples" / "dinosaur_projective.py")],
                          capture_output=True, text=True, timeout=120, env=env)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    out = proc.stdout
    assert "dinosaur images 21-23: 297 tracks" in out
    shat = float(re.search(r"sigma-hat \(41\)\s+([0-9.]+) px", out).group(1))
    refined = float(re.search(r"sigma-hat after refinement\s+([0-9.]+) px", out).group(1))
    window = float(re.search(r"points from the window's views ([0-9.]+) px", out).group(1))
    every = float(re.search(r"points from all views of each track ([0-9.]+) px", out).group(1))
    # like for like the provided cameras fit the window as well (measured 0.589 vs 0.593)
    assert refined <= window <= shat < 1.05 * window < every
