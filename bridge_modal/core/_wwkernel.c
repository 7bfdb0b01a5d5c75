/*
 * Compiled kernel of counting.CountingSystem.evaluate: the Wittrick–Williams count J(ω) and the
 * pole-free characteristic function F(ω) of one layout at a batch of trial frequencies.
 *
 * It does exactly what the numpy path in counting.py does (same section functions, same
 * condensed vehicles, same block-tridiagonal storage), except that the blocks are eliminated
 * one after another along the deck (block L D L^T) instead of by cyclic reduction: both are
 * congruences, so the inertia is the same, and in C the sequential sweep is the cheaper one.
 * The numpy path stays as the reference; tests check that both agree.
 *
 * Plain C with pointer arguments, loaded through ctypes: no Python or numpy headers needed.
 */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#define SMALL_LAMBDA 1.5
#define N_TERMS 10
#define MAX_S 64

static void section_functions(double lam, const double *series, double F[6], double *dsc) {
    if (lam < SMALL_LAMBDA) {
        double z = lam * lam * lam * lam, zp = 1.0, ser[7] = {0, 0, 0, 0, 0, 0, 0};
        for (int t = 0; t < N_TERMS; t++) {
            for (int k = 0; k < 7; k++) ser[k] += zp * series[t * 7 + k];
            zp *= z;
        }
        for (int k = 0; k < 6; k++) F[k] = ser[k] / ser[6];
        *dsc = z * ser[6] / cosh(lam);
    } else {
        double c = cos(lam), s = sin(lam), e = exp(-2.0 * lam);
        double t = (1.0 - e) / (1.0 + e), h = 2.0 * exp(-lam) / (1.0 + e);
        double ct = c * t, sh = s * h, d = h - c;
        double l2 = lam * lam, l3 = l2 * lam;
        F[0] = l3 * (ct + s) / d;
        F[1] = l2 * (s * t) / d;
        F[2] = lam * (s - ct) / d;
        F[3] = l3 * (sh + t) / d;
        F[4] = l2 * (1.0 - c * h) / d;
        F[5] = lam * (t - sh) / d;
        *dsc = d;
    }
}

static int64_t clamped_count(double lam, double dsc) {
    int64_t i = (int64_t)floor(lam / M_PI);
    double parity = (i % 2 == 0) ? 1.0 : -1.0;
    double sg = (dsc > 0) - (dsc < 0);
    return i - (int64_t)floor((1.0 - parity * sg) / 2.0);
}

/* Gauss–Jordan without pivoting of the s×s block A (row-major), in place into inv.
 * Accumulates the negative-pivot count, ln|pivot| and the sign. */
static void gauss_jordan(double *A, double *inv, int s, int64_t *neg, double *logabs,
                         double *sign) {
    memset(inv, 0, sizeof(double) * s * s);
    for (int i = 0; i < s; i++) inv[i * s + i] = 1.0;
    for (int k = 0; k < s; k++) {
        double p = A[k * s + k];
        if (p < 0) (*neg)++;
        if (p == 0.0) {
            *sign = 0.0;
            *logabs = -INFINITY;
            p = 2.2250738585072014e-308;
        } else {
            *logabs += log(fabs(p));
            if (p < 0) *sign = -*sign;
        }
        double r = 1.0 / p;
        for (int j = 0; j < s; j++) {
            A[k * s + j] *= r;
            inv[k * s + j] *= r;
        }
        for (int i = 0; i < s; i++) {
            if (i == k) continue;
            double f = A[i * s + k];
            if (f == 0.0) continue;
            for (int j = 0; j < s; j++) {
                A[i * s + j] -= f * A[k * s + j];
                inv[i * s + j] -= f * inv[k * s + j];
            }
        }
    }
}

