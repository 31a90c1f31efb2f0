/* proj_subspace.c - the leading four-dimensional subspace of the stacked
 * image bases (26)-(32) by a warm-started block (subspace) iteration on
 * W^T W, from the previous outer iteration's vectors: between two depth
 * iterations the subspace moves little, and the gap to the rest of the
 * spectrum is wide (gamma_5 / gamma_4 is the noise level), so one or two
 * steps of two passes over the n x 3m stack replace its Gram matrix (n (3m)^2
 * / 2 multiply-adds and an eigen-solver).
 *
 * One step on the orthonormal block Q = [q_1 .. q_5] (n x 5; A = W^T, n x c):
 *   Z = A^T Q (c x 5), H = Z^T Z = V Theta V^T (Rayleigh-Ritz: theta_q are
 *   the Ritz values of A A^T on span(Q), R = Q V its Ritz vectors),
 *   Y = A Z V = A A^T R, the residuals S = Y - R Theta, Q <- orth(Y).
 * Stopping rule (certified, not a step count): by the sin-theta theorem of
 * Davis and Kahan the angle between span(R_1..4) and the leading subspace
 * U of A A^T is at most phi = ||S_1..4||_F / (theta_4 - tail), where tail
 * = ||A||_F^2 - (theta_1 + .. + theta_4) >= gamma_5 (Ritz values are below
 * the eigenvalues, and the trace is the sum of all of them; ||A||_F^2 = c,
 * the stack's columns being orthonormal in groups of three); one more step
 * multiplies tan(angle) by gamma_5 / gamma_4 <= rho = tail / theta_4. The
 * step returns orth(Y_1..4) once rho tan(phi) <= tol. The fifth vector
 * only tracks gamma_5 (its Ritz value is a lower bound that the warm start
 * keeps close); the caller computes the exact gamma_5 where it is reported
 * as the final proximity (sf_proj_residual_largest). */
#include "projective/proj.h"
#include "core/kernels.h"
#include <float.h>
#include <math.h>
#include <string.h>

/* Z (c x 5, ld c) := A^T Q for A (n x c, ld n) and Q (n x 5, ld n): each
 * column of A read once, its five dot products in two lanes (even and odd
 * rows, an odd last row in the even lane) for vector registers. */
static void stack_transpose_times_block(double *Z, const double *A, const double *Q, int n, int c)
{
    const double *restrict q0 = Q, *restrict q1 = Q + n, *restrict q2 = Q + 2 * (size_t)n,
                 *restrict q3 = Q + 3 * (size_t)n, *restrict q4 = Q + 4 * (size_t)n;
    int l, j, r;
    for (l = 0; l < c; ++l) {
        const double *restrict a = A + (size_t)l * n;
        double s[5][2] = { { 0.0 } };
        for (j = 0; j + 1 < n; j += 2)
            for (r = 0; r < 2; ++r) {
                const double x = a[j + r];
                s[0][r] += x * q0[j + r]; s[1][r] += x * q1[j + r]; s[2][r] += x * q2[j + r];
                s[3][r] += x * q3[j + r]; s[4][r] += x * q4[j + r];
            }
        if (j < n) {
            const double x = a[j];
            s[0][0] += x * q0[j]; s[1][0] += x * q1[j]; s[2][0] += x * q2[j];
            s[3][0] += x * q3[j]; s[4][0] += x * q4[j];
        }
        for (r = 0; r < 5; ++r) Z[(size_t)r * c + l] = s[r][0] + s[r][1];
    }
}

/* y_q[j] += a_0[j] w[q] + a_1[j] w[5 + q] for the five columns y_q of Y. */
#define ADD_COLUMNS_ROW(j)                                                                      \
    do {                                                                                        \
        const double x0 = a0[j], x1 = a1[j];                                                    \
        y0[j] += x0 * w00 + x1 * w01;                                                           \
        y1[j] += x0 * w10 + x1 * w11;                                                           \
        y2[j] += x0 * w20 + x1 * w21;                                                           \
        y3[j] += x0 * w30 + x1 * w31;                                                           \
        y4[j] += x0 * w40 + x1 * w41;                                                           \
    } while (0)

/* Y += [a0 a1] W for two columns of the stack, two rows per step (vector
 * registers: the ten weights and the rows of both columns fit them). */
static void add_two_columns(double *restrict y0, double *restrict y1, double *restrict y2, double *restrict y3,
                            double *restrict y4, const double *restrict a0, const double *restrict a1,
                            const double *restrict w, int n)
{
    const double w00 = w[0], w10 = w[1], w20 = w[2], w30 = w[3], w40 = w[4];
    const double w01 = w[5], w11 = w[6], w21 = w[7], w31 = w[8], w41 = w[9];
    int j, r;
    for (j = 0; j + 1 < n; j += 2)
        for (r = 0; r < 2; ++r) ADD_COLUMNS_ROW(j + r);
    if (j < n) ADD_COLUMNS_ROW(j);
}
#undef ADD_COLUMNS_ROW

/* Y (n x 5) := A X for X (c x 5, ld c), two columns of A per sweep over Y;
 * an odd last column pairs with itself at weight 0. */
static void stack_times_block(double *Y, const double *A, const double *X, int n, int c)
{
    int l, q;
    memset(Y, 0, sizeof(double) * (size_t)n * 5);
    for (l = 0; l < c; l += 2) {
        const int pair = l + 1 < c;
        double w[10];
        for (q = 0; q < 5; ++q) {
            w[q] = X[(size_t)q * c + l];
            w[5 + q] = pair ? X[(size_t)q * c + l + 1] : 0.0;
        }
        add_two_columns(Y, Y + n, Y + 2 * (size_t)n, Y + 3 * (size_t)n, Y + 4 * (size_t)n, A + (size_t)l * n,
                        A + (size_t)(pair ? l + 1 : l) * n, w, n);
    }
}

