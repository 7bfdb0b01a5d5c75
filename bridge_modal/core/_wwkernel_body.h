/* Template body of the counting kernel; see _wwkernel.c. Expects real, FN, and the math
 * functions COS, SIN, EXP, COSH, FLOOR, LOG, FABS, SQRT to be defined. */
/* Power series in z = λ⁴ of N1…N6 (numerators with their leading power of λ divided out) and
 * of D = Δ/λ⁴, built once from the Taylor series of sin, cos, sinh, cosh in long double. */
#ifndef DEG
#define DEG 48
#endif
static real FN(SER)[N_TERMS][7];
static int FN(ser_ready) = 0;

static void FN(build_series)(void) {
    real ts[DEG + 1], tc[DEG + 1], tsh[DEG + 1], tch[DEG + 1], fact = ((real)1);
    for (int k = 0; k <= DEG; k++) {
        if (k > 0) fact *= (real)k;
        ts[k] = tc[k] = tsh[k] = tch[k] = ((real)0);
        if (k % 2 == 1) { tsh[k] = ((real)1) / fact; ts[k] = (((k - 1) / 2) % 2 ? -((real)1) : ((real)1)) / fact; }
        else { tch[k] = ((real)1) / fact; tc[k] = ((k / 2) % 2 ? -((real)1) : ((real)1)) / fact; }
    }
    real num[7][DEG + 1];
    for (int k = 0; k <= DEG; k++) {
        real cS = 0, sC = 0, sS = 0, cC = 0;
        for (int i = 0; i <= k; i++) {
            cS += tc[i] * tsh[k - i];
            sC += ts[i] * tch[k - i];
            sS += ts[i] * tsh[k - i];
            cC += tc[i] * tch[k - i];
        }
        num[0][k] = cS + sC;
        num[1][k] = sS;
        num[2][k] = sC - cS;
        num[3][k] = ts[k] + tsh[k];
        num[4][k] = tch[k] - tc[k];
        num[5][k] = tsh[k] - ts[k];
        num[6][k] = (k == 0 ? ((real)1) : ((real)0)) - cC;
    }
    const int power[7] = {1, 2, 3, 1, 2, 3, 4};
    for (int t = 0; t < N_TERMS; t++)
        for (int j = 0; j < 7; j++) FN(SER)[t][j] = num[j][power[j] + 4 * t];
    FN(ser_ready) = 1;
}

static void FN(section_functions)(real lam, real F[6], real *dsc) {
    if (lam < SMALL_LAMBDA) {
        real z = lam * lam * lam * lam, ser[7] = {0, 0, 0, 0, 0, 0, 0};
        for (int t = N_TERMS - 1; t >= 0; t--)
            for (int k = 0; k < 7; k++) ser[k] = ser[k] * z + FN(SER)[t][k];
        for (int k = 0; k < 6; k++) F[k] = ser[k] / ser[6];
        *dsc = z * ser[6] / COSH(lam);
    } else {
        /* Closed forms in double in both builds: only short sections (small λ, series
         * above) have the huge entries whose consistency needs long double. */
        double ld_ = (double)lam;
        double c = cos(ld_), s = sin(ld_), e = exp(-2.0 * ld_);
        double t = (1.0 - e) / (1.0 + e), h = 2.0 * exp(-ld_) / (1.0 + e);
        double ct = c * t, sh = s * h, d = h - c;
        double l2 = ld_ * ld_, l3 = l2 * ld_;
        F[0] = l3 * (ct + s) / d;
        F[1] = l2 * (s * t) / d;
        F[2] = ld_ * (s - ct) / d;
        F[3] = l3 * (sh + t) / d;
        F[4] = l2 * (1.0 - c * h) / d;
        F[5] = ld_ * (t - sh) / d;
        *dsc = d;
    }
}

static int64_t FN(clamped_count)(real lam, real dsc) {
    int64_t i = (int64_t)FLOOR(lam / M_PI);
    real parity = (i % 2 == 0) ? 1.0 : -1.0;
    real sg = (dsc > 0) - (dsc < 0);
    return i - (int64_t)FLOOR((1.0 - parity * sg) / 2.0);
}

/* Gauss–Jordan without pivoting of the s×s block A (row-major), in place into inv.
 * Accumulates the negative-pivot count, ln|pivot| and the sign. */
