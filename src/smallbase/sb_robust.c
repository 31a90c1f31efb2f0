/*
 * sb_robust.c - gross outlier tracks of a small-baseline window (issue 13):
 * the fit of every track to given cameras, the inlier rule, and the consensus
 * over small subsets of complete tracks (steps 1-3 of subsfm_sb_solve_visible
 * in include/subsfm.h), and the outlier test that decides whether the auto
 * mode runs them.
 */
#include "sb_tracks.h"
#include "sb_select.h"

#include <math.h>
#include <string.h>

/* A residual standing for "behind the camera": larger than any image distance
 * a ray within the solver's 1e4 limit can give, small enough to square. */
#define SB_FIT_BEHIND 1e6
/* Per-track false-alarm rate of the inlier rule. */
#define SB_FALSE_ALARM 1e-4
/* The median of the Rayleigh distribution of a 2-D residual of std sigma per
 * coordinate is sigma sqrt(2 ln 2). */
#define SB_RAYLEIGH_MEDIAN 1.1774100225154747
/* Noise floor of the inlier rule (normalised units): noise-free windows. */
#define SB_SIGMA_FLOOR 1e-9
/* Trimmed score: the fraction of tracks whose fit counts. */
#define SB_TRIM 0.6
/* Consensus: hypotheses at least, and the confidence of one clean subset. */
#define SB_MIN_HYPOTHESES 3
#define SB_CONFIDENCE 0.99
/* Consensus runs at most, and the step between their seeds (2^64 / phi). */
#define SB_ROBUST_ATTEMPTS 3
#define SB_SEED_STRIDE 0x9E3779B97F4A7C15ull
/* robust_attempt's verdict when its inliers solved but the mask their answer
 * gives holds fewer than SUBSFM_SB_MIN_POINTS complete tracks (never a public
 * status: sf_sbt_robust reports SUBSFM_ERR_NO_CONVERGENCE and draws no more). */
#define SB_NO_CONSENSUS ((subsfm_status)-1000)
/* The outlier test of the auto mode: the chance that a clean window triggers
 * it (Bonferroni over its tracks), and Gamma(3/2) = sqrt(pi) / 2. */
#define SB_TRIGGER_FALSE_ALARM 1e-3
/* An outlier track's consistent prefix is kept when it spans this many
 * observed moving frames at least (one frame: its depth fits any point on
 * the epipolar line, little is checked). */
#define SB_PREFIX_MIN_FRAMES 2
#define SB_GAMMA_THREE_HALVES 0.88622692545275801

static int observed(const sb_tracks *t, int i, int p)
{
    return t->visible == NULL || t->visible[(size_t)i * t->np + p];
}

subsfm_status sf_sbt_solve_subset(sb_tracks *t, const int *pick, int k, const subsfm_sb_options *o,
                                  subsfm_sb_report *rep)
{
    int i, j;
    for (i = 0; i < t->nf; ++i)
        for (j = 0; j < k; ++j) {
            const double *u = t->x + ((size_t)i * t->np + pick[j]) * 2;
            double *v = t->xs + ((size_t)i * k + j) * 2;
            v[0] = u[0];
            v[1] = u[1];
        }
    return sf_sb_solve_complete(t->Rs, t->Ts, t->Zs, rep, t->xs, t->nf, k, NULL, o, t->inner,
                           t->inner_bytes);
}

/* a = R^i x0 and b = R^i T^i: the frame-i point of inverse depth w is
 * proportional to a - w b (model (1) of paper 000 times w). */
void sf_sbt_ray_and_baseline(double a[3], double b[3], const double *R, const double *T,
                             const double x0[2])
{
    int r;
    for (r = 0; r < 3; ++r) {
        a[r] = R[3 * r] * x0[0] + R[3 * r + 1] * x0[1] + R[3 * r + 2];
        b[r] = R[3 * r] * T[0] + R[3 * r + 1] * T[1] + R[3 * r + 2] * T[2];
    }
}

/* The inverse depth of track p: the linear equations
 *     w (u b_3 - b_1) = u a_3 - a_1,  w (v b_3 - b_2) = v a_3 - a_2
 * of every observed moving frame, weighted by 1 / (a_3 - w b_3)^2 at the
 * previous estimate (the first pass at w = 0), so that the second pass
 * minimises image distances to first order. Frames 1..last. */
