/* test_smallbase_planar_structured.c - Check suite "smallbase-planar-structured":
 * the planar systems as diagonal minus low rank (src/smallbase/planar_structured.c)
 * against the dense matrices formed here from their definitions, and the
 * structured smallest eigenvector against the dense path it replaced (inverse
 * iteration on a Cholesky factor, dsyev when it does not settle). */
#include "testutil.h"
#include "core/core.h"
#include "core/linalg.h"
#include "smallbase/planar.h"
#include "planar_dense_ref.h"
#include <math.h>

static double rnd(uint64_t *s)
{
    *s = *s * 6364136223846793005ULL + 1442695040888963407ULL;
    return (double)(*s >> 11) / 9007199254740992.0 * 2.0 - 1.0;
}

typedef struct sys_buf {
    sf_dlr s;
    tu_buffer buf;
} sys_buf;

static void sys_alloc(sys_buf *b, int kmax, int qmax)
{
    sf_arena a;
    sf_arena_measure(&a);
    sf_dlr_layout(&a, kmax, qmax, &b->s);
    b->buf = tu_alloc(sf_arena_total(&a), 0);
    sf_arena_init(&a, b->buf.ptr, b->buf.size);
    sf_dlr_layout(&a, kmax, qmax, &b->s);
    ck_assert(!a.exhausted && !a.overflow);
}

/* min |a -+ b| for the unit vectors along a and b: 0 when equal up to sign. */
static double sign_free_distance(const double *a, const double *b, int n)
{
    double dm = 0.0, dp = 0.0, na = sqrt(sf_dot(a, a, n)), nb = sqrt(sf_dot(b, b, n));
    int i;
    for (i = 0; i < n; ++i) {
        dm += (a[i] / na - b[i] / nb) * (a[i] / na - b[i] / nb);
        dp += (a[i] / na + b[i] / nb) * (a[i] / na + b[i] / nb);
    }
    return sqrt(dm < dp ? dm : dp);
}

/* A system with K = D^1/2 Q diag(sigma), Q orthonormal (k x q): G >= 0 with
 * eigenvalues set by 1 - sigma^2; sigma_0 = 1 - gap0 and sigma_1 = 1 - gap1. */
static void random_system(sf_dlr *s, int k, int c, int e, double gap0, double gap1, uint64_t seed)
{
    const int q = c + e;
    double *Q = malloc(sizeof(double) * (size_t)k * q), *src = malloc(sizeof(double) * (size_t)k * q);
    int p, j;
    s->k = k; s->c = c; s->e = e; s->rows = 4 * k; s->u = NULL; s->have_start = 0;
    for (p = 0; p < k; ++p) s->d[p] = 1.0 + 2.0 * fabs(rnd(&seed));
    for (j = 0; j < k * q; ++j) src[j] = rnd(&seed);
    ck_assert_int_eq(sf_planar_orthonormal_columns(Q, k, src, k, k, q), SUBSFM_OK);
    for (j = 0; j < q; ++j) {
        double sig = j == 0 ? 1.0 - gap0 : j == 1 ? 1.0 - gap1 : 0.3 + 0.5 * fabs(rnd(&seed));
        for (p = 0; p < k; ++p) s->K[p + (size_t)j * k] = sqrt(s->d[p]) * Q[p + (size_t)j * k] * sig;
    }
    /* the pi block has unit diagonal: [J, F] with F^T F < I keeps G >= 0 */
    free(Q); free(src);
}

/* Solve a copy with the structured path (inverse iteration or secular) and
 * the dense reference; the two vectors agree to tol. */
