"""Workspace bytes of the size queries for typical windows: the figures the API
comments of include/subsfm.h used to carry (the header keeps the O() forms;
the exact figure is always the query). Prints Markdown.

    PYTHONPATH=bindings/python .venv/bin/python bench/workspace_sizes.py"""
from subsfm._lib import ffi, lib


def sb(nf, np_, method, select=0, m=3, visible=False):
    o = ffi.new("subsfm_sb_options *")
    lib.subsfm_sb_options_init(o)
    o.method, o.select, o.multiple_b_count = method, select, m
    size = ffi.new("size_t *")
    query = lib.subsfm_sb_visible_workspace_size if visible else lib.subsfm_sb_workspace_size
    assert query(size, nf, np_, o) == 0
    return size[0]


def refine(nf, np_, planar=0):
    o = ffi.new("subsfm_refine_options *")
    lib.subsfm_refine_options_init(o)
    o.planar = planar
    size = ffi.new("size_t *")
    assert lib.subsfm_refine_workspace_size(size, nf, np_, o) == 0
    return size[0]


def proj(m, n, k):
    o = ffi.new("subsfm_proj_options *")
    lib.subsfm_proj_options_init(o)
    o.acceleration = k
    size = ffi.new("size_t *")
    assert lib.subsfm_proj_workspace_size(size, m, n, o) == 0
    return size[0]


def main():
    M = lib
    print("Small baseline, 8 frames, multiple_b_count 3 (bytes; per point in parentheses):\n")
    print("| np | GENERAL, select 0 | AUTO (HYBRID), select 0 | INTERSECTION, select 0 | "
          "default solve (select 1) | solve_visible / robust |")
    print("|---|---|---|---|---|---|")
    for n in (20, 100, 1000, 10**4, 10**5):
        row = [sb(8, n, M.SUBSFM_SB_METHOD_GENERAL), sb(8, n, M.SUBSFM_SB_METHOD_AUTO),
               sb(8, n, M.SUBSFM_SB_METHOD_INTERSECTION)]
        cells = ["%d" % v if n < 10**4 else "%d (%d)" % (v, v // n) for v in row]
        small = n <= M.SUBSFM_SB_DEFAULT_SOLVE_MAX_POINTS
        cells.append("%d" % sb(8, n, M.SUBSFM_SB_METHOD_AUTO, select=1) if small else "(select 0)")
        cells.append("%d" % sb(8, n, M.SUBSFM_SB_METHOD_AUTO, select=1, visible=True)
                     if small else "-")
        print("| %d | %s |" % (n, " | ".join(cells)))
    print("\nHYBRID with multiple_b_count 16 at 20 points: %d bytes."
          % sb(8, 20, M.SUBSFM_SB_METHOD_HYBRID, m=16))
    print("\nCalibrated refinement (subsfm_refine_workspace_size), 8 frames: 20 points %d, "
          "10^4 points %d bytes (planar %d)." % (refine(8, 20), refine(8, 10**4),
                                                 refine(8, 10**4, 1)))
    print("\nProjective solve, n = 5000, m = 36: %d bytes plain (%.0f n m), %d with "
          "acceleration 5 (%.0f n m)." % (proj(36, 5000, 0), proj(36, 5000, 0) / 180000.0,
                                         proj(36, 5000, 5), proj(36, 5000, 5) / 180000.0))


if __name__ == "__main__":
    main()