static double triangulate(const sb_tracks *t, int p, const double *R, const double *T, int last)
{
    const double *x0 = t->x + 2 * (size_t)p;
    double w = 0.0;
    int pass, i;
    for (pass = 0; pass < 2; ++pass) {
        double num = 0.0, den = 0.0;
        for (i = 1; i <= last; ++i) {
            const double *u = t->x + ((size_t)i * t->np + p) * 2;
            double a[3], b[3], c1, c2, d1, d2, s, g;
            if (!observed(t, i, p)) continue;
            sf_sbt_ray_and_baseline(a, b, R + 9 * (size_t)i, T + 3 * (size_t)i, x0);
            s = a[2] - w * b[2];
            g = s != 0.0 ? 1.0 / (s * s) : 0.0;
            c1 = u[0] * b[2] - b[0];
            c2 = u[1] * b[2] - b[1];
            d1 = u[0] * a[2] - a[0];
            d2 = u[1] * a[2] - a[1];
            num += g * (c1 * d1 + c2 * d2);
            den += g * (c1 * c1 + c2 * c2);
        }
        w = den > 0.0 ? num / den : 0.0;
    }
    return w;
}

void sf_sbt_track_fit(sb_tracks *t, const double *R, const double *T)
{
    int i, p;
    for (p = 0; p < t->np; ++p) {
        double sum = 0.0, big = 0.0, w;
        int k = 0;
        if (!t->counted[p]) { t->zeta[p] = 0.0; t->fit[p] = t->worst[p] = SB_FIT_BEHIND; continue; }
        w = triangulate(t, p, R, T, t->nf - 1);
        for (i = 1; i < t->nf; ++i) {
            const double *u = t->x + ((size_t)i * t->np + p) * 2;
            double a[3], b[3], s, d;
            if (!observed(t, i, p)) continue;
            sf_sbt_ray_and_baseline(a, b, R + 9 * (size_t)i, T + 3 * (size_t)i, t->x + 2 * (size_t)p);
            s = a[2] - w * b[2];
            if (s > 0.0) d = hypot((a[0] - w * b[0]) / s - u[0], (a[1] - w * b[1]) / s - u[1]);
            else d = SB_FIT_BEHIND;
            if (!(d < SB_FIT_BEHIND)) d = SB_FIT_BEHIND;
            t->dist[(size_t)i * t->np + p] = d;
            sum += d * d;
            if (d > big) big = d;
            ++k;
        }
        t->zeta[p] = w;
        t->fit[p] = sum / k;
        t->worst[p] = big;
    }
}

/* The k-th smallest (k from 0) of v[0..n-1], v reordered so that v[0..k] are
 * the k+1 smallest (Hoare's selection, median-of-three pivots). */
double sf_sb_kth_smallest(double *v, size_t n, size_t k)
{
    size_t lo = 0, hi = n - 1;
    while (lo < hi) {
        size_t i = lo, j = hi, mid = lo + (hi - lo) / 2;
        double a = v[lo], b = v[mid], c = v[hi], pivot;
        pivot = a < b ? (b < c ? b : (a < c ? c : a)) : (a < c ? a : (b < c ? c : b));
        while (i <= j) {
            while (v[i] < pivot) ++i;
            while (v[j] > pivot) --j;
            if (i <= j) {
                double s = v[i];
                v[i] = v[j];
                v[j] = s;
                ++i;
                if (j == 0) break;
                --j;
            }
        }
        if (k <= j) hi = j;
        else if (k >= i) lo = i;
        else break;
    }
    return v[k];
}

/* sigma: the median residual distance of the tracks in `among` over their
 * observed moving frames, as the Rayleigh median (2-D Gaussian noise). */
static double noise_from_residuals(sb_tracks *t, const unsigned char *among)
{
    size_t n = 0;
    int i, p;
    double *s = t->scratch;
    for (p = 0; p < t->np; ++p) {
        if (!t->counted[p] || (among != NULL && !among[p])) continue;
        for (i = 1; i < t->nf; ++i)
            if (observed(t, i, p)) s[n++] = t->dist[(size_t)i * t->np + p];
    }
    if (n == 0) return SB_SIGMA_FLOOR;
    {
        double med = sf_sb_kth_smallest(s, n, n / 2) / SB_RAYLEIGH_MEDIAN;
        return med > SB_SIGMA_FLOOR ? med : SB_SIGMA_FLOOR;
    }
}