static void compare_solvers(sys_buf *b, int secular_only, double tol)
{
    sf_dlr *s = &b->s;
    const int n = s->k + s->e;
    const size_t kq = (size_t)s->k * (s->c + s->e);
    double *K0 = malloc(sizeof(double) * kq), *d0 = malloc(sizeof(double) * s->k);
    double *x = malloc(sizeof(double) * n), *xd = malloc(sizeof(double) * n), dist;
    memcpy(K0, s->K, sizeof(double) * kq);
    memcpy(d0, s->d, sizeof(double) * s->k);
    ck_assert_int_eq(planar_dense_ref_smallest(xd, s), SUBSFM_OK);
    ck_assert(tu_max_abs_diff(K0, s->K, kq) == 0.0); /* the reference leaves K alone */
    s->secular_only = secular_only;
    ck_assert_int_eq(sf_dlr_smallest(x, s), SUBSFM_OK);
    s->secular_only = 0;
    dist = sign_free_distance(x, xd, n);
    if (getenv("DLR_VERBOSE")) fprintf(stderr, "k %d c %d e %d u %d secular %d: distance %g\n", s->k, s->c, s->e, s->u != NULL, secular_only, dist);
    ck_assert_msg(dist < tol, "k %d c %d e %d u %d secular %d: distance %g", s->k, s->c, s->e, s->u != NULL,
                  secular_only, dist);
    if (s->u != NULL) ck_assert(fabs(sf_dot(x, s->u, (size_t)s->k)) < 1e-12);
    memcpy(s->K, K0, sizeof(double) * kq);
    memcpy(s->d, d0, sizeof(double) * s->k); /* a rescue leaves coordinates out of d */
    free(K0); free(d0); free(x); free(xd);
}

START_TEST(smallest_eigenvector_matches_dense)
{
    /* well separated (inverse iteration settles), near-double (it does not:
     * the secular equation), noise-free (a null vector), each with and
     * without the pi block, and the secular equation forced */
    static const double gaps[3][2] = { { 1e-3, 0.2 }, { 1e-4, 1.1e-4 }, { 0.0, 0.1 } };
    sys_buf b;
    int g, e, sec;
    sys_alloc(&b, 60, 33);
    for (g = 0; g < 3; ++g)
        for (e = 0; e <= 3; e += 3)
            for (sec = 0; sec < 2; ++sec) {
                random_system(&b.s, 60, 30, e, gaps[g][0], gaps[g][1], 11 + 7 * g + e);
                compare_solvers(&b, sec, 1e-9);
            }
    tu_free(&b.buf);
}
END_TEST

START_TEST(known_eigenvector_is_left_out)
{
    /* the extra solution of (8): u an exact null vector, the answer the
     * smallest eigenvector in its complement (dense: Householder deflation) */
    sys_buf b;
    double *u = malloc(sizeof(double) * 50), nu = 0.0;
    int p, sec, g;
    sys_alloc(&b, 50, 12);
    for (g = 0; g < 2; ++g)
        for (sec = 0; sec < 2; ++sec) {
            random_system(&b.s, 50, 12, 0, 0.0, g == 0 ? 1e-3 : 0.0, 5 + g);
            /* u = D^-1/2 (first column of Q) spans the null space of sigma_0 = 1 */
            for (p = 0, nu = 0.0; p < 50; ++p) {
                u[p] = b.s.K[p] / b.s.d[p];
                nu += u[p] * u[p];
            }
            for (p = 0; p < 50; ++p) u[p] /= sqrt(nu);
            b.s.u = u;
            compare_solvers(&b, sec, g == 0 ? 1e-9 : 1.0); /* g = 1: a 2-D null space, any vector */
        }
    free(u);
    tu_free(&b.buf);
}
END_TEST

