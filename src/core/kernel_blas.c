/* kernel_blas.c - matrix products in a fixed order (kernels.h): each entry
 * of C is alpha times the sum over the inner index, taken in increasing
 * order, plus beta times C, whatever the sizes, so no result depends on a
 * BLAS build or its threads. The work is done in 4 x 4 blocks of C held in
 * registers (16 independent sums, 8 loads per 16 multiply-adds); the
 * strides of op(A) and op(B) are constants at each call, so the compiler
 * specialises the block for each transposition. */
#include "kernels.h"

/* op(X)(r, c) = x[r * sr + c * sc] */
typedef struct strided { const double *x; size_t sr, sc; } strided;

static double at(strided s, int r, int c) { return s.x[(size_t)r * s.sr + (size_t)c * s.sc]; }

/* C(i, j) := alpha sum_l A(i, l) B(l, j) + beta C(i, j); beta = 0 ignores C. */
static inline void store(double *c, double alpha, double sum, double beta)
{
    *c = alpha * sum + (beta == 0.0 ? 0.0 : beta * *c);
}

/* Which entries of C a product writes: all, the lower triangle only (syrk),
 * or, for C = A A^T or A^T A (op(B) = op(A)^T, a symmetric product), each sum
 * of the lower triangle into both (i, j) and (j, i): the sums over l of
 * a_il a_jl and a_jl a_il are the same bits, so that is the full product at
 * half the cost. */
enum { ALL = 0, LOWER = 1, MIRROR = 2 };

/* C(i, j) and, with MIRROR, C(j, i) from one sum. */
static inline void put(double *c, int ldc, int i, int j, double alpha, double sum, double beta, int mode)
{
    store(c + (size_t)i + (size_t)j * ldc, alpha, sum, beta);
    if (mode == MIRROR && i != j) store(c + (size_t)j + (size_t)i * ldc, alpha, sum, beta);
}

/* The 4 x 4 block of sums at (i, j) into C as put() writes each entry (with
 * LOWER or MIRROR those on and below the diagonal); with beta = 0 each value
 * alpha s + 0 is formed once for both of its MIRROR places (store's bits). */
static void put_block(double *c, int ldc, int i, int j, double alpha, const double sum[16], double beta, int mode)
{
    const int full = mode == ALL || i >= j + 3; /* every entry on or below the diagonal */
    int r, q;
    if (beta != 0.0) {
        for (q = 0; q < 4; ++q)
            for (r = 0; r < 4; ++r)
                if (full || i + r >= j + q) put(c, ldc, i + r, j + q, alpha, sum[4 * q + r], beta, mode);
        return;
    }
    for (q = 0; q < 4; ++q) {
        double *cq = c + (size_t)(j + q) * ldc + i;
        for (r = 0; r < 4; ++r) {
            if (full || i + r >= j + q) {
                const double v = alpha * sum[4 * q + r] + 0.0;
                cq[r] = v;
                if (mode == MIRROR && i + r != j + q) c[(size_t)(j + q) + (size_t)(i + r) * ldc] = v;
            }
        }
    }
}

/* block4 for op(A) with unit row stride and op(B) with unit column stride
 * (A B^T, A A^T: the Schur complement's product), with the strides fixed at
 * compile time so that the pairs of rows map onto vector registers. The same
 * sums in the same order as block4. */