/* The rule at a given sigma: the largest residual distance of a track is
 * below sigma sqrt(2 ln(k / alpha)) for k observed moving frames (the chance
 * that one of k Rayleigh distances exceeds it is at most alpha). */
static int classify_at(sb_tracks *t, double sigma)
{
    int p, i, count = 0;
    for (p = 0; p < t->np; ++p) {
        int k = 0;
        if (!t->counted[p]) { t->inl[p] = 0; continue; }
        for (i = 1; i < t->nf; ++i) k += observed(t, i, p);
        t->inl[p] = t->worst[p] <= sigma * sqrt(2.0 * log(k / SB_FALSE_ALARM));
        count += t->inl[p];
    }
    return count;
}

int sf_sbt_classify(sb_tracks *t, const unsigned char *among, double *sigma)
{
    double s = noise_from_residuals(t, among);
    int count = classify_at(t, s);
    if (among == NULL) { /* once more with the noise of the inliers alone */
        memcpy(t->keep, t->inl, (size_t)t->np);
        s = noise_from_residuals(t, t->keep);
        count = classify_at(t, s);
    }
    *sigma = s;
    return count;
}

/* The largest residual distance of track p over its observed frames 1..last
 * at its inverse depth triangulated from those frames (*w); *k their count. */
static double prefix_worst(const sb_tracks *t, int p, const double *R, const double *T, int last, double *w,
                           int *k)
{
    double big = 0.0;
    int i;
    *w = triangulate(t, p, R, T, last);
    *k = 0;
    for (i = 1; i <= last; ++i) {
        double a[3], b[3], s, d;
        const double *u = t->x + ((size_t)i * t->np + p) * 2;
        if (!observed(t, i, p)) continue;
        sf_sbt_ray_and_baseline(a, b, R + 9 * (size_t)i, T + 3 * (size_t)i, t->x + 2 * (size_t)p);
        s = a[2] - *w * b[2];
        d = s > 0.0 ? hypot((a[0] - *w * b[0]) / s - u[0], (a[1] - *w * b[1]) / s - u[1]) : SB_FIT_BEHIND;
        if (!(d <= big)) big = d;
        ++*k;
    }
    return big;
}

void sf_sbt_salvage_prefixes(sb_tracks *t, const double *R, const double *T, double sigma)
{
    int p, last;
    for (p = 0; p < t->np; ++p) {
        t->prefix[p] = 0;
        if (!t->counted[p] || t->inl[p]) continue;
        for (last = t->nf - 2; last >= 1; --last) {
            double w;
            int k;
            double worst = prefix_worst(t, p, R, T, last, &w, &k);
            if (k < SB_PREFIX_MIN_FRAMES) break;
            if (worst <= sigma * sqrt(2.0 * log(k / SB_FALSE_ALARM)) && w > 0.0) {
                t->prefix[p] = last;
                t->zeta[p] = w;
                break;
            }
        }
    }
}

/* Trimmed score of a hypothesis: the sum of the SB_TRIM smallest per-track
 * mean squared residuals (lower is better). */
static double trimmed_score(sb_tracks *t)
{
    size_t n = 0, h, j;
    double sum = 0.0;
    int p;
    for (p = 0; p < t->np; ++p)
        if (t->counted[p]) t->scratch[n++] = t->fit[p];
    h = (size_t)(SB_TRIM * (double)n) + 1;
    if (h < SB_ROBUST_SUBSET) h = n < SB_ROBUST_SUBSET ? n : SB_ROBUST_SUBSET;
    sf_sb_kth_smallest(t->scratch, n, h - 1);
    for (j = 0; j < h; ++j) sum += t->scratch[j];
    return sum;
}

/* Subset solves still needed for SB_CONFIDENCE of one clean subset when a
 * fraction w of the complete tracks are inliers. */
static double hypotheses_needed(double w)
{
    double clean = 1.0;
    int j;
    for (j = 0; j < SB_ROBUST_SUBSET; ++j) clean *= w;
    if (clean >= 1.0) return 1.0;
    if (clean <= 0.0) return HUGE_VAL;
    return log(1.0 - SB_CONFIDENCE) / log(1.0 - clean);
}

/* A uniform random subset of SB_ROBUST_SUBSET complete tracks (partial
 * Fisher-Yates over the list of complete tracks). */