START_TEST(barely_observed_coordinate_is_left_out)
{
    /* G with one coordinate p0 scaled down (S G S, S = I but sqrt(1e-7 / d_p0)
     * at p0: still positive semi-definite) has its smallest eigenvector on
     * e_p0 (eigenvalue <= 1e-7, below the genuine 2e-3): the localised answer
     * that (15) gives at 10^4 points. sf_dlr_smallest leaves p0 out and
     * returns the smallest eigenvector of the other k - 1 coordinates. */
    const int k = 60, c = 30, p0 = 17;
    sys_buf b, r;
    double *x = malloc(sizeof(double) * k), *xr = malloc(sizeof(double) * k), f, big = 0.0;
    int p, j, sec;
    sys_alloc(&b, k, c);
    sys_alloc(&r, k, c);
    for (sec = 0; sec < 2; ++sec) {
        random_system(&b.s, k, c, 0, 1e-3, 0.2, 41);
        f = sqrt(1e-7 / b.s.d[p0]);
        for (j = 0; j < c; ++j) b.s.K[p0 + (size_t)j * k] *= f;
        b.s.d[p0] = 1e-7;
        /* the reference: the k - 1 system without p0, by the dense path */
        r.s.k = k - 1; r.s.c = c; r.s.e = 0; r.s.rows = 4 * k; r.s.u = NULL; r.s.have_start = 0;
        for (p = 0; p < k - 1; ++p) {
            const int q = p < p0 ? p : p + 1;
            r.s.d[p] = b.s.d[q];
            for (j = 0; j < c; ++j) r.s.K[p + (size_t)j * (k - 1)] = b.s.K[q + (size_t)j * k];
        }
        ck_assert_int_eq(planar_dense_ref_smallest(xr, &r.s), SUBSFM_OK);
        ck_assert_int_eq(planar_dense_ref_plain(x, &b.s), SUBSFM_OK);
        ck_assert(x[p0] * x[p0] > 0.99); /* what the plain problem gives */
        compare_solvers(&b, sec, 1e-9);   /* the dense reference's rescue */
        b.s.secular_only = sec;
        ck_assert_int_eq(sf_dlr_smallest(x, &b.s), SUBSFM_OK);
        b.s.secular_only = 0;
        ck_assert(b.s.dropped);
        ck_assert(x[p0] == 0.0);
        memmove(x + p0, x + p0 + 1, sizeof(double) * (size_t)(k - 1 - p0));
        for (p = 0; p < k - 1; ++p)
            if (x[p] * x[p] > big) big = x[p] * x[p];
        ck_assert(big < 0.5);
        ck_assert_msg(sign_free_distance(x, xr, k - 1) < 1e-9, "secular %d: distance %g", sec,
                      sign_free_distance(x, xr, k - 1));
    }
    free(x); free(xr);
    tu_free(&b.buf);
    tu_free(&r.buf);
}
END_TEST

/* A frame of np random points with a random orthonormal W (2np x 5). */
typedef struct frame_buf {
    double *xs, *ys, *w5, *s_full;
    sf_planar_frame f;
} frame_buf;

static void frame_alloc(frame_buf *fb, int np, uint64_t seed)
{
    const int n2 = 2 * np;
    double *src = malloc(sizeof(double) * n2 * 5);
    int i;
    fb->xs = malloc(sizeof(double) * np);
    fb->ys = malloc(sizeof(double) * np);
    fb->w5 = malloc(sizeof(double) * n2 * 5);
    fb->s_full = malloc(sizeof(double) * n2 * 2);
    for (i = 0; i < np; ++i) { fb->xs[i] = rnd(&seed); fb->ys[i] = rnd(&seed); }
    for (i = 0; i < n2 * 5; ++i) src[i] = rnd(&seed);
    for (i = 0; i < n2 * 2; ++i) fb->s_full[i] = rnd(&seed);
    ck_assert_int_eq(sf_planar_orthonormal_columns(fb->w5, n2, src, n2, n2, 5), SUBSFM_OK);
    fb->f.np = np;
    fb->f.xs = fb->xs;
    fb->f.ys = fb->ys;
    fb->f.w5 = fb->w5;
    free(src);
}

static void frame_free(frame_buf *fb) { free(fb->xs); free(fb->ys); free(fb->w5); free(fb->s_full); }

