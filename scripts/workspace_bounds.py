#!/usr/bin/env python3
"""Derives the compact small-baseline workspace bounds of include/subsfm.h.

    python3 scripts/workspace_bounds.py            # print the macro block
    python3 scripts/workspace_bounds.py --check include/subsfm.h

Every region that a small-baseline layout function carves through
src/core/arena.c is written below as a polynomial, in bytes, of
P = np, N = nf - 1, K = min(2 np, nf - 1), R = SUBSFM_WS_REDZONE and
M = multiple_b_count (docs/workspace.md names the layout function and the
region of every term). A carve of c doubles takes 8 c bytes rounded up to 16
plus R, at most 8 c + 8 + R (ints 4 c + 12 + R, size_t 8 c + 8 + R, bytes
b + 15 + R). Where a layout sizes a region by a maximum (the methods' scratch,
the larger of two sub-solves), the value is kept as a list of polynomials whose
largest is >= it; sums and products of lists are taken member by member. A
list is pruned of members that another dominates coefficient by coefficient,
and beyond CAP members two are replaced by their coefficient-wise maximum
(>= both, since every monomial is >= 0), the pair that loosens the bound least
on a set of sample windows. The C macro is the largest of the final list's
members, each coefficient rounded up (a negative one to 0). So each macro is
an upper bound for every size, derived and not fitted; tests/c/test_workspace.c
checks it against the queries (>= each, <= 1.25 x the largest) over its grid.
"""
import itertools
import math
import sys
from fractions import Fraction

CAP = 8
SAMPLES = [(p, n, m) for p in (8, 20, 100, 1000, 50000) for n in (2, 7, 39, 149) for m in (1, 2, 4, 8, 16)]
NAMES = ("P", "N", "K", "R", "M")


class Poly:
    """sum of coefficient * P^a N^b K^c R^d M^e, keyed by (a, b, c, d, e)"""

    def __init__(self, terms=None):
        self.t = {k: v for k, v in (terms or {}).items() if v != 0}

    def __add__(self, o):
        if isinstance(o, Lst):
            return NotImplemented
        o = lift(o)
        t = dict(self.t)
        for k, v in o.t.items():
            t[k] = t.get(k, 0) + v
        return Poly(t)

    __radd__ = __add__

    def __sub__(self, o):
        return self + (-1) * lift(o)

    def __mul__(self, o):
        if isinstance(o, Lst):
            return NotImplemented
        o = lift(o)
        t = {}
        for (a, ca), (b, cb) in itertools.product(self.t.items(), o.t.items()):
            k = tuple(x + y for x, y in zip(a, b))
            t[k] = t.get(k, 0) + ca * cb
        return Poly(t)

    __rmul__ = __mul__

    def dominated_by(self, o):
        return all(self.t.get(k, 0) <= o.t.get(k, 0) for k in set(self.t) | set(o.t))

    def coefmax(self, o):
        return Poly({k: max(self.t.get(k, 0), o.t.get(k, 0)) for k in set(self.t) | set(o.t)})

    def at(self, p, n, r=0, m=3):
        v = (p, n, min(2 * p, n), r, m)
        return sum(c * math.prod(x ** e for x, e in zip(v, k)) for k, c in self.t.items())


def lift(x):
    return x if isinstance(x, Poly) else Poly({(0, 0, 0, 0, 0): Fraction(x)})


_MONOMIALS = {}


def at_samples(q):
    """q's values (float) at the SAMPLES with R = 32, cached"""
    if getattr(q, "cache", None) is None:
        out = [0.0] * len(SAMPLES)
        for k, c in q.t.items():
            if k not in _MONOMIALS:
                _MONOMIALS[k] = [float(math.prod(x ** e for x, e in zip((p, n, min(2 * p, n), 32, m), k)))
                                 for p, n, m in SAMPLES]
            cf = float(c)
            out = [o + cf * v for o, v in zip(out, _MONOMIALS[k])]
        q.cache = out
    return q.cache


class Lst:
    """the largest of a list of polynomials"""

    def __init__(self, polys):
        self.p = [lift(x) for x in polys]
        keep = []
        for i, a in enumerate(self.p):
            if not any(j != i and a.dominated_by(b) and (not b.dominated_by(a) or j < i)
                       for j, b in enumerate(self.p)):
                keep.append(a)
        self.p = keep
        while len(self.p) > CAP:
            top = [max(v) for v in zip(*(at_samples(q) for q in self.p))]
            best = None
            for i, j in itertools.combinations(range(len(self.p)), 2):
                merged = self.p[i].coefmax(self.p[j])
                cost = max(v / max(t, 1.0) for v, t in zip(at_samples(merged), top))
                if best is None or cost < best[0]:
                    best = (cost, i, j, merged)
            _, i, j, merged = best
            self.p = [q for k, q in enumerate(self.p) if k not in (i, j)] + [merged]

    def __add__(self, o):
        return Lst([a + b for a in self.p for b in lst(o).p])

    __radd__ = __add__

    def __mul__(self, o):  # values >= 0: max(a) max(b) = max(a b)
        return Lst([a * b for a in self.p for b in lst(o).p])

    __rmul__ = __mul__

    def at(self, p, n, r=0, m=3):
        return max(q.at(p, n, r, m) for q in self.p)


