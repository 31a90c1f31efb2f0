"""Solves in several Python threads run in parallel: cffi releases the GIL
around every library call (issue 15). Shown by event order, not by timing: a
pure-Python heartbeat thread can only record timestamps while it holds the GIL,
so heartbeats inside the middle third of a solve in another thread prove that
the solve did not hold the GIL (the only windows where a GIL-holding call could
let the heartbeat run are before and after its C part, a few milliseconds)."""
import ctypes
import threading
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

import subsfm


def _long_scene():
    # about 0.1-0.3 s per solve on the development machine
    return subsfm.scene_small_baseline(np=4000, nf=8, noise_px=1.0, seed=1).x


def _heartbeats_inside(call, rounds, c_seconds=None):
    """Heartbeats recorded inside the middle third of each of `rounds` calls
    of call() in another thread, and the calls' whole durations. With c_seconds (the
    known least duration of the C part) the window is the last c_seconds of each
    call: the Python steps before the C call may give the GIL away, for long on
    a loaded machine, which would move the middle third out of the C part."""
    intervals, beats, done = [], [], threading.Event()

    def heartbeat():
        while not done.is_set():
            beats.append(time.perf_counter())
            sum(range(300))  # pure Python: needs the GIL

    def solver():
        for _ in range(rounds):
            t0 = time.perf_counter()
            call()
            intervals.append((t0, time.perf_counter()))
        done.set()

    hb = threading.Thread(target=heartbeat)
    sv = threading.Thread(target=solver)
    hb.start()
    sv.start()
    sv.join()
    hb.join()
    beats = np.array(beats)
    durations = [round(b - a, 3) for a, b in intervals]  # whole calls, before any clipping
    if c_seconds is not None:
        intervals = [(max(a, b - c_seconds), b) for a, b in intervals]
    inside = [int(np.sum((beats > a + (b - a) / 3) & (beats < b - (b - a) / 3)))
              for a, b in intervals]
    return inside, durations


def test_heartbeats_run_inside_a_solve():
    # A solve that releases the GIL lets the heartbeat in whenever the OS runs
    # it; on a loaded machine it may get no core during a few solves' middle
    # thirds, so up to five rounds of four solves are tried. A solve that holds
    # the GIL gives no heartbeat in any round (the control below).
    x = _long_scene()
    seen = []
    for _ in range(5):
        inside, durations = _heartbeats_inside(
            lambda: subsfm.small_baseline(x, motion="general"), 4)
        seen.append(durations)
        if sum(inside) > 0:
            break
    assert sum(inside) > 0, ("no heartbeat inside the middle thirds of solves of %s s: the "
                             "solves held the GIL" % seen)


def test_the_heartbeat_sees_a_call_that_holds_the_gil():
    # control: ctypes.PyDLL calls C without releasing the GIL; 0.1 s of usleep.
    # The window judged is the middle third of the last 0.1 s of each call. After
    # the C call returns, Python may hand the GIL to the heartbeat before the
    # caller reads the clock; a gap delta between the C part's end and that
    # reading moves the window out of the C part once delta > 0.1 / 3. A call
    # that took at most 0.13 s has delta < 0.03 s: only such calls decide (a
    # loaded machine makes some calls longer; they are measured again).
    libc = ctypes.PyDLL(None)
    decisive, seen = [], []
    for _ in range(30):
        inside, durations = _heartbeats_inside(lambda: libc.usleep(100000), 1, c_seconds=0.1)
        seen.append((inside[0], durations[0]))
        if durations[0] <= 0.13:
            decisive.append(inside[0])
        if len(decisive) == 3:
            break
    if not decisive:
        pytest.skip("every control call took over 0.13 s (machine overloaded): %s" % seen)
    assert sum(decisive) == 0, seen


def test_thread_pool_results_equal_serial_and_overlap():
    xs = [subsfm.scene_small_baseline(np=3000, nf=8, noise_px=1.0, seed=s).x for s in range(4)]
    t = time.perf_counter()
    serial = [subsfm.small_baseline(x, motion="general") for x in xs]
    serial_wall = time.perf_counter() - t
    spans = {}

    def solve(k):
        t0 = time.perf_counter()
        r = subsfm.small_baseline(xs[k], motion="general")
        spans[k] = (t0, time.perf_counter(), threading.get_ident())
        return r

    t = time.perf_counter()
    with ThreadPoolExecutor(max_workers=2) as pool:
        pooled = list(pool.map(solve, range(4)))
    pool_wall = time.perf_counter() - t
    for a, b in zip(serial, pooled):
        assert np.array_equal(a.R, b.R) and np.array_equal(a.T, b.T) and np.array_equal(a.Z, b.Z)
    # two worker threads each ran solves, and some solves of different threads overlapped
    threads = {s[2] for s in spans.values()}
    overlap = [(i, j) for i in spans for j in spans
               if spans[i][2] != spans[j][2] and spans[i][0] < spans[j][1] and spans[j][0] < spans[i][1]]
    print("4 solves: serial %.3f s, 2 threads %.3f s" % (serial_wall, pool_wall))
    assert len(threads) == 2 and overlap