static void draw_subset(sb_tracks *t, sf_rng *rng)
{
    int j;
    for (j = 0; j < SB_ROBUST_SUBSET; ++j) {
        int r = j + (int)(sf_rng_uniform(rng) * (double)(t->ncomplete - j));
        int s;
        if (r >= t->ncomplete) r = t->ncomplete - 1;
        s = t->complete[j];
        t->complete[j] = t->complete[r];
        t->complete[r] = s;
    }
    memcpy(t->pick, t->complete, sizeof(int) * SB_ROBUST_SUBSET);
}

static int complete_inliers(sb_tracks *t)
{
    int j, k = 0;
    for (j = 0; j < t->np; ++j) {
        int complete = t->counted[j], i;
        for (i = 1; i < t->nf && complete; ++i) complete = observed(t, i, j);
        if (complete && t->inl[j]) t->pick[k++] = j;
    }
    return k;
}

static int usable(subsfm_status st) { return st == SUBSFM_OK || st == SUBSFM_NOT_CONVERGED; }

/* A new best hypothesis (cameras in Rb, Tb, score `best`): its inliers are
 * solved once (local optimisation, Chum, Matas and Kittler, "Locally optimized
 * RANSAC", DAGM 2003), and that solve replaces it when it scores better; the
 * inlier fraction of the result sets the hypotheses still needed. Returns the
 * best score. */
static double locally_optimise(sb_tracks *t, double best)
{
    const size_t cam = sizeof(double) * 9 * (size_t)t->nf, tr = sizeof(double) * 3 * (size_t)t->nf;
    double sigma;
    int k;
    sf_sbt_track_fit(t, t->Rb, t->Tb);
    sf_sbt_classify(t, NULL, &sigma);
    k = complete_inliers(t);
    if (k >= SUBSFM_SB_MIN_POINTS && k > SB_ROBUST_SUBSET &&
        usable(sf_sbt_solve_subset(t, t->pick, k, &t->o_local, NULL))) {
        double score;
        sf_sbt_track_fit(t, t->Rs, t->Ts);
        score = trimmed_score(t);
        if (score < best) {
            best = score;
            memcpy(t->Rb, t->Rs, cam);
            memcpy(t->Tb, t->Ts, tr);
        }
        sf_sbt_track_fit(t, t->Rb, t->Tb);
        sf_sbt_classify(t, NULL, &sigma);
        k = complete_inliers(t);
    }
    t->needed = hypotheses_needed((double)k / t->ncomplete);
    return best;
}

/* Step 1: the consensus; leaves the best hypothesis in Rb, Tb. Returns the
 * subset solves made; 0 when none succeeded. */
static int consensus(sb_tracks *t, uint64_t seed, int *made)
{
    const size_t cam = sizeof(double) * 9 * (size_t)t->nf, tr = sizeof(double) * 3 * (size_t)t->nf;
    double best = HUGE_VAL;
    int h, found = 0;
    sf_rng rng;
    sf_rng_seed(&rng, seed);
    for (h = 0; h < t->o->robust_hypotheses; ++h) {
        double score;
        draw_subset(t, &rng);
        if (!usable(sf_sbt_solve_subset(t, t->pick, SB_ROBUST_SUBSET, &t->o_subset, NULL))) continue;
        sf_sbt_track_fit(t, t->Rs, t->Ts);
        score = trimmed_score(t);
        if (score < best) {
            best = score;
            found = 1;
            memcpy(t->Rb, t->Rs, cam);
            memcpy(t->Tb, t->Ts, tr);
            best = locally_optimise(t, best);
        }
        if (found && h + 1 >= SB_MIN_HYPOTHESES && (double)(h + 1) >= t->needed) { ++h; break; }
    }
    *made = h;
    return found;
}

