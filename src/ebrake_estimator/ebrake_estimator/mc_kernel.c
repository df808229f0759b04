/* Compiled MC-dropout passes of a window: the hot path of ebrake_estimator.mc_dropout.McDropoutPredictor.
 *
 * Built by the package's setup.py (with ood_kernel.c, into one library beside mc_kernel.py) and called
 * through ctypes from mc_kernel.py, which documents the layouts and holds the numpy equivalent. One call
 * does a whole window: the deterministic first layer in double, the raw draws of the mask generator
 * (numpy's SFC64, step for step), S stochastic passes in float and the moments. Compile it with
 * -ffp-contract=off, as setup.py does: an FMA rounds a product and a sum once, not twice, so contracted
 * code would give other bits on CPUs with FMA than without, and than the numpy path, which rounds as
 * this code does (the signs of h1 even decide how many uniforms a window consumes).
 */
#include <math.h>
#include <stdint.h>

#define BLOCK 64 /* passes computed together: a (H, BLOCK) float block stays in L1 (7.7 kB at H = 30) */

/* The caller sizes the activation scratch (2 x H x BLOCK floats) from this, so the two cannot disagree. */
int64_t ebrake_mc_block(void) { return BLOCK; }

void ebrake_mc_fill_raw(uint64_t *state, uint64_t *out, int64_t count)
{
    uint64_t a = state[0], b = state[1], c = state[2], w = state[3];
    for (int64_t i = 0; i < count; ++i) {
        const uint64_t tmp = a + b + w++;
        a = b ^ (b >> 11);
        b = c + (c << 3);
        c = ((c << 24) | (c >> 40)) + tmp;
        out[i] = tmp;
    }
    state[0] = a;
    state[1] = b;
    state[2] = c;
    state[3] = w;
}

