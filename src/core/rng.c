/* rng.c - xoshiro256** seeded by splitmix64 (public-domain algorithms by
 * S. Vigna and D. Blackman), with uniform and normal deviates. */
#include "core.h"
#include <math.h>

static uint64_t splitmix64(uint64_t *x)
{
    uint64_t z = (*x += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}

static uint64_t rotl(uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }

void sf_rng_seed(sf_rng *r, uint64_t seed)
{
    uint64_t x = seed;
    int i;
    for (i = 0; i < 4; ++i) r->s[i] = splitmix64(&x);
}

uint64_t sf_rng_next(sf_rng *r)
{
    uint64_t *s = r->s;
    const uint64_t result = rotl(s[1] * 5, 7) * 9;
    const uint64_t t = s[1] << 17;
    s[2] ^= s[0];
    s[3] ^= s[1];
    s[1] ^= s[2];
    s[0] ^= s[3];
    s[2] ^= t;
    s[3] = rotl(s[3], 45);
    return result;
}

double sf_rng_uniform(sf_rng *r)
{
    return (double)(sf_rng_next(r) >> 11) * (1.0 / 9007199254740992.0); /* 2^-53 */
}

double sf_rng_uniform_in(sf_rng *r, double lo, double hi)
{
    return lo + (hi - lo) * sf_rng_uniform(r);
}

double sf_rng_normal(sf_rng *r)
{
    const double two_pi = 6.283185307179586476925286766559;
    double u1 = 1.0 - sf_rng_uniform(r); /* in (0, 1]: log is finite */
    double u2 = sf_rng_uniform(r);
    return sqrt(-2.0 * log(u1)) * cos(two_pi * u2);
}

void sf_rng_unit_vector3(sf_rng *r, double v[3])
{
    /* Uniform on the sphere: z uniform in [-1, 1], azimuth uniform (Archimedes). */
    const double two_pi = 6.283185307179586476925286766559;
    double z = sf_rng_uniform_in(r, -1.0, 1.0);
    double phi = two_pi * sf_rng_uniform(r);
    double s = sqrt(1.0 - z * z);
    v[0] = s * cos(phi);
    v[1] = s * sin(phi);
    v[2] = z;
}
