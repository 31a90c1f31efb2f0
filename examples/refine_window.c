/* refine_window.c - a fast linear answer, then the best the data allow.
 *
 * Draws one window of paper 000, Table 1, with planar motion (20 points,
 * 8 frames, 90 degree field of view, depths 100-400 focal lengths,
 * tau 0.1-0.2, 1 px of noise on a 500 px image), solves it with the hybrid
 * planar method (subsfm_sb_solve), then minimises the re-projection error
 * from that answer with the planar model (subsfm_refine_solve), and prints
 * the paper's error measures before and after. The refinement only accepts
 * steps that lower the cost, so it never makes the fit worse. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include "subsfm.h"

#define NP 20
#define NF 8

/* RMS re-projection distance (pixels) from a refinement cost: the cost is the
 * sum of squared distances over the NF * NP observations, frame 0 included. */
static double rms_px(double cost, double focal_px)
{
    return focal_px * sqrt(cost / (NF * NP));
}

/* The paper's four error measures (degrees) of one estimate. */
static int print_errors(const char *label, const double *R, const double *T, const double *Z,
                        const double *n, const double *Rt, const double *Tt, const double *Zt,
                        const double *nt)
{
    double er, et, ez, en;
    int st = subsfm_rotation_error_mean(&er, Rt, R, NF);
    if (st == SUBSFM_OK) st = subsfm_translation_error(&et, Tt, T, NF);
    if (st == SUBSFM_OK) st = subsfm_depth_error(&ez, Zt, Z, NP);
    if (st == SUBSFM_OK) st = subsfm_normal_error(&en, nt, n);
    if (st != SUBSFM_OK) { printf("error measure: %s\n", subsfm_status_string(st)); return st; }
    printf("%-22s %9.4f %11.4f %8.4f %8.4f\n", label, er, et, ez, en);
    return SUBSFM_OK;
}

int main(void)
{
    double x[NF * NP * 2], R[NF * 9], T[NF * 3], Z[NP], normal[3], tau;  /* truth */
    double Rh[NF * 9], Th[NF * 3], Zh[NP];                              /* hybrid */
    double Rr[NF * 9], Tr[NF * 3], Zr[NP], nr[3];                       /* refined */
    const double focal_px = 250.0; /* 500 px image, 90 degree field of view */
    subsfm_sb_scene_options so;
    subsfm_sb_options o;
    subsfm_sb_report rep;
    subsfm_refine_options ro;
    subsfm_refine_report rr;
    size_t bytes = 0, rbytes = 0;
    void *ws;
    int st;

    subsfm_sb_scene_options_init(&so); /* Table 1 defaults: 20 points, 8 frames */
    so.motion = SUBSFM_MOTION_PLANAR;
    so.tau_min = 0.1;
    so.tau_max = 0.2;
    so.noise_px = 1.0;
    so.seed = 7;
    st = subsfm_sb_scene_generate(x, R, T, Z, normal, &tau, &so);
    if (st != SUBSFM_OK) { printf("scene: %s\n", subsfm_status_string(st)); return 1; }

    /* ---- 1. the hybrid planar method (paper 000, section 3.3) ---- */
    subsfm_sb_options_init(&o);
    o.method = SUBSFM_SB_METHOD_HYBRID; /* implies planar motion */
    subsfm_sb_report_init(&rep);
    st = subsfm_sb_workspace_size(&bytes, NF, NP, &o);
    if (st != SUBSFM_OK) { printf("sb workspace: %s\n", subsfm_status_string(st)); return 1; }

    /* ---- 2. the refinement's workspace (planar model) ---- */
    subsfm_refine_options_init(&ro);
    ro.planar = 1;          /* keep the camera centres in a plane */
    ro.focal_px = focal_px; /* only converts a robust loss scale; none here */
    subsfm_refine_report_init(&rr);
    st = subsfm_refine_workspace_size(&rbytes, NF, NP, &ro);
    if (st != SUBSFM_OK) { printf("refine workspace: %s\n", subsfm_status_string(st)); return 1; }

    /* One buffer serves both solvers, one after the other. */
    ws = malloc(bytes > rbytes ? bytes : rbytes);
    if (ws == NULL) return 1;

    st = subsfm_sb_solve(Rh, Th, Zh, &rep, x, NF, NP, NULL, &o, ws, bytes);
    if (st < 0) { printf("hybrid: %s\n", subsfm_status_string(st)); free(ws); return 1; }
    printf("Table 1 planar window: %d points x %d frames, tau %.3f, %.1f px noise\n", NP, NF, tau,
           so.noise_px);
    printf("hybrid: %s, %d iterations, residual (frames 1-7) %.3f px, workspace %zu bytes\n",
           subsfm_status_string(st), rep.iterations, rep.residual * focal_px, bytes);

    /* Start from the hybrid answer, its plane normal included. */
    st = subsfm_refine_solve(Rr, Tr, Zr, NULL, nr, &rr, NULL, x, Rh, Th, Zh, NULL, rep.normal, NF,
                             NP, &ro, ws, rbytes);
    free(ws);
    if (st < 0) { printf("refine: %s\n", subsfm_status_string(st)); return 1; }
    printf("refine: %s, %d iterations (%d accepted), rms %.3f -> %.3f px, workspace %zu bytes\n\n",
           subsfm_status_string(st), rr.iterations, rr.accepted,
           rms_px(rr.initial_cost, focal_px), rms_px(rr.final_cost, focal_px), rbytes);

    printf("errors (degrees)       rotation translation    depth   normal\n");
    if (print_errors("hybrid", Rh, Th, Zh, rep.normal, R, T, Z, normal) != SUBSFM_OK) return 1;
    if (print_errors("hybrid + refine", Rr, Tr, Zr, nr, R, T, Z, normal) != SUBSFM_OK) return 1;
    return 0;
}