static void block4_nt(const double *a, size_t lda, const double *b, size_t ldb, int k, double sum[16])
{
    double s00 = 0, s10 = 0, s20 = 0, s30 = 0, s01 = 0, s11 = 0, s21 = 0, s31 = 0;
    double s02 = 0, s12 = 0, s22 = 0, s32 = 0, s03 = 0, s13 = 0, s23 = 0, s33 = 0;
    int l;
    for (l = 0; l < k; ++l, a += lda, b += ldb) {
        const double a0 = a[0], a1 = a[1], a2 = a[2], a3 = a[3];
        const double b0 = b[0], b1 = b[1], b2 = b[2], b3 = b[3];
        s00 += a0 * b0; s10 += a1 * b0; s20 += a2 * b0; s30 += a3 * b0;
        s01 += a0 * b1; s11 += a1 * b1; s21 += a2 * b1; s31 += a3 * b1;
        s02 += a0 * b2; s12 += a1 * b2; s22 += a2 * b2; s32 += a3 * b2;
        s03 += a0 * b3; s13 += a1 * b3; s23 += a2 * b3; s33 += a3 * b3;
    }
    sum[0] = s00; sum[1] = s10; sum[2] = s20; sum[3] = s30;
    sum[4] = s01; sum[5] = s11; sum[6] = s21; sum[7] = s31;
    sum[8] = s02; sum[9] = s12; sum[10] = s22; sum[11] = s32;
    sum[12] = s03; sum[13] = s13; sum[14] = s23; sum[15] = s33;
}

#if defined(__GNUC__) && (defined(__SSE2__) || defined(__aarch64__))
/* block4 for op(A) with unit column stride and op(B) with unit row stride
 * (A^T B with both stored column-major, A^T A: the Gram matrices of the
 * structured refit and the capacitances), two entries of a row of the block
 * per GCC two-lane vector (SSE2, NEON): lane q of s_r holds the sum of
 * a_r(l) b_q(l) over l in increasing order, the products and the order of
 * block4's scalar sums, so the same bits in about two thirds of the
 * instructions (the pairs of b's are built once per l for four rows). */
typedef double sf_v2d __attribute__((vector_size(16)));

static void block4_tn(const double *a, size_t lda, const double *b, size_t ldb, int k, double sum[16])
{
    const double *a0 = a, *a1 = a + lda, *a2 = a1 + lda, *a3 = a2 + lda;
    const double *b0 = b, *b1 = b + ldb, *b2 = b1 + ldb, *b3 = b2 + ldb;
    sf_v2d s0l = { 0, 0 }, s0h = { 0, 0 }, s1l = { 0, 0 }, s1h = { 0, 0 };
    sf_v2d s2l = { 0, 0 }, s2h = { 0, 0 }, s3l = { 0, 0 }, s3h = { 0, 0 };
    int l;
    for (l = 0; l < k; ++l) {
        const sf_v2d bl = { b0[l], b1[l] }, bh = { b2[l], b3[l] };
        const sf_v2d x0 = { a0[l], a0[l] }, x1 = { a1[l], a1[l] }, x2 = { a2[l], a2[l] }, x3 = { a3[l], a3[l] };
        s0l += x0 * bl; s0h += x0 * bh;
        s1l += x1 * bl; s1h += x1 * bh;
        s2l += x2 * bl; s2h += x2 * bh;
        s3l += x3 * bl; s3h += x3 * bh;
    }
    sum[0] = s0l[0]; sum[1] = s1l[0]; sum[2] = s2l[0]; sum[3] = s3l[0];
    sum[4] = s0l[1]; sum[5] = s1l[1]; sum[6] = s2l[1]; sum[7] = s3l[1];
    sum[8] = s0h[0]; sum[9] = s1h[0]; sum[10] = s2h[0]; sum[11] = s3h[0];
    sum[12] = s0h[1]; sum[13] = s1h[1]; sum[14] = s2h[1]; sum[15] = s3h[1];
}
#define SF_HAVE_BLOCK4_TN 1
#endif

/* The 4 x 4 block of C at (i, j), with mode LOWER or MIRROR only its entries
 * on and below the diagonal. Sixteen named sums: an array would live in memory. */