/* out (n x n) += B^T (I - W W^T) B for B (2np x n, ld 2np). */
static void add_projected_gram(double *out, int n, const double *B, const double *w5, int np)
{
    const int n2 = 2 * np;
    double *PB = malloc(sizeof(double) * n2 * n);
    int i, j, c;
    memcpy(PB, B, sizeof(double) * n2 * n);
    for (j = 0; j < n; ++j)
        for (c = 0; c < 5; ++c) {
            double d = sf_dot(w5 + (size_t)c * n2, PB + (size_t)j * n2, n2);
            for (i = 0; i < n2; ++i) PB[i + (size_t)j * n2] -= d * w5[i + (size_t)c * n2];
        }
    for (j = 0; j < n; ++j)
        for (i = 0; i < n; ++i) out[i + (size_t)j * n] += sf_dot(B + (size_t)i * n2, PB + (size_t)j * n2, n2);
    free(PB);
}

/* diag(d) - J J^T (the k x k block of the system). */
static void dense_block(double *G, const sf_dlr *s)
{
    int i, j, c;
    for (j = 0; j < s->k; ++j)
        for (i = 0; i < s->k; ++i) {
            double v = i == j ? s->d[i] : 0.0;
            for (c = 0; c < s->c; ++c) v -= s->K[i + (size_t)c * s->k] * s->K[j + (size_t)c * s->k];
            G[i + (size_t)j * s->k] = v;
        }
}

START_TEST(bases_system_is_the_projected_normal_equations)
{
    enum { np = 15 };
    frame_buf fb;
    sys_buf b;
    double Vs[18], *G = malloc(sizeof(double) * np * np), *Gd = malloc(sizeof(double) * np * np);
    double *B = malloc(sizeof(double) * 2 * np * np);
    uint64_t seed = 3;
    int mv, i, j, p;
    frame_alloc(&fb, np, 9);
    sys_alloc(&b, np, 15);
    for (i = 0; i < 18; ++i) Vs[i] = rnd(&seed);
    for (mv = 1; mv <= 3; ++mv) {
        memset(Gd, 0, sizeof(double) * np * np);
        for (i = 0; i < mv; ++i)
            for (j = 0; j < 2; ++j) {
                const double *v = Vs + 6 * i + 3 * j;
                memset(B, 0, sizeof(double) * 2 * np * np);
                for (p = 0; p < np; ++p) {
                    B[p + (size_t)p * 2 * np] = v[2] * fb.xs[p] - v[0];
                    B[np + p + (size_t)p * 2 * np] = v[2] * fb.ys[p] - v[1];
                }
                add_projected_gram(Gd, np, B, fb.w5, np);
            }
        ck_assert_int_eq(sf_planar_bases_system(&b.s, Vs, mv, &fb.f), SUBSFM_OK);
        ck_assert_int_eq(b.s.c, mv == 1 ? 10 : 15);
        dense_block(G, &b.s);
        ck_assert_msg(tu_max_abs_diff(G, Gd, np * np) < 1e-13, "mv %d: %g", mv, tu_max_abs_diff(G, Gd, np * np));
    }
    free(G); free(Gd); free(B);
    frame_free(&fb);
    tu_free(&b.buf);
}
END_TEST