/* Returns 0, or 1 for a non-finite input (then nothing is drawn). result = (mean, 1/S variance, window slip). */
int ebrake_mc_predict_window(const double *x, int64_t n_in, float *out, int64_t samples, const double *w1,
                             const double *b1, int64_t hidden, const float *weights, int64_t n_layers,
                             const uint16_t *thresholds, uint64_t *state, uint64_t *raw, float *acts, float *folded,
                             double *result)
{
    double window_slip = 0.0;
    for (int64_t i = 0; i < n_in; ++i) {
        if (!isfinite(x[i]))
            return 1;
        if (i % 2 == 0)
            window_slip += x[i];
    }
    window_slip /= (double)(n_in / 2);

    /* Inactive ReLU units are zero whatever their mask, so only the K active ones get masks and weights. */
    double h1[hidden];
    int64_t active[hidden];
    int64_t k = 0;
    for (int64_t j = 0; j < hidden; ++j) {
        double acc = b1[j];
        for (int64_t i = 0; i < n_in; ++i)
            acc += x[i] * w1[i * hidden + j];
        if (acc > 0.0) {
            h1[k] = acc;
            active[k] = j;
            ++k;
        }
    }
    const int64_t total = (k + hidden * (n_layers - 1)) * samples;
    ebrake_mc_fill_raw(state, raw, (total + 3) / 4);
    const uint16_t *uniforms = (const uint16_t *)raw; /* little-endian: four 16-bit uniforms per draw, low first */

    const int64_t stride = hidden + 1; /* row length of a stochastic Linear: weights, then the bias */
    const int64_t layer_size = hidden * stride;
    const int64_t rows0 = n_layers > 1 ? hidden : 1;
    const float *w0 = weights;
    /* (mask * h1) W^T = mask (diag(h1) W^T): h1 folds into the first stochastic layer's weights. */
    for (int64_t kk = 0; kk < k; ++kk)
        for (int64_t j = 0; j < rows0; ++j)
            folded[kk * hidden + j] = (float)(h1[kk] * w0[j * stride + active[kk]]);

    float keep[BLOCK];
    for (int64_t s0 = 0; s0 < samples; s0 += BLOCK) {
        const int64_t nb = samples - s0 < BLOCK ? samples - s0 : BLOCK;
        float *a = acts;
        for (int64_t j = 0; j < rows0; ++j) {
            const float bias = w0[j * stride + hidden];
            for (int64_t s = 0; s < nb; ++s)
                a[j * BLOCK + s] = bias;
        }
        for (int64_t kk = 0; kk < k; ++kk) {
            const uint16_t *u = uniforms + kk * samples + s0;
            for (int64_t s = 0; s < nb; ++s)
                keep[s] = u[s] >= thresholds[0] ? 1.0f : 0.0f;
            for (int64_t j = 0; j < rows0; ++j) {
                const float f = folded[kk * hidden + j];
                float *restrict aj = a + j * BLOCK;
                for (int64_t s = 0; s < nb; ++s)
                    aj[s] += f * keep[s];
            }
        }
        int64_t offset = k * samples;
        for (int64_t layer = 1; layer < n_layers; ++layer) {
            a = acts + ((layer - 1) % 2) * hidden * BLOCK;
            float *b = acts + (layer % 2) * hidden * BLOCK;
            const uint16_t threshold = thresholds[layer];
            /* ReLU and dropout in one select: the unit passes when positive and kept. */
            for (int64_t j = 0; j < hidden; ++j) {
                const uint16_t *u = uniforms + offset + j * samples + s0;
                float *restrict aj = a + j * BLOCK;
                for (int64_t s = 0; s < nb; ++s)
                    aj[s] = (aj[s] > 0.0f) & (u[s] >= threshold) ? aj[s] : 0.0f;
            }
            offset += hidden * samples;
            const float *w = weights + layer * layer_size;
            const int64_t rows = layer < n_layers - 1 ? hidden : 1;
            for (int64_t j = 0; j < rows; ++j) {
                const float bias = w[j * stride + hidden];
                for (int64_t s = 0; s < nb; ++s)
                    b[j * BLOCK + s] = bias;
            }
            for (int64_t i = 0; i < hidden; ++i) {
                const float *restrict ai = a + i * BLOCK;
                for (int64_t j = 0; j < rows; ++j) {
                    const float wji = w[j * stride + i];
                    float *restrict bj = b + j * BLOCK;
                    for (int64_t s = 0; s < nb; ++s)
                        bj[s] += wji * ai[s];
                }
            }
        }
        const float *last = acts + ((n_layers - 1) % 2) * hidden * BLOCK;
        for (int64_t s = 0; s < nb; ++s)
            out[s0 + s] = last[s];
    }
    /* Moments in double about the first pass: exact differences, and exactly 0 for a constant output. */
    const double first = out[0];
    double sum_d = 0.0, sum_d2 = 0.0;
    for (int64_t s = 0; s < samples; ++s) {
        const double d = (double)out[s] - first;
        sum_d += d;
        sum_d2 += d * d;
    }
    const double shift = sum_d / (double)samples;
    const double variance = sum_d2 / (double)samples - shift * shift;
    result[0] = first + shift;
    result[1] = variance > 0.0 ? variance : 0.0; /* rounding can leave a few 1e-20 below 0 */
    result[2] = window_slip;
    return 0;
}

/* ebrake_mc_predict_window on each of `count` windows in turn; passes into the rows of out (count x S),
 * or all into its first row when out_rows is 1. results: count x 3. Returns the index + 1 of the first
 * non-finite window (nothing drawn for it or after it), or 0. */
int64_t ebrake_mc_predict_windows(const double *x, int64_t count, int64_t n_in, float *out, int64_t out_rows,
                                  int64_t samples, const double *w1, const double *b1, int64_t hidden,
                                  const float *weights, int64_t n_layers, const uint16_t *thresholds, uint64_t *state,
                                  uint64_t *raw, float *acts, float *folded, double *results)
{
    for (int64_t i = 0; i < count; ++i) {
        float *row = out + (out_rows > 1 ? i * samples : 0);
        if (ebrake_mc_predict_window(x + i * n_in, n_in, row, samples, w1, b1, hidden, weights, n_layers, thresholds,
                                     state, raw, acts, folded, results + 3 * i))
            return i + 1;
    }
    return 0;
}