static void FN(gauss_jordan)(real *A, real *inv, int s, int64_t *neg, real *logabs,
                         real *sign) {
    memset(inv, 0, sizeof(real) * s * s);
    for (int i = 0; i < s; i++) inv[i * s + i] = 1.0;
    for (int k = 0; k < s; k++) {
        real p = A[k * s + k];
        if (p < 0) (*neg)++;
        if (p == 0.0) {
            *sign = 0.0;
            *logabs = -INFINITY;
            p = 2.2250738585072014e-308;
        } else {
            *logabs += LOG(FABS(p));
            if (p < 0) *sign = -*sign;
        }
        real r = 1.0 / p;
        for (int j = 0; j < s; j++) {
            A[k * s + j] *= r;
            inv[k * s + j] *= r;
        }
        for (int i = 0; i < s; i++) {
            if (i == k) continue;
            real f = A[i * s + k];
            if (f == 0.0) continue;
            for (int j = 0; j < s; j++) {
                A[i * s + j] -= f * A[k * s + j];
                inv[i * s + j] -= f * inv[k * s + j];
            }
        }
    }
}

int FN(ww_evaluate)(
    int64_t nb, const double *omegas,
    int64_t ns, const double *L, const double *EI, const double *mu4, const double *series,
    int64_t n_se, const int64_t *se_sec, const int64_t *se_comp, const int64_t *se_flat,
    const double *se_scale,
    int64_t n_pad, const int64_t *pad_flat,
    int64_t nv, const double *om2, const double *phiphi, const double *ka, double log_scale_v,
    int64_t n_ve, const int64_t *ve_veh, const int64_t *ve_comp, const int64_t *ve_flat,
    const double *ve_scale,
    int64_t ng, const int64_t *gsize, const int64_t *doff, const int64_t *eoff,
    const int64_t *coff, int64_t stride, int64_t n_cond,
    int64_t *count, double *logf, double *signf,
    int64_t nrhs, const double *rhs, double *x) {
    for (int64_t g = 0; g < ng; g++) if (gsize[g] > MAX_S) return -1;
    if (!FN(ser_ready)) FN(build_series)();
    (void)series;
    int64_t d_size = ng > 0 ? doff[ng - 1] + gsize[ng - 1] * gsize[ng - 1] : 0;
    real *store = malloc(sizeof(real) * (stride > 0 ? stride : 1));
    real *ksec = malloc(sizeof(real) * (ns > 0 ? ns * 16 : 1));
    real *keff = malloc(sizeof(real) * (nv > 0 ? nv * 4 : 1));
    /* All pivot-block inverses are kept for the back substitution of a solve. */
    real *Wall = malloc(sizeof(real) * (d_size > 0 ? d_size : 1));
    real *y = malloc(sizeof(real) * (nrhs > 0 ? n_cond * nrhs : 1));
    real S[MAX_S * MAX_S], T[MAX_S * MAX_S], tmp[MAX_S];
    if (!store || !ksec || !keff || !Wall || !y) {
        free(store); free(ksec); free(keff); free(Wall); free(y);
        return -2;
    }
    for (int64_t b = 0; b < nb; b++) {
        real w = omegas[b], sq = SQRT(FABS(w)), w2 = w * w;
        int64_t j0 = 0;
        real lf = 0.0, sg = 1.0;
        for (int64_t i = 0; i < ns; i++) {
            real lam = L[i] * sq * mu4[i], F[6], dsc;
            FN(section_functions)(lam, F, &dsc);
            j0 += FN(clamped_count)(lam, dsc);
            lf += LOG(FABS(dsc));
            if (dsc < 0) sg = -sg; else if (dsc == 0) sg = 0;
            real a = EI[i] / (L[i] * L[i] * L[i]), bb = EI[i] / (L[i] * L[i]), c = EI[i] / L[i];
            real k11 = a * F[0], k12 = bb * F[1], k13 = -a * F[3], k14 = bb * F[4];
            real k22 = c * F[2], k23 = -bb * F[4], k24 = c * F[5], k34 = -bb * F[1];
            real *K = ksec + 16 * i;
            K[0] = k11; K[1] = k12; K[2] = k13; K[3] = k14;
            K[4] = k12; K[5] = k22; K[6] = k23; K[7] = k24;
            K[8] = k13; K[9] = k23; K[10] = k11; K[11] = k34;
            K[12] = k14; K[13] = k24; K[14] = k34; K[15] = k22;
        }
        memset(store, 0, sizeof(real) * stride);
        for (int64_t e = 0; e < n_se; e++)
            store[se_flat[e]] += ksec[16 * se_sec[e] + se_comp[e]] * se_scale[e];
        for (int64_t e = 0; e < n_pad; e++) store[pad_flat[e]] += 1.0;
        for (int64_t v = 0; v < nv; v++) {
            real rg[4];
            for (int k = 0; k < 4; k++) {
                real gap = om2[4 * v + k] - w2;
                if (gap < 0) { j0++; sg = -sg; }
                if (gap == 0) { sg = 0; lf = -INFINITY; gap = 2.2250738585072014e-308; }
                else lf += LOG(FABS(gap));
                rg[k] = 1.0 / gap;
            }
            for (int ab = 0; ab < 4; ab++) {
                int a = ab / 2, bq = ab % 2;
                const double *pp = phiphi + 16 * v + 4 * ab;
                real ainv = pp[0] * rg[0] + pp[1] * rg[1] + pp[2] * rg[2] + pp[3] * rg[3];
                real kv = -ka[2 * v + a] * ka[2 * v + bq] * ainv;
                if (a == bq) kv += ka[2 * v + a];
                keff[4 * v + ab] = kv;
            }
        }
        if (nv > 0) lf += log_scale_v;
        for (int64_t e = 0; e < n_ve; e++) store[ve_flat[e]] += keff[4 * ve_veh[e] + ve_comp[e]] * ve_scale[e];
        /* Block L D L^T along the deck; with right-hand sides, forward elimination too. */
        int64_t neg = 0;
        real logdet = 0.0, sdet = 1.0;
        if (nrhs > 0)
            for (int64_t i = 0; i < n_cond * nrhs; i++) y[i] = rhs[b * n_cond * nrhs + i];
        for (int64_t g = 0; g < ng; g++) {
            const int s = (int)gsize[g];
            memcpy(S, store + doff[g], sizeof(real) * s * s);
            if (g > 0) {
                const int p = (int)gsize[g - 1];
                const real *E = store + d_size + eoff[g - 1];   /* p × s: rows g-1, cols g */
                const real *W = Wall + doff[g - 1];              /* p × p */
                for (int i = 0; i < p; i++)           /* T = W E  (p × s) */
                    for (int j = 0; j < s; j++) {
                        real acc = 0.0;
                        for (int k = 0; k < p; k++) acc += W[i * p + k] * E[k * s + j];
                        T[i * s + j] = acc;
                    }
                for (int i = 0; i < s; i++)           /* S -= E^T T */
                    for (int j = 0; j < s; j++) {
                        real acc = 0.0;
                        for (int k = 0; k < p; k++) acc += E[k * s + i] * T[k * s + j];
                        S[i * s + j] -= acc;
                    }
                for (int64_t r = 0; r < nrhs; r++)    /* y_g -= T^T y_{g-1} */
                    for (int j = 0; j < s; j++) {
                        real acc = 0.0;
                        for (int k = 0; k < p; k++) acc += T[k * s + j] * y[(coff[g - 1] + k) * nrhs + r];
                        y[(coff[g] + j) * nrhs + r] -= acc;
                    }
            }
            FN(gauss_jordan)(S, Wall + doff[g], s, &neg, &logdet, &sdet);
        }
        if (nrhs > 0) {
            /* Back substitution: x_g = W_g (y_g - E_g x_{g+1}). */
            double *xb = x + b * n_cond * nrhs;
            for (int64_t g = ng - 1; g >= 0; g--) {
                const int s = (int)gsize[g];
                const real *W = Wall + doff[g];
                for (int64_t r = 0; r < nrhs; r++) {
                    for (int i = 0; i < s; i++) {
                        real acc = y[(coff[g] + i) * nrhs + r];
                        if (g + 1 < ng) {
                            const int q = (int)gsize[g + 1];
                            const real *E = store + d_size + eoff[g];
                            for (int k = 0; k < q; k++) acc -= E[i * q + k] * xb[(coff[g + 1] + k) * nrhs + r];
                        }
                        tmp[i] = acc;
                    }
                    for (int i = 0; i < s; i++) {
                        real acc = 0.0;
                        for (int k = 0; k < s; k++) acc += W[i * s + k] * tmp[k];
                        xb[(coff[g] + i) * nrhs + r] = (double)acc;
                    }
                }
            }
        }
        count[b] = j0 + neg;
        logf[b] = lf + logdet;
        signf[b] = sg * sdet;
    }
    free(store); free(ksec); free(keff); free(Wall); free(y);
    return 0;
}