def lst(x):
    return x if isinstance(x, Lst) else Lst([x])


def MAX(*xs):
    return Lst([q for x in xs for q in lst(x).p])


P, N, K, R, M = (Poly({tuple(int(i == j) for i in range(5)): Fraction(1)}) for j in range(5))
F = N + 1  # nf


def D(c): return 8 * lst(c) + 8 + R        # SUBSFM_WS_D: c doubles
def I(c): return 4 * lst(c) + 12 + R       # SUBSFM_WS_I: c ints
def Z(c): return 8 * lst(c) + 8 + R        # SUBSFM_WS_Z: c size_t (at most 8 bytes each)
def CARVE(b): return lst(b) + 15 + R       # SUBSFM_WS_CARVE: b bytes


# ---- the layouts (docs/workspace.md, "Small baseline"); counts in doubles
# where a layout sizes one region by a maximum, bytes elsewhere -------------
def svd_2np_n():
    """sf_svd_lwork('S', 'S', 2 np, n): max(101 k + 2 k^2, 3 k + k', (wide) k k'
    + 2 k + 2 k^2), k = min = K, k' = max; 3 k + k' is 3 K + 2 P when not wide
    and below the wide branch (2 P N + 4 P + 8 P^2) when wide"""
    return MAX(101 * K + 2 * K * K, 3 * K + 2 * P, K * N + 2 * K + 2 * K * K)


def factor(): return MAX(svd_2np_n(), 34 * N) + 2 * P * N


def direction():
    """sf_sb_direction_scratch: 9 np + 90 + (np >= 9 ? max(909, np + 27)
    : 101 np + 2 np^2 + 288, which is 1224 at np = 8 = SUBSFM_SB_MIN_POINTS)"""
    return MAX(9 * P + 90 + 909, 10 * P + 117, 9 * P + 90 + 1224)


def refit(planar):
    """sf_sb_refit_scratch + sf_sb_sg_doubles at the largest refit's qm"""
    qm = MAX(3 * N, 3 + N, 6 + 2 * N) if planar else MAX(3 * N, 3 + N)
    return 36 * P + 835 + 24 * qm + 2 * qm * qm + 3 * N


def scratch(planar):
    """sb_layout.c scratch_need: QR application 4256, the factorization, the
    depth step 21 np + 1296, a flow direction, the refits"""
    return MAX(factor(), 4256, 21 * P + 1296, direction(), refit(planar))


def dlr(k, q):
    """sf_dlr_layout: d, dh k; K k q; start, w, prev k + 3; C c^2 with
    c = max(min(k + 3, q + 3, 64), q) <= q + 3; M (q + 1)^2; ev, kp q + 1;
    the eigensolver 34 (q + 1) (>= 102 for q >= 18)"""
    c = q + 3
    return 2 * D(k) + D(k * q) + 3 * D(k + 3) + D(c * c) + D((q + 1) * (q + 1)) + 2 * D(q + 1) + D(34 * (q + 1))


def planar_method(k, q):
    """sf_sb_planar_sizes + sf_planar_layout + dlr, in doubles, + 1; r = 2 np - 3;
    work max(2 np + 2, 12) = 2 np + 2 for np >= 5"""
    r = 2 * P - 3
    b = (3 * D(4 * P) + D(2 * r) + D(6 * r) + D(2 * r) + D(12 * P) + D(2 * P) + D(24 * P) + D(k + 3)
         + 2 * D(P) + D(10 * P) + D(2 * P + 2) + dlr(k, q))
    return b * Fraction(1, 8) + 1


def hybrid(m): return planar_method(P, MAX(18, 10 * m))
def any_planar(m): return MAX(planar_method(3 * P, 18), hybrid(m))


def persist(planar):
    """the linear methods' area, the general one's, the planar one's"""
    linear = (CARVE(32) + 2 * D(N) + D(P) + D(3 * N) + D(2 * P)) * Fraction(1, 8)
    general = (D(P) + D(3 * N)) * Fraction(1, 8)
    return MAX(linear, general, 31 + 19 * N + 2 * P) if planar else MAX(linear, general)


def paper(scratch_doubles, persist_doubles):
    """sb_layout.c sf_sb_layout"""
    return (3 * D(P) + 2 * D(6 * P) + D(3) + 3 * D(9 * F) + 2 * D(2 * P * N) + D(2 * P * K) + D(K * N)
            + D(MAX(N, 3)) + 2 * D(P + 3 * N) + 2 * D(3 * N) + D(F * P) + 2 * D(4 * (P + 3 * N))
            + D(persist_doubles) + D(scratch_doubles) + I(P))