/* Steps 1-3 from the generator seeded by `seed`. */
static subsfm_status robust_attempt(sb_tracks *t, uint64_t seed, subsfm_sb_report *rep, int *hypotheses,
                                    double *sigma)
{
    const size_t cam = sizeof(double) * 9 * (size_t)t->nf, tr = sizeof(double) * 3 * (size_t)t->nf;
    subsfm_status st, last = SUBSFM_ERR_NO_CONVERGENCE;
    int solves, k, have = 0;
    if (consensus(t, seed, hypotheses)) {
        sf_sbt_track_fit(t, t->Rb, t->Tb);
        sf_sbt_classify(t, NULL, sigma);
    } else {
        memset(t->inl, 1, (size_t)t->np); /* no hypothesis: start from every track */
    }
    /* Step 3: solve on the complete inliers until the set is stable. */
    for (solves = 0; solves < SB_ROBUST_MAX_SOLVES; ++solves) {
        k = complete_inliers(t);
        if (k < SUBSFM_SB_MIN_POINTS) break;
        st = sf_sbt_solve_subset(t, t->pick, k, t->o, rep);
        if (!usable(st) && !have) /* the paper's path, as the consensus solved them */
            st = sf_sbt_solve_subset(t, t->pick, k, &t->o_local, rep);
        if (!usable(st)) {
            if (!have) last = st;
            break;
        }
        last = st;
        have = 1;
        memcpy(t->Rb, t->Rs, cam);
        memcpy(t->Tb, t->Ts, tr);
        memcpy(t->keep, t->inl, (size_t)t->np);
        sf_sbt_track_fit(t, t->Rs, t->Ts);
        sf_sbt_classify(t, NULL, sigma);
        if (memcmp(t->keep, t->inl, (size_t)t->np) == 0) break;
    }
    if (!have) return last;
    /* the cameras of the last inlier solve and the mask they give */
    memcpy(t->Rs, t->Rb, cam);
    memcpy(t->Ts, t->Tb, tr);
    sf_sbt_track_fit(t, t->Rs, t->Ts);
    sf_sbt_classify(t, NULL, sigma);
    /* an answer is only as good as the tracks it rests on: a final mask
     * below the solver's floor is no consensus (a window with a stationary
     * frame and one gross entry gave 1 inlier of 32 here, OK and residual
     * 5.5e-5 over that one track) */
    if (complete_inliers(t) < SUBSFM_SB_MIN_POINTS) return SB_NO_CONSENSUS;
    return last;
}

/* A best hypothesis whose inliers cannot be solved (their set still holds a
 * track that fits no positive depth, 3 of 100 windows at 30% outliers) is
 * another draw's chance: up to SB_ROBUST_ATTEMPTS consensus runs from seeds
 * derived from opts->seed (deterministic); *hypotheses counts them all. */
subsfm_status sf_sbt_robust(sb_tracks *t, subsfm_sb_report *rep, int *hypotheses, double *sigma)
{
    subsfm_status st = SUBSFM_ERR_NO_CONVERGENCE;
    int attempt, made = 0;
    *hypotheses = 0;
    for (attempt = 0; attempt < SB_ROBUST_ATTEMPTS; ++attempt) {
        st = robust_attempt(t, t->o->seed + SB_SEED_STRIDE * (uint64_t)attempt, rep, &made, sigma);
        *hypotheses += made;
        if (st == SB_NO_CONSENSUS) return SUBSFM_ERR_NO_CONVERGENCE; /* the inliers' own fit leaves too few */
        if (usable(st)) break;
    }
    return st;
}

/* ---- The outlier test of robust = SUBSFM_SB_ROBUST_AUTO ------------------------------ */

/* log Q(x; 2m), Q the upper tail P(chi^2_2m > x) of the chi-square
 * distribution with an even number 2m of degrees of freedom:
 *     Q(x; 2m) = exp(-h) sum_{j<m} h^j / j!,  h = x / 2
 * (Abramowitz and Stegun, "Handbook of Mathematical Functions", 26.4.21),
 * summed forward for h < 1 and from its largest term h^(m-1) / (m-1)!
 * down otherwise, so that nothing overflows (log is the one libm call). */
static double chi2_log_upper_tail(double x, int m)
{
    const double h = 0.5 * x;
    double sum = 1.0, term = 1.0, log_top = 0.0;
    int j;
    if (!(h > 0.0)) return 0.0;
    if (h < 1.0) {
        for (j = 1; j < m; ++j) {
            term *= h / j;
            sum += term;
        }
        return -h + log(sum);
    }
    for (j = m - 1; j >= 1; --j) {
        log_top += log(h) - log((double)j);
        term *= j / h;
        sum += term;
    }
    return -h + log_top + log(sum);
}

/* The median of chi^2_2m: Q(x; 2m) = 1/2 by bisection (Q decreases). */
static double chi2_median(int m)
{
    const double half = log(0.5);
    double lo = 0.0, hi = 2.0 * m + 10.0 * sqrt(2.0 * m) + 10.0;
    int it;
    for (it = 0; it < 60; ++it) {
        double mid = 0.5 * (lo + hi);
        if (chi2_log_upper_tail(mid, m) > half) lo = mid;
        else hi = mid;
    }
    return 0.5 * (lo + hi);
}