START_TEST(intersection_system_is_15_rotated)
{
    /* (15): B_0 = [E_x, -E_y, 0], B_1 = [E_x, 0, E_z] over [Y_x; Y_y; Y_z] */
    enum { np = 12, k = 3 * np };
    frame_buf fb;
    sys_buf b;
    double *G = malloc(sizeof(double) * k * k), *Gd = calloc(k * k, sizeof(double));
    double *B = malloc(sizeof(double) * 2 * np * k), rot[2 * np], *Q = calloc(k * k, sizeof(double));
    double *T = malloc(sizeof(double) * k * k);
    int blk, p, i, j, l;
    frame_alloc(&fb, np, 21);
    fb.xs[3] = 0.0; /* a point on the y axis: an unrotated block */
    sys_alloc(&b, k, 10);
    for (blk = 0; blk < 2; ++blk) {
        memset(B, 0, sizeof(double) * 2 * np * k);
        for (p = 0; p < np; ++p) {
            B[p + (size_t)p * 2 * np] = 1.0; /* E_x */
            if (blk == 0) {
                B[np + p + (size_t)(np + p) * 2 * np] = -1.0; /* -E_y */
            } else {
                B[p + (size_t)(2 * np + p) * 2 * np] = fb.xs[p]; /* E_z */
                B[np + p + (size_t)(2 * np + p) * 2 * np] = fb.ys[p];
            }
        }
        add_projected_gram(Gd, k, B, fb.w5, np);
    }
    sf_planar_intersection_system(&b.s, rot, &fb.f);
    dense_block(G, &b.s);
    /* G_rotated = Q^T G Q with Q the per-point rotation: G = Q G_rotated Q^T */
    for (p = 0; p < np; ++p) {
        const double cs = rot[p], sn = rot[np + p];
        Q[p + (size_t)p * k] = cs; Q[p + (size_t)(2 * np + p) * k] = sn;
        Q[2 * np + p + (size_t)p * k] = -sn; Q[2 * np + p + (size_t)(2 * np + p) * k] = cs;
        Q[np + p + (size_t)(np + p) * k] = 1.0;
    }
    for (j = 0; j < k; ++j)
        for (i = 0; i < k; ++i) {
            double v = 0.0;
            for (l = 0; l < k; ++l) v += G[i + (size_t)l * k] * Q[j + (size_t)l * k];
            T[i + (size_t)j * k] = v; /* G_rot Q^T */
        }
    for (j = 0; j < k; ++j)
        for (i = 0; i < k; ++i) {
            double v = 0.0;
            for (l = 0; l < k; ++l) v += Q[i + (size_t)l * k] * T[l + (size_t)j * k];
            G[i + (size_t)j * k] = v;
        }
    ck_assert_msg(tu_max_abs_diff(G, Gd, k * k) < 1e-13, "%g", tu_max_abs_diff(G, Gd, k * k));
    /* and the rotated start is the vector of ones */
    memcpy(T, b.s.start, sizeof(double) * k);
    sf_planar_intersection_unrotate(T, rot, np);
    for (i = 0; i < k; ++i) ck_assert(fabs(T[i] - 1.0 / sqrt((double)k)) < 1e-15);
    free(G); free(Gd); free(B); free(Q); free(T);
    frame_free(&fb);
    tu_free(&b.buf);
}
END_TEST

START_TEST(normal_system_is_13)
{
    /* (13): [sum_w E_w^T M E_w, -s_w E_w^T bt; ., I] */
    enum { np = 14 };
    static const double sgn[3] = { 1.0, 1.0, -1.0 };
    frame_buf fb;
    sys_buf b;
    double *G = malloc(sizeof(double) * np * np), *Gd = calloc(np * np, sizeof(double));
    double *B = malloc(sizeof(double) * 2 * np * np), bt[2 * np], nb = 0.0;
    uint64_t seed = 8;
    int w, p;
    frame_alloc(&fb, np, 33);
    sys_alloc(&b, np, 18);
    for (p = 0; p < 2 * np; ++p) { bt[p] = rnd(&seed); nb += bt[p] * bt[p]; }
    for (p = 0; p < 2 * np; ++p) bt[p] /= sqrt(nb);
    sf_planar_normal_system(&b.s, bt, &fb.f);
    ck_assert_int_eq(b.s.e, 3);
    for (w = 0; w < 3; ++w) {
        memset(B, 0, sizeof(double) * 2 * np * np);
        for (p = 0; p < np; ++p) {
            B[p + (size_t)p * 2 * np] = w == 0 ? 1.0 : w == 1 ? 0.0 : fb.xs[p];
            B[np + p + (size_t)p * 2 * np] = w == 0 ? 0.0 : w == 1 ? 1.0 : fb.ys[p];
        }
        add_projected_gram(Gd, np, B, fb.w5, np);
        for (p = 0; p < np; ++p) {
            double f = -sgn[w] * (B[p + (size_t)p * 2 * np] * bt[p] + B[np + p + (size_t)p * 2 * np] * bt[np + p]);
            ck_assert(fabs(b.s.K[p + (size_t)(15 + w) * np] - f) < 1e-15);
        }
    }
    dense_block(G, &b.s);
    ck_assert_msg(tu_max_abs_diff(G, Gd, np * np) < 1e-13, "%g", tu_max_abs_diff(G, Gd, np * np));
    compare_solvers(&b, 0, 1e-9);
    compare_solvers(&b, 1, 1e-9);
    free(G); free(Gd); free(B);
    frame_free(&fb);
    tu_free(&b.buf);
}
END_TEST