/* Columns of Y (n x k) orthonormalised in place: modified Gram-Schmidt,
 * twice (the fifth column is smaller than the others by the noise level, so
 * one pass would leave its rounding against them visible). 0 when a column
 * vanishes. */
int sf_proj_orthonormalise(double *Y, int n, int k)
{
    int pass, a, b, j;
    for (a = 0; a < k; ++a) {
        double *ya = Y + (size_t)a * n, norm;
        for (pass = 0; pass < 2; ++pass)
            for (b = 0; b < a; ++b) {
                const double *yb = Y + (size_t)b * n;
                double d = 0.0;
                for (j = 0; j < n; ++j) d += ya[j] * yb[j];
                for (j = 0; j < n; ++j) ya[j] -= d * yb[j];
            }
        norm = 0.0;
        for (j = 0; j < n; ++j) norm += ya[j] * ya[j];
        norm = sqrt(norm);
        if (!(norm > 0.0) || !isfinite(norm)) return 0;
        norm = 1.0 / norm;
        for (j = 0; j < n; ++j) ya[j] *= norm;
    }
    return 1;
}

/* The Rayleigh-Ritz step on span(Q): theta[5] descending and X = Z V (c x 5,
 * the same order) into g->X; 0 when the 5 x 5 eigenproblem fails. */
static int rayleigh_ritz(double theta[5], double V[25], const sf_proj_gram *g, int c)
{
    double H[25], w[5], work[5];
    int a, b, q, l;
    for (a = 0; a < 5; ++a)
        for (b = 0; b <= a; ++b) {
            double s = 0.0;
            for (l = 0; l < c; ++l) s += g->Zb[(size_t)a * c + l] * g->Zb[(size_t)b * c + l];
            H[a * 5 + b] = H[b * 5 + a] = s;
        }
    if (!sf_kernel_sym_eig(1, 5, H, 5, w, work)) return 0;
    /* ascending: column 4 - q is the q-th largest */
    for (q = 0; q < 5; ++q) {
        theta[q] = w[4 - q];
        for (a = 0; a < 5; ++a) V[q * 5 + a] = H[(4 - q) * 5 + a];
    }
    for (q = 0; q < 5; ++q)
        for (l = 0; l < c; ++l) {
            double s = 0.0;
            for (a = 0; a < 5; ++a) s += g->Zb[(size_t)a * c + l] * V[q * 5 + a];
            g->X[(size_t)q * c + l] = s;
        }
    return 1;
}

/* ||S_1..4||_F^2 for the residuals s_q = y_q - theta_q Q v_q of the Ritz
 * pairs (Y = A A^T Q V in g->Y, Q in g->Q). */
static double ritz_residual_squared(const double theta[5], const double V[25], const sf_proj_gram *g, int n)
{
    double ss = 0.0;
    int j, q, a;
    for (q = 0; q < 4; ++q) {
        const double *y = g->Y + (size_t)q * n;
        double v[5];
        for (a = 0; a < 5; ++a) v[a] = theta[q] * V[q * 5 + a];
        for (j = 0; j < n; ++j) {
            const double r = y[j] - (g->Q[j] * v[0] + g->Q[(size_t)n + j] * v[1] + g->Q[2 * (size_t)n + j] * v[2] +
                                     g->Q[3 * (size_t)n + j] * v[3] + g->Q[4 * (size_t)n + j] * v[4]);
            ss += r * r;
        }
    }
    return ss;
}

/* Steps of the block iteration before the caller forms the Gram matrix
 * instead (each costs two passes over the stack, the Gram matrix about
 * min(n, c) / 20 of them). */
#define SUBSPACE_MAX_STEPS 4

int sf_proj_leading_subspace_warm(double *E, double *gamma4, double *gamma5, const double *A, int n, int c,
                                  double tol, const sf_proj_gram *g)
{
    /* ||A||_F^2: every image contributes three orthonormal columns */
    const double frob = (double)c;
    int step;
    for (step = 0; step < SUBSPACE_MAX_STEPS; ++step) {
        double theta[5], V[25], tail, gap, phi, rho;
        stack_transpose_times_block(g->Zb, A, g->Q, n, c);
        if (!rayleigh_ritz(theta, V, g, c)) return 0;
        stack_times_block(g->Y, A, g->X, n, c);
        /* tail >= gamma_5, with the rounding of the sums (c columns) */
        tail = frob - (theta[0] + theta[1] + theta[2] + theta[3]);
        tail = (tail > 0.0 ? tail : 0.0) + 4.0 * c * DBL_EPSILON * frob;
        gap = theta[3] - tail;
        phi = gap > 0.0 ? sqrt(ritz_residual_squared(theta, V, g, n)) / gap : INFINITY;
        rho = tail / theta[3];
        if (!sf_proj_orthonormalise(g->Y, n, 5)) return 0;
        memcpy(g->Q, g->Y, sizeof(double) * (size_t)n * 5);
        if (phi < 0.5 && rho < 0.5 && rho * tan(phi) <= tol) {
            memcpy(E, g->Q, sizeof(double) * (size_t)n * 4);
            *gamma4 = theta[3];
            *gamma5 = theta[4] > 0.0 ? theta[4] : 0.0;
            return 1;
        }
    }
    return 0;
}
