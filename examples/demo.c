/* demo.c - what `make demo` runs: draws one scene of paper 000, Table 1
 * (20 points, 8 frames, 90 degree field of view, depths 100-400 focal
 * lengths, tau in 0.2-0.3, 1 pixel of noise on a 500 pixel image), solves it
 * with subsfm_sb_solve (motion type detected automatically) and prints the
 * true and the estimated motion with the paper's error measures.
 *
 * The calls a robot program makes are the ones between "solve" and "use":
 * options, workspace size query, one caller-owned buffer, one solve. */
#include <stdio.h>
#include <stdlib.h>
#include "subsfm.h"

#define NP 20
#define NF 8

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

int main(void)
{
    double x[NF * NP * 2], R[NF * 9], T[NF * 3], Z[NP], tau;
    double Re[NF * 9], Te[NF * 3], Ze[NP], er, et, ez, scale_t = 0.0, scale_e = 0.0;
    subsfm_sb_scene_options so;
    subsfm_sb_options o;
    subsfm_sb_report rep;
    size_t bytes = 0;
    void *ws;
    int st, i;
    const double focal_px = 250.0; /* 500 px image, 90 degree field of view */

    subsfm_sb_scene_options_init(&so);
    so.np = NP;
    so.nf = NF;
    so.motion = SUBSFM_MOTION_GENERAL;
    so.tau_min = 0.2;
    so.tau_max = 0.3;
    so.noise_px = 1.0;
    so.seed = 2026;
    st = subsfm_sb_scene_generate(x, R, T, Z, NULL, &tau, &so);
    if (st != SUBSFM_OK) { printf("scene: %s\n", subsfm_status_string(st)); return 1; }

    /* ---- solve ---- */
    subsfm_sb_options_init(&o);
    o.noise_sigma = so.noise_px / focal_px; /* optional: enables the rotation-only test */
    subsfm_sb_report_init(&rep);
    st = subsfm_sb_workspace_size(&bytes, NF, NP, &o);
    if (st != SUBSFM_OK) { printf("workspace: %s\n", subsfm_status_string(st)); return 1; }
    ws = malloc(bytes);
    if (ws == NULL) return 1;
    st = subsfm_sb_solve(Re, Te, Ze, &rep, x, NF, NP, NULL, &o, ws, bytes);
    free(ws);
    if (st < 0) { printf("solve: %s\n", subsfm_status_string(st)); return 1; }
    /* ---- use ---- */

    printf("subsfm %s small-baseline demo: paper 000 Table 1 scene, %d points x %d frames,\n"
           "tau = %.3f, %.1f px noise, workspace %zu bytes\n\n", subsfm_version_string(), NP, NF,
           tau, so.noise_px, bytes);
    printf("status: %s\n", subsfm_status_string(st));
    printf("motion detected: %s (true: general), %d iterations, converged %d\n",
           motion_name(rep.motion), rep.iterations, rep.converged);
    printf("singular values of H D W: %.4g %.4g %.4g, noise level %.3g px, residual %.3f px\n\n",
           rep.singular_values[0], rep.singular_values[1], rep.singular_values[2],
           rep.noise_level * focal_px, rep.residual * focal_px);

    /* translations are known up to one global scale: show both at the
     * scale of the true ones (mean depth) */
    for (i = 0; i < NP; ++i) { scale_t += Z[i]; scale_e += Ze[i]; }
    printf("frame  true T (scaled to mean depth 1)    estimated T             rotation error (deg)\n");
    for (i = 1; i < NF; ++i) {
        double e;
        subsfm_rotation_error(&e, R + 9 * i, Re + 9 * i);
        printf("  %d   % .4f % .4f % .4f    % .4f % .4f % .4f    %.4f\n", i,
               T[3 * i] / scale_t * NP, T[3 * i + 1] / scale_t * NP, T[3 * i + 2] / scale_t * NP,
               Te[3 * i] / scale_e * NP, Te[3 * i + 1] / scale_e * NP, Te[3 * i + 2] / scale_e * NP, e);
    }
    subsfm_rotation_error_mean(&er, R, Re, NF);
    subsfm_translation_error(&et, T, Te, NF);
    subsfm_depth_error(&ez, Z, Ze, NP);
    printf("\npaper 000 error measures (degrees): rotation %.4f, translation %.4f, depth %.4f\n",
           er, et, ez);
    return 0;
}
