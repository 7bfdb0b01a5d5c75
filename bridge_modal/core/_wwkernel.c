/*
 * Compiled kernel of counting.CountingSystem: the Wittrick–Williams count J(ω) and the
 * pole-free characteristic function F(ω) of one layout at a batch of trial frequencies, and,
 * given right-hand sides, the solution of the condensed system (for mode shapes).
 *
 * It does what the numpy path in counting.py does — same section functions (section.py), same
 * rigid-link unknowns for short sections, same condensed vehicles, same block-tridiagonal
 * storage — except that the blocks, at their own sizes, are eliminated one after another along
 * the deck (block L D L^T, each block factored without pivoting) instead of by cyclic
 * reduction: both are congruences, so the inertia is the same. The numpy path stays as the reference; tests check that both agree.
 *
 * Plain C with pointer arguments, loaded through ctypes: no Python or numpy headers needed.
 */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#define SMALL_LAMBDA 1.5
#define N_TERMS 10
#define TINY 2.2250738585072014e-308

/* Power series in z = λ⁴ of N1…N6 and D = Δ/λ⁴, as passed from section._SERIES (terms × 7). */
static void section_functions(double lam, const double *series, double F[6], double *dsc,
                              double *dz) {
    if (lam < SMALL_LAMBDA) {
        double z = lam * lam * lam * lam, ser[7] = {0, 0, 0, 0, 0, 0, 0};
        for (int t = N_TERMS - 1; t >= 0; t--)
            for (int k = 0; k < 7; k++) ser[k] = ser[k] * z + series[t * 7 + k];
        for (int k = 0; k < 6; k++) F[k] = ser[k] / ser[6];
        *dsc = z * ser[6] / cosh(lam);
        *dz = ser[6];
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
        *dz = 0.0;
    }
}

static int64_t clamped_count(double lam, double dsc) {
    int64_t i = (int64_t)floor(lam / M_PI);
    double parity = (i % 2 == 0) ? 1.0 : -1.0;
    double sg = (dsc > 0) - (dsc < 0);
    return i - (int64_t)floor((1.0 - parity * sg) / 2.0);
}

/* L D L^T without pivoting of the symmetric s×s block A (row-major, both triangles given),
 * in place: D on the diagonal, L (unit) strictly below it. Accumulates the negative-pivot count,
 * ln|pivot| and the sign. A zero pivot is replaced by the smallest normal number and marks the
 * determinant zero. */
static void ldl_factor(double *A, int s, int64_t *neg, double *logabs, double *sign) {
    for (int k = 0; k < s; k++) {
        double d = A[k * s + k];
        for (int m = 0; m < k; m++) d -= A[k * s + m] * A[k * s + m] * A[m * s + m];
        if (d < 0) (*neg)++;
        if (d == 0.0) {
            *sign = 0.0;
            *logabs = -INFINITY;
            d = TINY;
        } else {
            *logabs += log(fabs(d));
            if (d < 0) *sign = -*sign;
        }
        A[k * s + k] = d;
        for (int i = k + 1; i < s; i++) {
            double v = A[i * s + k];
            for (int m = 0; m < k; m++) v -= A[i * s + m] * A[k * s + m] * A[m * s + m];
            A[i * s + k] = v / d;
        }
    }
}

/* Solve (L D L^T) v = b in place, with the factors of ldl_factor. */
static void ldl_solve(const double *F, int s, double *v) {
    for (int i = 0; i < s; i++)
        for (int m = 0; m < i; m++) v[i] -= F[i * s + m] * v[m];
    for (int i = 0; i < s; i++) v[i] /= F[i * s + i];
    for (int i = s - 1; i >= 0; i--)
        for (int m = i + 1; m < s; m++) v[i] -= F[m * s + i] * v[m];
}

/* Rigid-link bases (section._LINK), row-major 4×4: kind 1 = child right, 2 = child left. */
static const double LINK[2][16] = {
    {1, 0, 0, 0, 0, 1, 0, 0, 1, 1, 1, 0, 0, 1, 0, 1},
    {1, 0, 1, -1, 0, 1, 0, 1, 0, 0, 1, 0, 0, 0, 0, 1},
};