START_TEST(b_system_accumulates_ten_columns_per_b)
{
    enum { np = 16 };
    frame_buf fb;
    sys_buf b;
    double a1[3] = { 1, 0, 0 }, a2[3] = { 0, 1, 0 }, bz[3] = { 0, 0, 1 }, *buf = malloc(sizeof(double) * 12 * np);
    int i;
    frame_alloc(&fb, np, 41);
    sys_alloc(&b, np, 30);
    sf_planar_b_system_start(&b.s, np);
    for (i = 0; i < 3; ++i)
        ck_assert_int_eq(sf_planar_b_system_add(&b.s, a1, a2, bz, fb.s_full, &fb.f, buf), SUBSFM_OK);
    ck_assert_int_eq(b.s.c, 30);
    ck_assert_int_eq(b.s.rows, 6 * (np - 3));
    /* a fourth b does not fit the 30 columns reserved */
    ck_assert_int_eq(sf_planar_b_system_add(&b.s, a1, a2, bz, fb.s_full, &fb.f, buf), SUBSFM_ERR_INTERNAL);
    compare_solvers(&b, 0, 1e-9);
    compare_solvers(&b, 1, 1e-9);
    free(buf);
    frame_free(&fb);
    tu_free(&b.buf);
}
END_TEST

START_TEST(degenerate_systems_are_reported)
{
    sys_buf b;
    double x[23];
    sys_alloc(&b, 20, 13);
    random_system(&b.s, 20, 10, 3, 1e-3, 0.2, 1);
    b.s.rows = 20; /* 23 unknowns need 22 rows */
    ck_assert_int_eq(sf_dlr_smallest(x, &b.s), SUBSFM_ERR_DEGENERATE);
    random_system(&b.s, 20, 10, 0, 1e-3, 0.2, 1);
    memset(b.s.d, 0, sizeof(double) * 20);
    memset(b.s.K, 0, sizeof(double) * 20 * 10);
    ck_assert_int_eq(sf_dlr_smallest(x, &b.s), SUBSFM_ERR_DEGENERATE); /* G = 0 */
    random_system(&b.s, 20, 10, 0, 1e-3, 0.2, 1);
    b.s.d[4] = NAN;
    ck_assert_int_eq(sf_dlr_smallest(x, &b.s), SUBSFM_ERR_DEGENERATE);
    random_system(&b.s, 20, 10, 0, 1e-3, 0.2, 1);
    b.s.c = 14; /* more columns than reserved */
    ck_assert_int_eq(sf_dlr_smallest(x, &b.s), SUBSFM_ERR_INTERNAL);
    tu_free(&b.buf);
}
END_TEST


/* ---- the planar steps on a grid of scenes: structured against dense ------------------ */

#include "smallbase/sb_internal.h"

/* A planar window reduced to what a step sees (paper 000 Table 1 depths and
 * field of view): D = Phi(z) T + noise (2np x n), its rotational flow projected
 * out, and S_full = the two leading left singular vectors times the singular
 * values. */
typedef struct step_scene {
    int np, n;
    double *xs, *ys, *qr, *q1, qtau[3], *S_full, normal[3];
} step_scene;

