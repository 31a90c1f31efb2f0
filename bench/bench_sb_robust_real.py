"""The cost of the default call's outlier decision on the real windows (issue 13), in
instructions: writes the 56 windows of bench/realwin.py (tracks complete in the window, each
frame normalised with its own K) to a file that build/bench/bench_sb_robust_real reads, then
runs it under callgrind, one dump per solve, for robust = OFF and the default call (AUTO).

    SUBSFM_DATA=... .venv-bench/bin/python bench/bench_sb_robust_real.py   (PYTHONPATH=bindings/python:bench)

Prints per window the instructions of each mode and whether the robust stage's answer came
back, then the median ratio AUTO / OFF. Instruction counts, not wall time: the machine is
shared.
"""
import argparse
import glob
import os
import struct
import subprocess
import sys
import tempfile

import numpy as np

import realwin


def write_windows(path):
    labels = []
    with open(path, "wb") as f:
        for label, w in realwin.windows():
            x = np.ascontiguousarray(w.x, dtype=np.float64)
            f.write(struct.pack("<ii", x.shape[0], x.shape[1]))
            f.write(x.tobytes())
            labels.append(label.split(" (")[0])
    return labels


def counts(binary, path, mode, tmp):
    out = os.path.join(tmp, "cg.%s" % mode)
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    run = subprocess.run(["nice", "-n", "10", "valgrind", "--tool=callgrind", "--collect-atstart=no",
                          "--callgrind-out-file=" + out, binary, path, mode],
                         capture_output=True, text=True, check=True, env=env)
    fired = [int(line.split()[2]) for line in run.stdout.splitlines() if line.startswith("window")]
    ins = []
    for dump in sorted(glob.glob(out + ".*"), key=lambda s: int(s.rsplit(".", 1)[1])):
        with open(dump) as f:
            for line in f:
                if line.startswith("summary:") or line.startswith("totals:"):
                    ins.append(int(line.split()[1]))
                    break
    return ins[:len(fired)], fired   # the dump at exit collected nothing


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--binary", default="build/bench/bench_sb_robust_real")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "windows.bin")
        labels = write_windows(path)
        off, _ = counts(args.binary, path, "off", tmp)
        auto, fired = counts(args.binary, path, "auto", tmp)
    if len(off) != len(labels) or len(auto) != len(labels):
        sys.exit("callgrind dumps: %d / %d for %d windows" % (len(off), len(auto), len(labels)))
    print("| window | robust off (M instr) | default call (M instr) | ratio | robust answer |")
    print("|---|---|---|---|---|")
    for lab, a, b, f in zip(labels, off, auto, fired):
        print("| %s | %.1f | %.1f | %.3f | %s |" % (lab, a / 1e6, b / 1e6, b / a, "yes" if f else ""))
    r = np.array(auto, float) / np.array(off, float)
    print("\n%d windows; robust answer in %d; median instructions off %.1fM, default %.1fM; "
          "median ratio %.3f, total ratio %.3f" % (len(labels), sum(fired), np.median(off) / 1e6,
                                                   np.median(auto) / 1e6, np.median(r),
                                                   sum(auto) / sum(off)))


if __name__ == "__main__":
    main()