def paper_nonplanar(): return paper(scratch(0), persist(0))
def paper_hybrid(m): return paper(MAX(scratch(1), hybrid(m)), persist(1))
def paper_planar(m): return paper(MAX(scratch(1), any_planar(m)), persist(1))


def lm(nobs, nc, nnz, state):
    """lm.c sf_lm_layout"""
    return (2 * D(state) + 2 * D(2 * nobs) + D(nobs) + D(2 * nobs * nnz) + 2 * D(6 * nobs) + 2 * D(9 * P)
            + 4 * D(3 * P) + 4 * D(F * nnz) + D(F * (F + 1) * Fraction(nnz * nnz, 2)) + D(F * nnz * nnz)
            + D(48 * nc) + D(nc * nc) + 5 * D(nc) + I(F))


def calibrated(nnz, nc):
    """calibrated.c calibrated_layout with tracks.c sf_lm_obs_layout"""
    return (I(F * nnz) + I(P) + D(114) + 2 * D(9 * F) + Z(P + 1) + I(F * P)
            + lm(F * P, nc, nnz, 14 * F + 3 * P + 9))


def refine(): return MAX(calibrated(6, 6 * F - 7), calibrated(8, 5 * F - 4))


def pipeline():
    """sb_pipeline.c pipe_layout (np <= SUBSFM_SB_DEFAULT_SOLVE_MAX_POINTS)"""
    return (9 * (D(9 * F) + D(3 * F) + D(3 * P)) + 2 * D(P) + D(552 + 2 * P)
            + CARVE(MAX(paper_hybrid(3), refine())))


def visible(inner):
    """sb_tracks.c tracks_layout around the plain solve's (or refinement's) region"""
    return (D(2 * F * P) + CARVE(F * P) + 3 * D(9 * F) + 3 * D(3 * F) + 5 * D(P) + 2 * D(F * P) + 3 * I(P)
            + 3 * CARVE(P) + CARVE(inner))


# ---- the C text -------------------------------------------------------------
def horner(terms):
    """C text of a polynomial {exponents: integer coefficient}, each variable
    factored out in turn (K first: its text is the longest), so that it is
    written once per level"""
    for v in (2, 0, 1, 4, 3):  # K, P, N, M, R
        inner = {e[:v] + (e[v] - 1,) + e[v + 1:]: c for e, c in terms.items() if e[v] > 0}
        if not inner:
            continue
        rest = {e: c for e, c in terms.items() if e[v] == 0}
        if len(inner) == 1 and not any(next(iter(inner))):
            c = next(iter(inner.values()))
            text = NAMES[v] if c == 1 else "%d * %s" % (c, NAMES[v])
        else:
            text = "%s * (%s)" % (NAMES[v], horner(inner))
        return text + (" + " + horner(rest) if rest else "")
    return str(sum(terms.values()))


def poly_c(q):
    terms = {e: max(0, math.ceil(c)) for e, c in q.t.items()}
    return "(" + horner({e: c for e, c in terms.items() if c}) + ")"


def max_c(value):
    texts = [poly_c(q) for q in value.p]
    while len(texts) > 1:  # a balanced tournament
        nxt = ["SUBSFM_WS_MAX(%s, %s)" % (texts[i], texts[i + 1]) for i in range(0, len(texts) - 1, 2)]
        texts = nxt + ([texts[-1]] if len(texts) % 2 else [])
    return texts[0]


BEGIN = "/* -- generated by scripts/workspace_bounds.py: begin */"
END = "/* -- generated by scripts/workspace_bounds.py: end */"


def block():
    global CAP
    CAP = 16  # M adds the low-rank columns' terms: more members, the macro is rarely used
    planar_m = paper_planar(M)
    CAP = 8
    plain_paper = paper_planar(3)
    small = MAX(plain_paper, pipeline())
    polys = [
        ("NONPLANAR", "P, N, K, R", paper_nonplanar()),
        ("PLANAR_M", "P, N, K, R, M", planar_m),
        ("PAPER", "P, N, K, R", plain_paper),
        ("PLAIN_SMALL", "P, N, K, R", small),
        ("VISIBLE_SMALL", "P, N, K, R", visible(small)),
        ("VISIBLE_LARGE", "P, N, K, R", visible(MAX(plain_paper, refine()))),
    ]
    lines = [BEGIN]
    for name, args, value in polys:
        lines.append("#define SUBSFM_WS_SBB_%s(%s) %s" % (name, args, max_c(value)))
    lines.append(END)
    return "\n".join(lines) + "\n"


def main(argv):
    text = block()
    if len(argv) == 3 and argv[1] == "--check":
        header = open(argv[2]).read()
        if text not in header:
            sys.stderr.write("workspace_bounds: %s does not hold the block this script prints: "
                             "regenerate it (python3 scripts/workspace_bounds.py)\n" % argv[2])
            return 1
        return 0
    sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