static void step_scene_make(step_scene *sc, int np, double tau, double noise, uint64_t seed)
{
    const int n = 7, n2 = 2 * np;
    double *D = malloc(sizeof(double) * n2 * n), *U = malloc(sizeof(double) * n2 * n), sv[7], vt[49];
    double *z = malloc(sizeof(double) * np), T[21], e1[3], e2[3], t[3], zmin = 1.0, tmax = 0.0, work[4096];
    double *big = malloc(sizeof(double) * 64 * n2);
    sf_rng r;
    int p, i, k;
    sf_rng_seed(&r, seed);
    sc->np = np;
    sc->n = n;
    sc->xs = malloc(sizeof(double) * np);
    sc->ys = malloc(sizeof(double) * np);
    sc->qr = malloc(sizeof(double) * 3 * n2);
    sc->q1 = malloc(sizeof(double) * 3 * n2);
    sc->S_full = malloc(sizeof(double) * 2 * n2);
    for (p = 0; p < np; ++p) {
        double Z = sf_rng_uniform_in(&r, 100.0, 400.0);
        sc->xs[p] = sf_rng_uniform_in(&r, -1.0, 1.0);
        sc->ys[p] = sf_rng_uniform_in(&r, -1.0, 1.0);
        z[p] = 1.0 / Z;
        if (p == 0 || Z < zmin) zmin = Z;
    }
    sf_rng_unit_vector3(&r, sc->normal);
    sf_rng_unit_vector3(&r, t);
    sf_cross3(e1, sc->normal, t);
    for (k = 0, tmax = sf_norm3(e1); k < 3; ++k) e1[k] /= tmax;
    sf_cross3(e2, sc->normal, e1);
    tmax = 0.0;
    for (i = 0; i < n; ++i) {
        double c1 = sf_rng_normal(&r), c2 = sf_rng_normal(&r);
        for (k = 0; k < 3; ++k) T[3 * i + k] = c1 * e1[k] + c2 * e2[k];
        if (sf_norm3(T + 3 * i) > tmax) tmax = sf_norm3(T + 3 * i);
    }
    for (i = 0; i < 3 * n; ++i) T[i] *= tau * zmin / tmax; /* the largest baseline tau Z_min */
    for (i = 0; i < n; ++i)
        for (p = 0; p < np; ++p) {
            D[p + i * n2] = (-T[3 * i] + sc->xs[p] * T[3 * i + 2]) * z[p] + noise * sf_rng_normal(&r) / 500.0;
            D[np + p + i * n2] = (-T[3 * i + 1] + sc->ys[p] * T[3 * i + 2]) * z[p] + noise * sf_rng_normal(&r) / 500.0;
        }
    ck_assert_int_eq(sf_sb_annihilator_factor(sc->qr, sc->qtau, sc->q1, sc->xs, sc->ys, np, big, 64 * n2), SUBSFM_OK);
    sf_sb_project_rotation_out(D, n, sc->q1, np);
    ck_assert_int_eq(sf_svd('S', 'S', n2, n, D, n2, sv, U, n2, vt, n, work, 4096), SUBSFM_OK);
    for (i = 0; i < 2; ++i)
        for (p = 0; p < n2; ++p) sc->S_full[p + i * n2] = U[p + i * n2] * sv[i];
    free(D); free(U); free(z); free(big);
}

static void step_scene_free(step_scene *sc) { free(sc->xs); free(sc->ys); free(sc->qr); free(sc->q1); free(sc->S_full); }

/* One planar step (fresh state, same seed) with the given solver. */
static subsfm_status planar_step_with(double *z, double A[6], double nrm[3], const step_scene *sc, int method,
                                      sf_dlr_solver solver)
{
    sf_planar_params prm;
    sf_planar_state st;
    sf_planar_ws ws;
    sf_arena a;
    tu_buffer buf;
    subsfm_status status;
    prm.method = method;
    prm.m = 3;
    prm.axis = -1;
    prm.alpha = 37.0 * 3.14159265358979323846 / 180.0;
    memcpy(prm.known_normal, sc->normal, sizeof prm.known_normal);
    sf_arena_measure(&a);
    sf_planar_layout(&a, sc->np, method, 3, &ws);
    buf = tu_alloc(sf_arena_total(&a), 0);
    sf_arena_init(&a, buf.ptr, buf.size);
    sf_planar_layout(&a, sc->np, method, 3, &ws);
    ck_assert(!a.exhausted);
    ws.solve = solver;
    sf_planar_state_init(&st, 5);
    status = sf_planar_solve_system(z, A, nrm, sc->xs, sc->ys, sc->np, sc->qr, sc->qtau, sc->S_full, &prm, &st, &ws);
    tu_free(&buf);
    return status;
}