int ww_evaluate(
    int64_t nb, const double *omegas,
    int64_t ns, const double *L, const double *EI, const double *mu4, const double *series,
    int64_t n_se, const int64_t *se_sec, const int64_t *se_comp, const int64_t *se_flat,
    const double *se_scale,
    int64_t n_pad, const int64_t *pad_flat,
    int64_t nv, const double *om2, const double *phiphi, const double *ka, double log_scale_v,
    int64_t n_ve, const int64_t *ve_veh, const int64_t *ve_comp, const int64_t *ve_flat,
    int64_t ng, int64_t s,
    int64_t *count, double *logf, double *signf) {
    if (s > MAX_S) return -1;
    int64_t d_size = ng * s * s;
    int64_t stride = d_size + (ng > 1 ? (ng - 1) * s * s : 0);
    double *store = malloc(sizeof(double) * (stride > 0 ? stride : 1));
    double *ksec = malloc(sizeof(double) * (ns > 0 ? ns * 16 : 1));
    double *keff = malloc(sizeof(double) * (nv > 0 ? nv * 4 : 1));
    double S[MAX_S * MAX_S], W[MAX_S * MAX_S], T[MAX_S * MAX_S];
    if (!store || !ksec || !keff) {
        free(store); free(ksec); free(keff);
        return -2;
    }
    for (int64_t b = 0; b < nb; b++) {
        double w = omegas[b], sq = sqrt(fabs(w)), w2 = w * w;
        int64_t j0 = 0;
        double lf = 0.0, sg = 1.0;
        for (int64_t i = 0; i < ns; i++) {
            double lam = L[i] * sq * mu4[i], F[6], dsc;
            section_functions(lam, series, F, &dsc);
            j0 += clamped_count(lam, dsc);
            lf += log(fabs(dsc));
            if (dsc < 0) sg = -sg; else if (dsc == 0) sg = 0;
            double a = EI[i] / (L[i] * L[i] * L[i]), bb = EI[i] / (L[i] * L[i]), c = EI[i] / L[i];
            double k11 = a * F[0], k12 = bb * F[1], k13 = -a * F[3], k14 = bb * F[4];
            double k22 = c * F[2], k23 = -bb * F[4], k24 = c * F[5], k34 = -bb * F[1];
            double *K = ksec + 16 * i;
            K[0] = k11; K[1] = k12; K[2] = k13; K[3] = k14;
            K[4] = k12; K[5] = k22; K[6] = k23; K[7] = k24;
            K[8] = k13; K[9] = k23; K[10] = k11; K[11] = k34;
            K[12] = k14; K[13] = k24; K[14] = k34; K[15] = k22;
        }
        memset(store, 0, sizeof(double) * stride);
        for (int64_t e = 0; e < n_se; e++)
            store[se_flat[e]] += ksec[16 * se_sec[e] + se_comp[e]] * se_scale[e];
        for (int64_t e = 0; e < n_pad; e++) store[pad_flat[e]] += 1.0;
        for (int64_t v = 0; v < nv; v++) {
            double rg[4];
            for (int k = 0; k < 4; k++) {
                double gap = om2[4 * v + k] - w2;
                if (gap < 0) { j0++; sg = -sg; }
                if (gap == 0) { sg = 0; lf = -INFINITY; gap = 2.2250738585072014e-308; }
                else lf += log(fabs(gap));
                rg[k] = 1.0 / gap;
            }
            for (int ab = 0; ab < 4; ab++) {
                int a = ab / 2, bq = ab % 2;
                const double *pp = phiphi + 16 * v + 4 * ab;
                double ainv = pp[0] * rg[0] + pp[1] * rg[1] + pp[2] * rg[2] + pp[3] * rg[3];
                double kv = -ka[2 * v + a] * ka[2 * v + bq] * ainv;
                if (a == bq) kv += ka[2 * v + a];
                keff[4 * v + ab] = kv;
            }
        }
        if (nv > 0) lf += log_scale_v;
        for (int64_t e = 0; e < n_ve; e++) store[ve_flat[e]] += keff[4 * ve_veh[e] + ve_comp[e]];
        /* Block L D L^T along the deck. */
        int64_t neg = 0;
        double logdet = 0.0, sdet = 1.0;
        for (int64_t g = 0; g < ng; g++) {
            memcpy(S, store + g * s * s, sizeof(double) * s * s);
            if (g > 0) {
                const double *E = store + d_size + (g - 1) * s * s;   /* rows g-1, cols g */
                for (int i = 0; i < s; i++)           /* T = W E */
                    for (int j = 0; j < s; j++) {
                        double acc = 0.0;
                        for (int k = 0; k < s; k++) acc += W[i * s + k] * E[k * s + j];
                        T[i * s + j] = acc;
                    }
                for (int i = 0; i < s; i++)           /* S -= E^T T */
                    for (int j = 0; j < s; j++) {
                        double acc = 0.0;
                        for (int k = 0; k < s; k++) acc += E[k * s + i] * T[k * s + j];
                        S[i * s + j] -= acc;
                    }
            }
            gauss_jordan(S, W, (int)s, &neg, &logdet, &sdet);
        }
        count[b] = j0 + neg;
        logf[b] = lf + logdet;
        signf[b] = sg * sdet;
    }
    free(store); free(ksec); free(keff);
    return 0;
}
