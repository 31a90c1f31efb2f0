/* sb_select_criterion.c - the model-selection criterion of the default solve:
 * Torr's geometric robust information criterion (GRIC; P. H. S. Torr, "An
 * assessment of information criteria for motion model selection", CVPR 1997)
 * written for nf views, with the noise level estimated from the fits
 * themselves (docs/smallbase.md, "Model selection by the fitted answers").
 *
 * A window's data are np tracks, each a point of R^r, r = 2 nf. A model with
 * k motion parameters constrains every track to a manifold of dimension d
 * (d = 3: a 3-D point seen by the nf cameras; d = 2 for rotation only, where a
 * track is fixed by the direction of its point). With Gaussian image noise of
 * variance s2 and e_p the squared distance of track p from its fitted manifold
 * point (its re-projection residual), minus twice the log-likelihood is
 * sum_p e_p / s2 up to a constant, and GRIC adds the cost of describing the
 * model: log(r) per structure parameter and log(r np) per motion parameter
 * (the BIC weights of parameters estimated from r resp. r np numbers). The
 * residual term is capped at 2 (r - d) per track so that a few bad tracks
 * cannot decide. */
#include "smallbase/sb_select.h"
#include <math.h>

int sf_sb_motion_parameters(int motion, int nf)
{
    int n = nf - 1;
    switch (motion) {
    case SUBSFM_MOTION_GENERAL: return nf <= 3 ? 5 * n + 1 : 6 * n - 1;
    case SUBSFM_MOTION_PLANAR: return 5 * n + 1;
    case SUBSFM_MOTION_LINEAR: return 4 * n + 1;
    default: return 3 * n;
    }
}

int sf_sb_structure_dimension(int motion)
{
    return motion == SUBSFM_MOTION_ROTATION ? 2 : 3;
}

double sf_sb_track_costs(double *e, const double *x, int nf, int np, const double *R,
                         const double *T, const double *X)
{
    double total = 0.0;
    int i, p;
    for (p = 0; p < np; ++p) e[p] = 0.0;
    for (i = 0; i < nf; ++i) {
        const double *xi = x + (size_t)i * np * 2, *Ri = R + 9 * i, *Ti = T + 3 * i;
        for (p = 0; p < np; ++p) {
            const double *Xp = X + 3 * p;
            double d[3] = { Xp[0] - Ti[0], Xp[1] - Ti[1], Xp[2] - Ti[2] }, y[3], ex, ey;
            sf_mat3_apply(y, Ri, d);
            if (!(y[2] > 0.0)) return INFINITY;
            ex = y[0] / y[2] - xi[2 * p];
            ey = y[1] / y[2] - xi[2 * p + 1];
            e[p] += ex * ex + ey * ey;
        }
    }
    for (p = 0; p < np; ++p) total += e[p];
    return isfinite(total) ? total : INFINITY;
}

double sf_sb_noise_variance(const double fits[SF_SB_MODELS], int nf, int np)
{
    double best = INFINITY, N = 2.0 * nf * np;
    int m;
    for (m = SUBSFM_MOTION_GENERAL; m < SF_SB_MODELS; ++m) {
        double P = sf_sb_motion_parameters(m, nf) + (double)sf_sb_structure_dimension(m) * np;
        if (isfinite(fits[m]) && N > P) {
            double v = fits[m] / (N - P);
            if (v < best) best = v;
        }
    }
    return best;
}

double sf_sb_gric(const double *e, int nf, int np, int motion, double s2)
{
    double r = 2.0 * nf, d = sf_sb_structure_dimension(motion), cap = 2.0 * (r - d), sum = 0.0;
    int p;
    for (p = 0; p < np; ++p) {
        double t = e[p] / s2;
        sum += t < cap ? t : cap;
    }
    return sum + log(r) * d * np + log(r * np) * sf_sb_motion_parameters(motion, nf);
}