static void block4(strided A, strided B, int i, int j, int k, double alpha, double beta, double *c,
                   int ldc, int mode)
{
    double s00 = 0, s10 = 0, s20 = 0, s30 = 0, s01 = 0, s11 = 0, s21 = 0, s31 = 0;
    double s02 = 0, s12 = 0, s22 = 0, s32 = 0, s03 = 0, s13 = 0, s23 = 0, s33 = 0;
    const double *a = A.x + (size_t)i * A.sr, *b = B.x + (size_t)j * B.sc;
    const size_t ar = A.sr, bc = B.sc;
    double sum[16];
    int l, done = 0; /* done: the sums are in */
    if (ar == 1 && bc == 1) {
        block4_nt(a, A.sc, b, B.sr, k, sum);
        done = 1;
    }
#ifdef SF_HAVE_BLOCK4_TN
    if (!done && A.sc == 1 && B.sr == 1) {
        block4_tn(a, ar, b, bc, k, sum);
        done = 1;
    }
#endif
    for (l = 0; l < k && !done; ++l, a += A.sc, b += B.sr) {
        const double a0 = a[0], a1 = a[ar], a2 = a[2 * ar], a3 = a[3 * ar];
        const double b0 = b[0], b1 = b[bc], b2 = b[2 * bc], b3 = b[3 * bc];
        s00 += a0 * b0; s10 += a1 * b0; s20 += a2 * b0; s30 += a3 * b0;
        s01 += a0 * b1; s11 += a1 * b1; s21 += a2 * b1; s31 += a3 * b1;
        s02 += a0 * b2; s12 += a1 * b2; s22 += a2 * b2; s32 += a3 * b2;
        s03 += a0 * b3; s13 += a1 * b3; s23 += a2 * b3; s33 += a3 * b3;
    }
    if (!done) {
        sum[0] = s00; sum[1] = s10; sum[2] = s20; sum[3] = s30;
        sum[4] = s01; sum[5] = s11; sum[6] = s21; sum[7] = s31;
        sum[8] = s02; sum[9] = s12; sum[10] = s22; sum[11] = s32;
        sum[12] = s03; sum[13] = s13; sum[14] = s23; sum[15] = s33;
    }
    put_block(c, ldc, i, j, alpha, sum, beta, mode);
}

static void entry(strided A, strided B, int i, int j, int k, double alpha, double beta, double *c, int ldc,
                  int mode)
{
    double s = 0.0;
    int l;
    for (l = 0; l < k; ++l) s += at(A, i, l) * at(B, l, j);
    put(c, ldc, i, j, alpha, s, beta, mode);
}

/* C(i + r di, j + r dj) for r = 0..3, (di, dj) = (0, 1) or (1, 0): a row
 * below the 4 x 4 blocks or a column right of them, four sums sharing the
 * loads of op(A)'s row i or op(B)'s column j, each in the order of entry(). */
static void strip4(strided A, strided B, int i, int j, int di, int dj, int k, double alpha, double beta,
                   double *c, int ldc, int mode)
{
    double s[4], s0 = 0.0, s1 = 0.0, s2 = 0.0, s3 = 0.0;
    int l, r;
    for (l = 0; l < k; ++l) {
        s0 += at(A, i, l) * at(B, l, j);
        s1 += at(A, i + di, l) * at(B, l, j + dj);
        s2 += at(A, i + 2 * di, l) * at(B, l, j + 2 * dj);
        s3 += at(A, i + 3 * di, l) * at(B, l, j + 3 * dj);
    }
    s[0] = s0; s[1] = s1; s[2] = s2; s[3] = s3;
    for (r = 0; r < 4; ++r)
        if (mode == ALL || i + r * di >= j + r * dj) put(c, ldc, i + r * di, j + r * dj, alpha, s[r], beta, mode);
}

/* C (m x n) := alpha A B + beta C over the strided operands; with LOWER or
 * MIRROR (m = n) the blocks on and below the diagonal. The rows and columns
 * left over by the 4 x 4 blocks go four sums at a time (strip4). */
