/*
 * bench_kernels.c - the library's own dense kernels (src/core/kernels.h)
 * against the LAPACK / CBLAS routines they replace, at the shapes the solvers
 * use (the shapes are those a trace of tests/determinism/solve_digest.c
 * records). One call per run of the program body, so that instruction
 * counts can be taken with callgrind:
 *
 *   bench_kernels CASE own|lapack REPS
 *
 * bench/kernels.sh runs every case under valgrind --tool=callgrind with
 * REPS = 1 and 3 and prints the instructions of one call (the difference
 * over 2), own against LAPACK; docs/determinism.md holds the table.
 */
#include <lapacke.h>
#include <cblas.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "core/kernels.h"

typedef struct shape { const char *name; char kind; int m, n, k; } shape;

static const shape cases[] = {
    { "eig 12", 'e', 12, 12, 0 },          /* projective depth update, per image and iteration */
    { "eig 16", 'e', 16, 16, 0 },          /* proj_euclidean_fit */
    { "eig 300", 'e', 300, 300, 0 },       /* dual form, n = 300 */
    { "gemm TN 12x12x2000", 't', 12, 12, 2000 }, /* G^T G: the symmetric product */
    { "gemm NT 173x173x600", 'n', 173, 173, 600 }, /* Schur complement, refine 30 x 200 */
    { "gemm NT 300x300x30", 'n', 300, 300, 30 },   /* dual form */
    { "syrk T 20x2000", 's', 20, 20, 2000 },
    { "svd S 2000x60", 'v', 2000, 60, 0 }, /* projective stack, 20 x 2000 */
    { "svd S 400x36", 'v', 400, 36, 0 },
    { "svd S 600x120", 'v', 600, 120, 0 },
    { "svd NA 2000x9", 'a', 2000, 9, 0 },  /* linear translation direction */
    { "chol 173", 'c', 173, 173, 0 },
    { "chol 593", 'c', 593, 593, 0 },      /* reduced camera system, 100 frames */
    { "qr_apply LT 800x6x3", 'q', 800, 6, 3 },
};

static double *filled(size_t count, unsigned seed)
{
    double *a = malloc(sizeof(double) * (count ? count : 1));
    size_t i;
    unsigned long long s = seed * 2654435761ULL + 1;
    if (!a) exit(2);
    for (i = 0; i < count; ++i) {
        s = s * 6364136223846793005ULL + 1442695040888963407ULL;
        a[i] = (double)(s >> 11) / 9007199254740992.0 - 0.5;
    }
    return a;
}

/* Symmetric positive definite n x n: B B^T + n I. */
static double *spd(int n)
{
    double *b = filled((size_t)n * n, 3), *a = calloc((size_t)n * n, sizeof(double));
    int j;
    cblas_dsyrk(CblasColMajor, CblasLower, CblasNoTrans, n, n, 1.0, b, n, 0.0, a, n);
    for (j = 0; j < n; ++j) a[j + (size_t)j * n] += n;
    free(b);
    return a;
}

static void run(const shape *c, int own, int reps)
{
    const int m = c->m, n = c->n, k = c->k;
    size_t big = (size_t)m * n + (size_t)m * k + (size_t)n * k + 16;
    double *a0 = c->kind == 'c' ? spd(n) : filled(big, 1), *b = filled(big, 2), *a = malloc(sizeof(double) * big);
    double *out = calloc(big + (size_t)m * m, sizeof(double)), *s = calloc((size_t)m + n, sizeof(double));
    double *work = malloc(sizeof(double) * (200000 + 4 * big)), q;
    int r, j, i;
    if (c->kind == 'e') /* symmetric */
        for (j = 0; j < n; ++j)
            for (i = 0; i < j; ++i) a0[j + (size_t)i * n] = a0[i + (size_t)j * n];
    for (r = 0; r < reps; ++r) {
        memcpy(a, a0, sizeof(double) * big);
        switch (c->kind) {
        case 'e':
            if (own) sf_kernel_sym_eig(1, n, a, n, s, work);
            else LAPACKE_dsyev_work(LAPACK_COL_MAJOR, 'V', 'U', n, a, n, s, work, 200000);
            break;
        case 't':
            if (own) sf_kernel_gemm(1, 0, m, n, k, 1.0, a, k, a, k, 0.0, out, m);
            else cblas_dgemm(CblasColMajor, CblasTrans, CblasNoTrans, m, n, k, 1.0, a, k, a, k, 0.0, out, m);
            break;
        case 'n':
            if (own) sf_kernel_gemm(0, 1, m, n, k, -1.0, a, m, a, m, 1.0, out, m);
            else cblas_dgemm(CblasColMajor, CblasNoTrans, CblasTrans, m, n, k, -1.0, a, m, a, m, 1.0, out, m);
            break;
        case 's':
            if (own) sf_kernel_syrk_lower(1, n, k, 1.0, a, k, 0.0, out, n);
            else cblas_dsyrk(CblasColMajor, CblasLower, CblasTrans, n, k, 1.0, a, k, 0.0, out, n);
            break;
        case 'v':
            if (own) sf_kernel_svd(1, 0, m, n, a, m, s, out, m, NULL, 1, work);
            else LAPACKE_dgesvd_work(LAPACK_COL_MAJOR, 'S', 'N', m, n, a, m, s, out, m, &q, 1, work, 200000);
            break;
        case 'a':
            if (own) sf_kernel_svd(0, 1, m, n, a, m, s, NULL, 1, out, n, work);
            else LAPACKE_dgesvd_work(LAPACK_COL_MAJOR, 'N', 'A', m, n, a, m, s, &q, 1, out, n, work, 200000);
            break;
        case 'c':
            if (own) { /* the library's left-looking loop is in linalg.c: call it there */
                extern subsfm_status sf_cholesky(int, double *, int);
                sf_cholesky(n, a, n);
            } else
                LAPACKE_dpotrf_work(LAPACK_COL_MAJOR, 'L', n, a, n);
            break;
        case 'q':
            memcpy(out, b, sizeof(double) * (size_t)m * n);
            if (own) sf_kernel_qr_apply(1, 1, m, n, k, a, m, b + (size_t)m * n, out, m);
            else LAPACKE_dormqr_work(LAPACK_COL_MAJOR, 'L', 'T', m, n, k, a, m, b + (size_t)m * n, out, m, work, 200000);
            break;
        }
    }
    free(a0); free(a); free(b); free(out); free(s); free(work);
}

int main(int argc, char **argv)
{
    size_t i;
    if (argc == 2 && strcmp(argv[1], "list") == 0) {
        for (i = 0; i < sizeof cases / sizeof cases[0]; ++i) printf("%s\n", cases[i].name);
        return 0;
    }
    if (argc != 4) {
        fprintf(stderr, "usage: bench_kernels list | CASE own|lapack REPS\n");
        return 2;
    }
    for (i = 0; i < sizeof cases / sizeof cases[0]; ++i)
        if (strcmp(argv[1], cases[i].name) == 0) {
            run(&cases[i], strcmp(argv[2], "own") == 0, atoi(argv[3]));
            return 0;
        }
    fprintf(stderr, "bench_kernels: no case '%s'\n", argv[1]);
    return 2;
}