static void section_matrix(double lam, double L, double EI, int64_t kind, const double *series,
                           const double *short_series, double *K, int64_t *j0, double *lf,
                           double *sg) {
    double F[6], dsc, dz, Kn[16], Kt[16];
    section_functions(lam, series, F, &dsc, &dz);
    *j0 += clamped_count(lam, dsc);
    *lf += log(fabs(dsc));
    if (dsc < 0) *sg = -*sg; else if (dsc == 0) *sg = 0;
    /* Nondimensional unknowns (w1, Lθ1, w2, Lθ2). */
    Kn[0] = F[0]; Kn[1] = F[1]; Kn[2] = -F[3]; Kn[3] = F[4];
    Kn[4] = F[1]; Kn[5] = F[2]; Kn[6] = -F[4]; Kn[7] = F[5];
    Kn[8] = -F[3]; Kn[9] = -F[4]; Kn[10] = F[0]; Kn[11] = -F[1];
    Kn[12] = F[4]; Kn[13] = F[5]; Kn[14] = -F[1]; Kn[15] = F[2];
    if (kind == 0) {
        memcpy(Kt, Kn, sizeof Kt);
    } else if (lam < SMALL_LAMBDA) {
        /* Exact series of G^T Kn G: the rigid-body terms cancelled in rational arithmetic. */
        double z = lam * lam * lam * lam;
        const double *ss = short_series + (kind - 1) * N_TERMS * 16;
        for (int e = 0; e < 16; e++) {
            double acc = 0.0;
            for (int t = N_TERMS - 1; t >= 0; t--) acc = acc * z + ss[t * 16 + e];
            Kt[e] = acc / dz;
        }
    } else {
        const double *G = LINK[kind - 1];
        for (int i = 0; i < 4; i++)
            for (int j = 0; j < 4; j++) {
                double acc = 0.0;
                for (int a = 0; a < 4; a++)
                    for (int b = 0; b < 4; b++) acc += G[a * 4 + i] * Kn[a * 4 + b] * G[b * 4 + j];
                Kt[i * 4 + j] = acc;
            }
    }
    const double P[4] = {1.0, L, 1.0, L};
    const double c = EI / (L * L * L);
    for (int i = 0; i < 4; i++)
        for (int j = 0; j < 4; j++) K[i * 4 + j] = c * Kt[i * 4 + j] * P[i] * P[j];
}

/* Flat index of entry (row la of group ga, column lb of group ga or ga+1) in the per-ω layout:
 * D blocks at doff, then E blocks (group g rows × group g+1 columns) at dsize + eoff. */
static inline int64_t flat_index(int64_t ga, int64_t la, int64_t lb, int64_t same,
                                 const int64_t *fill, const int64_t *doff, const int64_t *eoff,
                                 int64_t dsize) {
    return same ? doff[ga] + la * fill[ga] + lb : dsize + eoff[ga] + la * fill[ga + 1] + lb;
}