static void product(strided A, strided B, int m, int n, int k, double alpha, double beta, double *c, int ldc,
                    int mode)
{
    int i, j;
    for (j = 0; j + 4 <= n; j += 4) {
        for (i = mode == ALL ? 0 : j; i + 4 <= m; i += 4) block4(A, B, i, j, k, alpha, beta, c, ldc, mode);
        for (; i < m; ++i) strip4(A, B, i, j, 0, 1, k, alpha, beta, c, ldc, mode);
    }
    for (; j < n; ++j) {
        for (i = mode == ALL ? 0 : j; i + 4 <= m; i += 4) strip4(A, B, i, j, 1, 0, k, alpha, beta, c, ldc, mode);
        for (; i < m; ++i) entry(A, B, i, j, k, alpha, beta, c, ldc, mode);
    }
}

void sf_kernel_gemm(int transa, int transb, int m, int n, int k, double alpha, const double *a, int lda,
                    const double *b, int ldb, double beta, double *c, int ldc)
{
    const strided An = { a, 1, (size_t)lda }, At = { a, (size_t)lda, 1 };
    const strided Bn = { b, 1, (size_t)ldb }, Bt = { b, (size_t)ldb, 1 };
    const int symmetric = a == b && lda == ldb && transa != transb && m == n;
    const int mode = symmetric ? MIRROR : ALL;
    if (m <= 0 || n <= 0) return;
    if (!transa && !transb) product(An, Bn, m, n, k, alpha, beta, c, ldc, ALL);
    else if (!transa) product(An, Bt, m, n, k, alpha, beta, c, ldc, mode);
    else if (!transb) product(At, Bn, m, n, k, alpha, beta, c, ldc, mode);
    else product(At, Bt, m, n, k, alpha, beta, c, ldc, ALL);
}

void sf_kernel_syrk_lower(int trans, int n, int k, double alpha, const double *a, int lda, double beta,
                          double *c, int ldc)
{
    /* op(A) op(A)^T: trans gives op(A) = A^T (A k x n) */
    const strided An = { a, 1, (size_t)lda }, At = { a, (size_t)lda, 1 };
    if (n <= 0) return;
    if (trans) product(At, An, n, n, k, alpha, beta, c, ldc, LOWER);
    else product(An, At, n, n, k, alpha, beta, c, ldc, LOWER);
}

void sf_kernel_dots(double *y, int q, int k, const double *a, size_t lda, const double *t)
{
    int j, p;
    for (j = 0; j + 4 <= q; j += 4) {
        const double *a0 = a + (size_t)j * lda, *a1 = a0 + lda, *a2 = a1 + lda, *a3 = a2 + lda;
        double s0 = 0.0, s1 = 0.0, s2 = 0.0, s3 = 0.0;
        for (p = 0; p < k; ++p) {
            const double tp = t[p];
            s0 += a0[p] * tp; s1 += a1[p] * tp; s2 += a2[p] * tp; s3 += a3[p] * tp;
        }
        y[j] = s0; y[j + 1] = s1; y[j + 2] = s2; y[j + 3] = s3;
    }
    for (; j < q; ++j) {
        const double *aj = a + (size_t)j * lda;
        double s0 = 0.0;
        for (p = 0; p < k; ++p) s0 += aj[p] * t[p];
        y[j] = s0;
    }
}

void sf_kernel_add_columns(double *t, int k, int q, const double *a, size_t lda, const double *y)
{
    int j, p;
    for (j = 0; j + 4 <= q; j += 4) {
        const double *a0 = a + (size_t)j * lda, *a1 = a0 + lda, *a2 = a1 + lda, *a3 = a2 + lda;
        const double y0 = y[j], y1 = y[j + 1], y2 = y[j + 2], y3 = y[j + 3];
        for (p = 0; p < k; ++p) {
            double tp = t[p];
            tp += a0[p] * y0; tp += a1[p] * y1; tp += a2[p] * y2; tp += a3[p] * y3;
            t[p] = tp;
        }
    }
    for (; j < q; ++j) {
        const double *aj = a + (size_t)j * lda, yj = y[j];
        for (p = 0; p < k; ++p) t[p] += aj[p] * yj;
    }
}