/* The misfit of track p with inverse depth w under the cameras R, T (public
 * layouts): its image residuals e_i (frame-i observation minus the projection
 * of the frame-0 ray point x_p - w T^i under (1)) over its k observed moving
 * frames carry the noise of frame 0 in every frame, about with covariance
 * sigma^2 (I + 1 1^T) (x 2 coordinates), as in the whitening of H D W; the
 * misfit is their whitened sum of squares (Sherman-Morrison)
 *     e^T (I + 1 1^T)^(-1) e = sum |e_i|^2 - |sum e_i|^2 / (k + 1),
 * HUGE_VAL when the point is behind an observing camera. */
static double whitened_misfit(const double *x, const unsigned char *visible, int nf, int np,
                              const double *R, const double *T, double w, int p)
{
    const double *x0 = x + 2 * (size_t)p;
    double sum = 0.0, e0 = 0.0, e1 = 0.0;
    int i, k = 0;
    for (i = 1; i < nf; ++i) {
        const double *u = x + ((size_t)i * np + p) * 2;
        double a[3], b[3], s, d0, d1;
        if (visible != NULL && !visible[(size_t)i * np + p]) continue;
        sf_sbt_ray_and_baseline(a, b, R + 9 * (size_t)i, T + 3 * (size_t)i, x0);
        s = a[2] - w * b[2];
        if (!(s > 0.0)) return HUGE_VAL;
        d0 = (a[0] - w * b[0]) / s - u[0];
        d1 = (a[1] - w * b[1]) / s - u[1];
        sum += d0 * d0 + d1 * d1;
        e0 += d0;
        e1 += d1;
        ++k;
    }
    sum -= (e0 * e0 + e1 * e1) / (k + 1);
    return sum == sum && sum < HUGE_VAL ? (sum > 0.0 ? sum : 0.0) : HUGE_VAL;
}

void sf_sbt_misfits(double *ss, const double *x, const unsigned char *visible, int nf, int np,
                    const double *R, const double *T, const double *zeta)
{
    int p;
    for (p = 0; p < np; ++p) ss[p] = whitened_misfit(x, visible, nf, np, R, T, zeta[p], p);
}

/* The test (include/subsfm.h, robust = SUBSFM_SB_ROBUST_AUTO): under the
 * clean-track model with image noise sigma per coordinate, the whitened
 * misfit ss[p] / sigma^2 of a track with k observed moving frames is about
 * chi^2 with the 2k degrees of freedom of its residual coordinates (its
 * fitted depth takes one: the test errs on the side of not firing). sigma^2
 * is estimated robustly as the median over the tracks of ss[p] /
 * median(chi^2_2k) (floored at SB_SIGMA_FLOOR^2: noise-free windows), and the
 * window is suspected when the smallest tail probability Q(ss[p] / sigma^2;
 * 2k) falls below SB_TRIGGER_FALSE_ALARM / n (a Bonferroni bound over the n
 * counted tracks: a clean window fires with about that chance). */
int sf_sbt_outliers_suspected(const double *ss, const int *frames, int np, int nf, double *scratch)
{
    double *median_of = scratch, *ratio = scratch + nf, sigma2, least = 0.0, limit;
    int k, p, n = 0;
    for (k = 1; k < nf; ++k) median_of[k] = chi2_median(k);
    for (p = 0; p < np; ++p) {
        k = frames != NULL ? frames[p] : nf - 1;
        if (k >= 1) ratio[n++] = ss[p] / median_of[k];
    }
    if (n == 0) return 0;
    sigma2 = sf_sb_kth_smallest(ratio, (size_t)n, (size_t)n / 2);
    if (!(sigma2 > SB_SIGMA_FLOOR * SB_SIGMA_FLOOR)) sigma2 = SB_SIGMA_FLOOR * SB_SIGMA_FLOOR;
    limit = log(SB_TRIGGER_FALSE_ALARM / n);
    for (p = 0; p < np; ++p) {
        k = frames != NULL ? frames[p] : nf - 1;
        if (k < 1) continue;
        if (!(ss[p] < HUGE_VAL)) return 1;
        {
            double lq = chi2_log_upper_tail(ss[p] / sigma2, k);
            if (lq < least) least = lq;
        }
    }
    return least < limit;
}
