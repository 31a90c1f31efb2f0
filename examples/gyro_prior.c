/* gyro_prior.c - initial rotations from a gyroscope, and a window in which
 * the camera only turned.
 *
 * 1. A Table 1 window (paper 000: 20 points, 8 frames, general motion,
 *    tau 0.2-0.3, 1 px noise) is solved twice with subsfm_sb_solve: with no
 *    prior (the first rotation step assumes T = 0) and with R_init, the
 *    rotations integrated by a gyroscope (here: the true ones with a bias
 *    drift of 0.1 degree per frame). The answer is the same; the prior can
 *    save iterations.
 * 2. A window with no translation at all (tau = 0): with the noise level
 *    given (noise_sigma, normalised units = pixels / focal length) the
 *    solver reports SUBSFM_ROTATION_ONLY: the rotations are valid, T = 0
 *    and Z = 1 are placeholders (depths are not observable). */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include "subsfm.h"

#define NP 20
#define NF 8

/* out = exp([w]_x) R, the rotation R followed by the small rotation w
 * (Rodrigues' formula), all 3x3 row-major. */
static void rotate(double *out, const double *w, const double *R)
{
    double th = sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]), a, b, E[9];
    double K[9] = {0, -w[2], w[1], w[2], 0, -w[0], -w[1], w[0], 0}, K2[9];
    int i, j, k;
    a = th > 0 ? sin(th) / th : 1.0;
    b = th > 0 ? (1 - cos(th)) / (th * th) : 0.5;
    for (i = 0; i < 3; ++i)
        for (j = 0; j < 3; ++j)
            for (K2[3 * i + j] = 0, k = 0; k < 3; ++k) K2[3 * i + j] += K[3 * i + k] * K[3 * k + j];
    for (i = 0; i < 9; ++i) E[i] = (i % 4 == 0) + a * K[i] + b * K2[i];
    for (i = 0; i < 3; ++i)
        for (j = 0; j < 3; ++j)
            for (out[3 * i + j] = 0, k = 0; k < 3; ++k) out[3 * i + j] += E[3 * i + k] * R[3 * k + j];
}

static const char *motion_name(int m)
{
    switch (m) {
    case SUBSFM_MOTION_GENERAL: return "general";
    case SUBSFM_MOTION_PLANAR: return "planar";
    case SUBSFM_MOTION_LINEAR: return "linear";
    case SUBSFM_MOTION_ROTATION: return "rotation only";
    default: return "?";
    }
}

/* Solves one window; prints status, iterations, motion and rotation error. */
static int solve(const char *label, const double *x, const double *R_true, const double *R_init,
                 double noise_sigma)
{
    double R[NF * 9], T[NF * 3], Z[NP], er;
    subsfm_sb_options o;
    subsfm_sb_report rep;
    size_t bytes = 0;
    void *ws;
    int st;

    subsfm_sb_options_init(&o);
    o.noise_sigma = noise_sigma; /* 0: unknown */
    subsfm_sb_report_init(&rep);
    st = subsfm_sb_workspace_size(&bytes, NF, NP, &o);
    if (st != SUBSFM_OK) { printf("workspace: %s\n", subsfm_status_string(st)); return st; }
    ws = malloc(bytes);
    if (ws == NULL) return SUBSFM_ERR_INTERNAL;
    st = subsfm_sb_solve(R, T, Z, &rep, x, NF, NP, R_init, &o, ws, bytes);
    free(ws);
    if (st < 0) { printf("%s: %s\n", label, subsfm_status_string(st)); return st; }
    if (subsfm_rotation_error_mean(&er, R_true, R, NF) != SUBSFM_OK) return SUBSFM_ERR_INTERNAL;
    printf("%s: %s\n      %d iterations, motion %s, rotation error %.4f deg\n", label,
           subsfm_status_string(st), rep.iterations, motion_name(rep.motion), er);
    if (st == SUBSFM_ROTATION_ONLY)
        printf("      T[1] = (%g, %g, %g), Z[0] = %g: placeholders\n", T[3], T[4], T[5], Z[0]);
    return st;
}

int main(void)
{
    double x[NF * NP * 2], R[NF * 9], T[NF * 3], Z[NP], gyro[NF * 9], er;
    const double focal_px = 250.0, deg = 3.14159265358979323846 / 180.0;
    const double drift[3] = {0.6, -0.8, 0.0}; /* unit axis of the gyro bias */
    subsfm_sb_scene_options so;
    int st, i, k;

    subsfm_sb_scene_options_init(&so);
    so.tau_min = 0.2;
    so.tau_max = 0.3;
    so.noise_px = 1.0;
    so.seed = 11;
    st = subsfm_sb_scene_generate(x, R, T, Z, NULL, NULL, &so);
    if (st != SUBSFM_OK) { printf("scene: %s\n", subsfm_status_string(st)); return 1; }

    /* The gyroscope: true rotation, then a bias of 0.1 degree per frame. */
    for (i = 0; i < NF; ++i) {
        double w[3];
        for (k = 0; k < 3; ++k) w[k] = drift[k] * 0.1 * deg * i;
        rotate(gyro + 9 * i, w, R + 9 * i);
    }
    if (subsfm_rotation_error_mean(&er, R, gyro, NF) != SUBSFM_OK) return 1;
    printf("1. general motion, tau 0.2-0.3, 1 px noise; gyroscope rotation error %.4f deg\n", er);
    if (solve("   no prior", x, R, NULL, 0.0) < 0) return 1;
    if (solve("   R_init from the gyroscope", x, R, gyro, 0.0) < 0) return 1;

    /* ---- 2. the camera only turns: tau = 0, same seed ---- */
    so.tau_min = 0.0;
    so.tau_max = 0.0;
    st = subsfm_sb_scene_generate(x, R, T, Z, NULL, NULL, &so);
    if (st != SUBSFM_OK) { printf("scene: %s\n", subsfm_status_string(st)); return 1; }
    if (subsfm_rotation_error_mean(&er, R, gyro, NF) != SUBSFM_OK) return 1;
    printf("\n2. no translation (tau = 0), 1 px noise, the same gyroscope prior (%.4f deg):\n"
           "   the rotations come from the images, not copied from the prior\n", er);
    st = solve("   noise_sigma = 1 px / 250 px", x, R, gyro, so.noise_px / focal_px);
    if (st != SUBSFM_ROTATION_ONLY) return 1;
    return 0;
}