START_TEST(planar_steps_match_the_dense_path_on_a_grid)
{
    /* every method x np 12, 40 x tau 0.1, 0.3 x noise 0, 0.5, 2 px x 3 seeds:
     * z, A and the normal of the structured systems equal the dense path's to 1e-9 */
    static const int nps[3] = { 12, 40, 80 }; /* 80: above DLR_DENSE_MAX, the Woodbury path */
    static const double taus[2] = { 0.1, 0.3 }, noises[3] = { 0.0, 0.5, 2.0 };
    double worst = 0.0;
    int method, ni, ti, wi, seed, count = 0;
    for (method = SF_PLANAR_SINGLE_B; method <= SF_PLANAR_KNOWN_NORMAL; ++method)
        for (ni = 0; ni < 3; ++ni)
            for (ti = 0; ti < 2; ++ti)
                for (wi = 0; wi < 3; ++wi)
                    for (seed = 1; seed <= 3; ++seed) {
                        const int np = nps[ni];
                        step_scene sc;
                        double *z = malloc(sizeof(double) * np), *zd = malloc(sizeof(double) * np);
                        double A[6], Ad[6], n[3], nd[3], d;
                        subsfm_status s1, s2;
                        step_scene_make(&sc, np, taus[ti], noises[wi], 100 * (uint64_t)seed + 7 * ni + ti);
                        s1 = planar_step_with(z, A, n, &sc, method, NULL);
                        s2 = planar_step_with(zd, Ad, nd, &sc, method, planar_dense_ref_smallest);
                        ck_assert_int_eq(s1, s2);
                        if (s1 == SUBSFM_OK) {
                            /* z is unit: relative to its typical entry 1 / sqrt(np) */
                            d = fmax(tu_max_abs_diff(z, zd, np) * sqrt((double)np),
                                     fmax(tu_max_abs_diff(A, Ad, 6) / (fabs(Ad[0]) + fabs(Ad[1]) + fabs(Ad[2]) + fabs(Ad[3]) +
                                                                       fabs(Ad[4]) + fabs(Ad[5])),
                                          tu_max_abs_diff(n, nd, 3)));
                            ck_assert_msg(d < 1e-9, "method %d np %d tau %g noise %g seed %d: %g", method, np,
                                          taus[ti], noises[wi], seed, d);
                            if (d > worst) worst = d;
                            ++count;
                        }
                        free(z); free(zd);
                        step_scene_free(&sc);
                    }
    if (getenv("DLR_VERBOSE")) fprintf(stderr, "grid: %d steps, largest difference %g\n", count, worst);
    ck_assert_int_ge(count, 5 * 3 * 2 * 3 * 3 - 10);
}
END_TEST

static Suite *structured_suite(void)
{
    Suite *s = suite_create("smallbase-planar-structured");
    TCase *tc = tcase_create("systems");
    tcase_add_test(tc, smallest_eigenvector_matches_dense);
    tcase_add_test(tc, known_eigenvector_is_left_out);
    tcase_add_test(tc, barely_observed_coordinate_is_left_out);
    tcase_add_test(tc, bases_system_is_the_projected_normal_equations);
    tcase_add_test(tc, intersection_system_is_15_rotated);
    tcase_add_test(tc, normal_system_is_13);
    tcase_add_test(tc, b_system_accumulates_ten_columns_per_b);
    tcase_add_test(tc, degenerate_systems_are_reported);
    suite_add_tcase(s, tc);
    tc = tcase_create("steps");
    tcase_set_timeout(tc, 120);
    tcase_add_test(tc, planar_steps_match_the_dense_path_on_a_grid);
    suite_add_tcase(s, tc);
    return s;
}

int main(void) { return tu_run_suite(structured_suite()); }
