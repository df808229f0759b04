/* Compiled terms of the out-of-distribution score: the hot path of ebrake_estimator.ood.OodModel.
 *
 * Linked into one library with mc_kernel.c by the package's setup.py and called through ctypes from
 * ood.py, whose docstrings define each term and whose numpy_terms does the same operations in the same
 * order (the path without a C compiler). Per window of n interleaved (slip, friction) pairs:
 * terms[0] = envelope, terms[1] = Burckhardt misfit, terms[2] = family misfit. The same work in numpy
 * was about 15 calls on (n,), (F, n) and (L, n) arrays per window, most of its time call overhead.
 */
#include <math.h>
#include <stdint.h>

#define MAX_PAIRS 256 /* the median needs the window's excesses in a scratch array */

int64_t ebrake_ood_max_pairs(void) { return MAX_PAIRS; }

/* np.interp on an increasing grid for x already clipped to [grid[0], grid[points - 1]]. */
static double interp(double x, const double *grid, const double *values, int64_t points)
{
    if (x >= grid[points - 1])
        return values[points - 1];
    int64_t lo = 0, hi = points - 1; /* grid[lo] <= x < grid[hi] */
    while (hi - lo > 1) {
        const int64_t mid = lo + (hi - lo) / 2;
        if (grid[mid] <= x)
            lo = mid;
        else
            hi = mid;
    }
    if (x == grid[lo])
        return values[lo];
    const double slope = (values[lo + 1] - values[lo]) / (grid[lo + 1] - grid[lo]);
    return slope * (x - grid[lo]) + values[lo];
}

/* Median as numpy takes it: the middle value, or the mean of the two middle values for an even count. */
static double median(double *v, int64_t n)
{
    for (int64_t i = 1; i < n; ++i) {
        const double key = v[i];
        int64_t j = i - 1;
        while (j >= 0 && v[j] > key) {
            v[j + 1] = v[j];
            --j;
        }
        v[j + 1] = key;
    }
    return n % 2 ? v[n / 2] : (v[n / 2 - 1] + v[n / 2]) / 2.0;
}

static double envelope(const double *x, int64_t pairs, const double *grid, const double *low, const double *high,
                       int64_t points, double mu_tolerance, double slip_high, double slip_tolerance)
{
    double excess[MAX_PAIRS];
    for (int64_t i = 0; i < pairs; ++i) {
        const double slip = x[2 * i], mu = x[2 * i + 1];
        const double inside = fmin(fmax(slip, grid[0]), grid[points - 1]);
        const double lo = interp(inside, grid, low, points), hi = interp(inside, grid, high, points);
        const double mu_excess = fmax(fmax(lo - mu, mu - hi), 0.0) / mu_tolerance;
        const double slip_excess = fmax(slip - slip_high, 0.0) / slip_tolerance;
        excess[i] = fmax(mu_excess, slip_excess);
    }
    return median(excess, pairs);
}

/* Least squares mu ~ b1 (1 - exp(-b2 lambda)) - b3 lambda, linear in (b1, b3), for each b2: best RMS residual. */
static double misfit(const double *x, int64_t pairs, const double *fit_b2, int64_t fits, double fit_scale)
{
    if (fits == 0)
        return 0.0;
    double best = INFINITY;
    for (int64_t k = 0; k < fits; ++k) {
        double ff = 0.0, fg = 0.0, gg = 0.0, fy = 0.0, gy = 0.0, yy = 0.0;
        for (int64_t i = 0; i < pairs; ++i) {
            const double lam = x[2 * i], mu = x[2 * i + 1];
            const double f = 1.0 - exp(-fit_b2[k] * lam), g = -lam;
            ff += f * f;
            fg += f * g;
            gg += g * g;
            fy += f * mu;
            gy += g * mu;
            yy += mu * mu;
        }
        const double det = ff * gg - fg * fg;
        const double safe = fabs(det) > 1e-300 ? det : INFINITY; /* degenerate: b = 0, residual yy */
        const double b1 = (gg * fy - fg * gy) / safe, b3 = (ff * gy - fg * fy) / safe;
        best = fmin(best, fmax(yy - b1 * fy - b3 * gy, 0.0));
    }
    return sqrt(best / (double)pairs) / fit_scale;
}

/* RMS residual to the nearest (b1, b2, b3) row of the library. */
static double family(const double *x, int64_t pairs, const double *library, int64_t curves, double library_scale)
{
    if (curves == 0)
        return 0.0;
    double best = INFINITY;
    for (int64_t c = 0; c < curves; ++c) {
        const double b1 = library[3 * c], b2 = library[3 * c + 1], b3 = library[3 * c + 2];
        double sum = 0.0;
        for (int64_t i = 0; i < pairs; ++i) {
            const double lam = x[2 * i];
            const double r = x[2 * i + 1] - (b1 * (1.0 - exp(-b2 * lam)) - b3 * lam);
            sum += r * r;
        }
        best = fmin(best, sum / (double)pairs);
    }
    return sqrt(best) / library_scale;
}

/* terms (count, 3) for windows x (count, 2 pairs); returns 0, or 1 when pairs is outside [1, MAX_PAIRS]. */
int ebrake_ood_terms(const double *x, int64_t count, int64_t pairs, const double *grid, const double *low,
                     const double *high, int64_t points, double mu_tolerance, double slip_high, double slip_tolerance,
                     const double *fit_b2, int64_t fits, double fit_scale, const double *library, int64_t curves,
                     double library_scale, double *terms)
{
    if (pairs < 1 || pairs > MAX_PAIRS)
        return 1;
    for (int64_t w = 0; w < count; ++w) {
        const double *xw = x + 2 * pairs * w;
        terms[3 * w] = envelope(xw, pairs, grid, low, high, points, mu_tolerance, slip_high, slip_tolerance);
        terms[3 * w + 1] = misfit(xw, pairs, fit_b2, fits, fit_scale);
        terms[3 * w + 2] = family(xw, pairs, library, curves, library_scale);
    }
    return 0;
}