int ww_evaluate(
    int64_t nb, const double *omegas,
    int64_t ns, const double *L, const double *EI, const double *mu4,
    const int64_t *sec_kind, const double *short_series, const double *series,
    int64_t n_se, const int64_t *se_sec, const int64_t *se_comp, const int64_t *se_g,
    const int64_t *se_a, const int64_t *se_b, const int64_t *se_same, const double *se_scale,
    int64_t nv, const double *om2, const double *phiphi, const double *ka,
    int64_t n_ve, const int64_t *ve_veh, const int64_t *ve_comp, const int64_t *ve_g,
    const int64_t *ve_a, const int64_t *ve_b, const int64_t *ve_same, const double *ve_scale,
    int64_t n_terms, const int64_t *wt_g, const int64_t *wt_l, const double *wt_f,
    const int64_t *host, const double *phi_w,
    int64_t ng, const int64_t *gsize, double pole_near,
    int64_t *count, double *logf, double *signf,
    int64_t nrhs, const double *rhs, double *x) {
    /* Static layout (what rhs and x use) and the per-ω one, which adds the explicit vehicle
     * modes at the end of their host group. */
    int64_t *fill = malloc(sizeof(int64_t) * (ng > 0 ? ng : 1) * 5);
    char *near = malloc(nv > 0 ? nv * 4 : 1);
    if (!fill || !near) { free(fill); free(near); return -2; }
    int64_t *doff = fill + ng, *eoff = fill + 2 * ng, *coff = fill + 3 * ng, *coff0 = fill + 4 * ng;
    int64_t n_cond = 0, max_fill = 0;
    for (int64_t g = 0; g < ng; g++) { coff0[g] = n_cond; n_cond += gsize[g]; }
    int64_t cap_store = 0, cap_w = 0, cap_y = 0;
    double *store = NULL, *Wall = NULL, *y = NULL;
    double *ksec = malloc(sizeof(double) * (ns > 0 ? ns * 16 : 1));
    double *keff = malloc(sizeof(double) * (nv > 0 ? nv * 4 : 1));
    /* Work arrays of the Schur update, sized to the largest group met so far. */
    int64_t cap_s = 0;
    double *T = NULL, *tmp = NULL;
    int *cols = NULL;
    int rc = 0;
    if (!ksec || !keff) { rc = -2; goto done; }
    for (int64_t b = 0; b < nb; b++) {
        double w = omegas[b], sq = sqrt(fabs(w)), w2 = w * w;
        int64_t j0 = 0;
        double lf = 0.0, sg = 1.0;
        /* Which vehicle modes are near their pole at this ω. */
        for (int64_t g = 0; g < ng; g++) fill[g] = gsize[g];
        for (int64_t v = 0; v < nv; v++)
            for (int k = 0; k < 4; k++) {
                double gap = om2[4 * v + k] - w2;
                near[4 * v + k] = fabs(gap) < pole_near * w2 && host[v] >= 0;
                if (near[4 * v + k]) fill[host[v]]++;
            }
        int64_t dsize = 0, esize = 0, ncw = 0;
        max_fill = 0;
        for (int64_t g = 0; g < ng; g++) {
            doff[g] = dsize; dsize += fill[g] * fill[g];
            coff[g] = ncw; ncw += fill[g];
            if (fill[g] > max_fill) max_fill = fill[g];
        }
        for (int64_t g = 0; g + 1 < ng; g++) { eoff[g] = esize; esize += fill[g] * fill[g + 1]; }
        if (max_fill > cap_s) {
            free(T); free(tmp); free(cols);
            cap_s = max_fill;
            T = malloc(sizeof(double) * cap_s * cap_s);
            tmp = malloc(sizeof(double) * cap_s);
            cols = malloc(sizeof(int) * cap_s);
            if (!T || !tmp || !cols) { rc = -2; goto done; }
        }
        int64_t stride = dsize + esize;
        if (stride > cap_store) { free(store); cap_store = 2 * stride; store = malloc(sizeof(double) * cap_store); }
        if (dsize > cap_w) { free(Wall); cap_w = 2 * dsize; Wall = malloc(sizeof(double) * cap_w); }
        if (nrhs > 0 && ncw * nrhs > cap_y) { free(y); cap_y = 2 * ncw * nrhs; y = malloc(sizeof(double) * cap_y); }
        if (!store || !Wall || (nrhs > 0 && !y)) { rc = -2; goto done; }

        for (int64_t i = 0; i < ns; i++)
            section_matrix(L[i] * sq * mu4[i], L[i], EI[i], sec_kind[i], series, short_series,
                           ksec + 16 * i, &j0, &lf, &sg);
        memset(store, 0, sizeof(double) * stride);
        for (int64_t e = 0; e < n_se; e++)
            store[flat_index(se_g[e], se_a[e], se_b[e], se_same[e], fill, doff, eoff, dsize)] +=
                ksec[16 * se_sec[e] + se_comp[e]] * se_scale[e];
        int64_t *extra = coff0;   /* reuse: running count of explicit modes per group */
        int64_t *run = malloc(sizeof(int64_t) * (ng > 0 ? ng : 1));
        if (!run) { rc = -2; goto done; }
        for (int64_t g = 0; g < ng; g++) run[g] = gsize[g];
        (void)extra;
        for (int64_t v = 0; v < nv; v++) {
            double rg[4];
            for (int k = 0; k < 4; k++) {
                double gap = om2[4 * v + k] - w2;
                if (near[4 * v + k]) { rg[k] = 0.0; continue; }   /* counted by its pivot */
                if (gap < 0) { j0++; sg = -sg; }
                if (gap == 0) { sg = 0; lf = -INFINITY; gap = TINY; }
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
            /* Explicit modes: unknown q with pivot ω_k² − ω², coupled to the wheels by
             * −k_a φ_ak through each wheel's terms. */
            for (int k = 0; k < 4; k++) {
                if (!near[4 * v + k]) continue;
                int64_t gq = host[v], lq = run[gq]++;
                store[doff[gq] + lq * fill[gq] + lq] += om2[4 * v + k] - w2;
                for (int a = 0; a < 2; a++) {
                    double c = -ka[2 * v + a] * phi_w[8 * v + 4 * a + k];
                    for (int64_t t = 0; t < n_terms; t++) {
                        int64_t idx = (2 * v + a) * n_terms + t;
                        int64_t gt = wt_g[idx];
                        if (gt < 0 || wt_f[idx] == 0.0) continue;
                        double val = c * wt_f[idx];
                        int64_t lt = wt_l[idx];
                        if (gt == gq) {
                            store[doff[gq] + lt * fill[gq] + lq] += val;
                            store[doff[gq] + lq * fill[gq] + lt] += val;
                        } else {                                  /* gt == gq - 1 */
                            store[dsize + eoff[gt] + lt * fill[gq] + lq] += val;
                        }
                    }
                }
            }
        }
        free(run);
        for (int64_t e = 0; e < n_ve; e++)
            store[flat_index(ve_g[e], ve_a[e], ve_b[e], ve_same[e], fill, doff, eoff, dsize)] +=
                keff[4 * ve_veh[e] + ve_comp[e]] * ve_scale[e];

        /* Block L D L^T along the deck: each group's block, less the Schur complement of the
         * groups before it, is factored as L D L^T (no pivoting; the pivots' signs are the
         * inertia). The coupling E to the previous group has few nonzero columns, so the
         * Schur term E^T S⁻¹ E is formed from solves for those columns only. */
        int64_t neg = 0;
        double logdet = 0.0, sdet = 1.0;
        if (nrhs > 0) {
            for (int64_t i = 0; i < ncw * nrhs; i++) y[i] = 0.0;
            for (int64_t g = 0; g < ng; g++)
                for (int64_t l = 0; l < gsize[g]; l++)
                    for (int64_t r = 0; r < nrhs; r++)
                        y[(coff[g] + l) * nrhs + r] = rhs[(b * n_cond + coff0[g] + l) * nrhs + r];
        }
        for (int64_t g = 0; g < ng; g++) {
            const int s = (int)fill[g];
            double *F = Wall + doff[g];                       /* L (strict lower) and D (diag) */
            memcpy(F, store + doff[g], sizeof(double) * s * s);
            if (g > 0) {
                const int p = (int)fill[g - 1];
                const double *E = store + dsize + eoff[g - 1];    /* p × s */
                const double *Fp = Wall + doff[g - 1];
                int nc = 0;
                for (int j = 0; j < s; j++) {
                    int nz = 0;
                    for (int i = 0; i < p && !nz; i++) nz = E[i * s + j] != 0.0;
                    if (nz) cols[nc++] = j;
                }
                /* Z = S_{g-1}⁻¹ E[:, cols]  (p × nc), by the previous group's factors. */
                for (int c = 0; c < nc; c++) {
                    for (int i = 0; i < p; i++) tmp[i] = E[i * s + cols[c]];
                    ldl_solve(Fp, p, tmp);
                    for (int i = 0; i < p; i++) T[i * cap_s + c] = tmp[i];
                }
                for (int a = 0; a < nc; a++)                 /* S[cols, cols] -= E^T Z */
                    for (int c = 0; c < nc; c++) {
                        double acc = 0.0;
                        for (int i = 0; i < p; i++) acc += E[i * s + cols[a]] * T[i * cap_s + c];
                        F[cols[a] * s + cols[c]] -= acc;
                    }
                for (int64_t r = 0; r < nrhs; r++) {         /* y_g -= E^T S_{g-1}⁻¹ y_{g-1} */
                    for (int i = 0; i < p; i++) tmp[i] = y[(coff[g - 1] + i) * nrhs + r];
                    ldl_solve(Fp, p, tmp);
                    for (int c = 0; c < nc; c++) {
                        double acc = 0.0;
                        for (int i = 0; i < p; i++) acc += E[i * s + cols[c]] * tmp[i];
                        y[(coff[g] + cols[c]) * nrhs + r] -= acc;
                    }
                }
            }
            ldl_factor(F, s, &neg, &logdet, &sdet);
        }
        if (nrhs > 0) {
            /* Back substitution: x_g = S_g⁻¹ (y_g - E_g x_{g+1}), in place in y. */
            for (int64_t g = ng - 1; g >= 0; g--) {
                const int s = (int)fill[g];
                for (int64_t r = 0; r < nrhs; r++) {
                    for (int i = 0; i < s; i++) {
                        double acc = y[(coff[g] + i) * nrhs + r];
                        if (g + 1 < ng) {
                            const int q = (int)fill[g + 1];
                            const double *E = store + dsize + eoff[g];
                            for (int k = 0; k < q; k++)
                                acc -= E[i * q + k] * y[(coff[g + 1] + k) * nrhs + r];
                        }
                        tmp[i] = acc;
                    }
                    ldl_solve(Wall + doff[g], s, tmp);
                    for (int i = 0; i < s; i++) y[(coff[g] + i) * nrhs + r] = tmp[i];
                }
            }
            for (int64_t g = 0; g < ng; g++)
                for (int64_t l = 0; l < gsize[g]; l++)
                    for (int64_t r = 0; r < nrhs; r++)
                        x[(b * n_cond + coff0[g] + l) * nrhs + r] = y[(coff[g] + l) * nrhs + r];
        }
        count[b] = j0 + neg;
        logf[b] = lf + logdet;
        signf[b] = sg * sdet;
    }
done:
    free(fill); free(near); free(store); free(ksec); free(keff); free(Wall); free(y);
    free(T); free(tmp); free(cols);
    return rc;
}

/* The layout's static arguments in one struct, built once per layout on the Python side
 * (counting.CountingSystem._c_layout), so that a call passes three pointers instead of ~50
 * arguments: the fields are ww_evaluate's, in its order, each 8 bytes (no padding). */
typedef struct {
    int64_t ns; const double *L, *EI, *mu4; const int64_t *sec_kind;
    const double *short_series, *series;
    int64_t n_se; const int64_t *se_sec, *se_comp, *se_g, *se_a, *se_b, *se_same;
    const double *se_scale;
    int64_t nv; const double *om2, *phiphi, *ka;
    int64_t n_ve; const int64_t *ve_veh, *ve_comp, *ve_g, *ve_a, *ve_b, *ve_same;
    const double *ve_scale;
    int64_t n_terms; const int64_t *wt_g, *wt_l; const double *wt_f; const int64_t *host;
    const double *phi_w;
    int64_t ng; const int64_t *gsize; double pole_near;
} ww_layout;

/* Version of the calling convention; counting.py refuses a library with another. */
int ww_abi_version(void) { return 2; }

int ww_evaluate_layout(const ww_layout *y, int64_t nb, const double *omegas, int64_t *count,
                       double *logf, double *signf, int64_t nrhs, const double *rhs,
                       double *x) {
    return ww_evaluate(nb, omegas, y->ns, y->L, y->EI, y->mu4, y->sec_kind, y->short_series,
                       y->series, y->n_se, y->se_sec, y->se_comp, y->se_g, y->se_a, y->se_b,
                       y->se_same, y->se_scale, y->nv, y->om2, y->phiphi, y->ka, y->n_ve,
                       y->ve_veh, y->ve_comp, y->ve_g, y->ve_a, y->ve_b, y->ve_same,
                       y->ve_scale, y->n_terms, y->wt_g, y->wt_l, y->wt_f, y->host, y->phi_w,
                       y->ng, y->gsize, y->pole_near, count, logf, signf, nrhs, rhs, x);
}
