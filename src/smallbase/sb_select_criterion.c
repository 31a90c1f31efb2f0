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
 * cannot decide.
 *
 * GRIC is a detector: its log(r np) per motion parameter makes it consistent
 * (the true model's probability -> 1). The answer returned is another
 * question: a restriction with q fewer parameters lowers the answer's
 * variance by q s2 (fitted tracks, locally linear least squares) and adds its
 * bias b^2, the truth's distance from the model; Mallows' Cp (the weak
 * mean-square-error criterion of T. Toro-Vizcarrondo and T. D. Wallace, JASA
 * 63, 1968) estimates b^2 by F_c - F_g - q s2 and keeps the restriction when
 * (F_c - F_g) / s2 <= 2 q. But that estimate's spread, sqrt(2 q) s2, is as
 * large as the effect it weighs, and a restricted (or pre-test) estimator's
 * risk grows without bound in b while the unconstrained one's is constant:
 * the unconstrained optimum is the minimax answer, and the one that does not
 * lean on motion being exactly planar or linear, which real motion never is.
 * Measured (docs/smallbase.md): Cp's answers on the 56 real windows were 48 at
 * the optimum, and each of its 8 constrained answers not at the optimum was
 * further from the provided cameras in translation than the unconstrained
 * optimum (its 6 at the optimum were closer by up to 15%). So the answer is
 * the unconstrained optimum (nf = 3: the planar model), the reported type is
 * GRIC's, and rotation only (a different answer: no translation, no depths)
 * is decided by GRIC. */
#include "smallbase/sb_select.h"
#include <math.h>

#define CRIT_TIE 1e-3   /* criterion differences this small are ties (rounding) */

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

/* The model GRIC detects: the smallest g, then a constrained model displaces
 * a richer fitted one only when it wins by more than the price of one motion
 * parameter, log(r np) (nested order rotation < linear < planar < general): a
 * win by exactly that price (noise-free data both fit) is a tie that rounding
 * would decide; CRIT_TIE gives it to the simpler model. */
static int gric_detected(const double g[SF_SB_MODELS], int nf, int np)
{
    double first = INFINITY;
    int m, motion = 0;
    for (m = SUBSFM_MOTION_GENERAL; m < SF_SB_MODELS; ++m)
        if (g[m] < first) {
            first = g[m];
            motion = m;
        }
    for (m = motion - 1; m >= SUBSFM_MOTION_GENERAL; --m)
        if (isfinite(g[m]) && g[m] - g[motion] < log(2.0 * nf * np) - CRIT_TIE) motion = m;
    return motion;
}

/* The runner-up of `motion` by criterion c over models lo..hi and its margin. */
static void runner_up(sf_sb_choice *ch, const double c[SF_SB_MODELS], int lo, int hi)
{
    int m;
    ch->margin = 0.0;
    ch->runner_up = 0;
    for (m = lo; m <= hi; ++m)
        if (m != ch->motion && isfinite(c[m]) &&
            (ch->runner_up == 0 || c[m] - c[ch->motion] < ch->margin)) {
            ch->margin = c[m] - c[ch->motion];
            ch->runner_up = m;
        }
}

void sf_sb_choose_model(sf_sb_choice *ch, const double g[SF_SB_MODELS],
                        const double fits[SF_SB_MODELS], int nf, int np)
{
    int m;
    ch->motion = gric_detected(g, nf, np);
    runner_up(ch, g, SUBSFM_MOTION_GENERAL, SUBSFM_MOTION_ROTATION);
    ch->answer = ch->motion;
    if (ch->motion == SUBSFM_MOTION_ROTATION || ch->motion == 0) return;
    /* the answer: the translation model of least F, i.e. the unconstrained
     * optimum (a constrained fit below it means the unconstrained search
     * ended in a worse basin); at a tie (within rounding: noise-free data
     * that both fit) the detected model */
    for (m = SUBSFM_MOTION_GENERAL; m < SUBSFM_MOTION_ROTATION; ++m)
        if (isfinite(fits[m]) && fits[m] < fits[ch->answer] - CRIT_TIE * ch->s2) ch->answer = m;
}

double sf_sb_chi2_quantile_999(double q)
{
    double h = 2.0 / (9.0 * q), c = 1.0 - h + 3.09 * sqrt(h);
    return q * c * c * c;
}

double sf_sb_f_quantile_999(double d1, double d2)
{
    /* Paulson's normal approximation: z = ((1 - b) u - (1 - a)) / sqrt(b u^2 + a),
     * u = F^(1/3), a = 2 / (9 d1), b = 2 / (9 d2), z = 3.09; the larger root of
     * the quadratic in u it squares to */
    const double z2 = 3.09 * 3.09, a = 2.0 / (9.0 * d1), b = 2.0 / (9.0 * d2);
    const double A = (1.0 - b) * (1.0 - b) - z2 * b, B = -2.0 * (1.0 - a) * (1.0 - b);
    const double C = (1.0 - a) * (1.0 - a) - z2 * a, disc = B * B - 4.0 * A * C;
    double u;
    if (!(A > 0.0) || !(disc >= 0.0)) return INFINITY;   /* too few degrees of freedom */
    u = (-B + sqrt(disc)) / (2.0 * A);
    return u * u * u;
}
