/*
 * Compiled kernel of counting.CountingSystem: the Wittrick–Williams count J(ω) and the
 * pole-free characteristic function F(ω) of one layout at a batch of trial frequencies, and,
 * given right-hand sides, the solution of the condensed system (for mode shapes).
 *
 * It does what the numpy path in counting.py does — same section functions (section.py), same
 * rigid-link unknowns for short sections, same condensed vehicles, same block-tridiagonal
 * storage — except that the blocks, at their own sizes, are eliminated one after another along
 * the deck (block L D L^T, each block factored without pivoting) instead of by cyclic
 * reduction: both are congruences, so the inertia is the same. The numpy path stays as the
 * reference; tests check that both agree.
 *
 * Besides the evaluation (ww_evaluate_layout): the layout's index maps (ww_index_maps); the
 * root search of spectrum.find_roots, stages 2 and 3, in one call (ww_roots); dF/dz of every
 * section (ww_section_derivatives, for the modes' kinetic energy); mode shapes on a sample
 * grid (ww_sample_shapes); mode vectors at simple roots (ww_mode_vectors) and the modes as
 * the solver reports them, energies, samples and scale included (ww_mode_set).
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

/* ln|Π x| accumulated as a running product with its binary exponent taken out now and then:
 * a log per factor (sections, vehicle modes, pivots) was a third of an evaluation. */
typedef struct { double m; int64_t e; int zero; } ww_logacc;

static inline void acc_mul(ww_logacc *a, double x) {
    if (x == 0.0) { a->zero = 1; return; }
    a->m *= fabs(x);
    if (a->m > 0x1p+500 || a->m < 0x1p-500) {
        int ex;
        a->m = frexp(a->m, &ex);
        a->e += ex;
    }
}

static inline double acc_log(const ww_logacc *a) {
    return a->zero ? -INFINITY : log(a->m) + (double)a->e * M_LN2;
}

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
        double c = cos(lam), s = sin(lam), e1 = exp(-lam), e = e1 * e1;
        double t = (1.0 - e) / (1.0 + e), h = 2.0 * e1 / (1.0 + e);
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

/* i − ½[1 − (−1)^i sgn Δ], i = floor(λ/π) (λ ≥ 0, so truncation is the floor): one less
 * than i exactly when (−1)^i and sgn Δ disagree. */
static int64_t clamped_count(double lam, double dsc) {
    int64_t i = (int64_t)(lam / M_PI);
    int odd = (int)(i & 1);
    return i - ((odd ? dsc > 0 : dsc < 0) ? 1 : 0);
}

/* L D L^T without pivoting of the symmetric s×s block A (row-major, both triangles given),
 * in place: D on the diagonal, L (unit) strictly below it. Accumulates the negative-pivot count,
 * ln|pivot| and the sign. A zero pivot is replaced by the smallest normal number and marks the
 * determinant zero. */
static void ldl_factor(double *A, int s, int64_t *neg, ww_logacc *logabs, double *sign) {
    for (int k = 0; k < s; k++) {
        double d = A[k * s + k];
        for (int m = 0; m < k; m++) d -= A[k * s + m] * A[k * s + m] * A[m * s + m];
        if (d < 0) (*neg)++;
        if (d == 0.0) {
            *sign = 0.0;
            logabs->zero = 1;
            d = TINY;
        } else {
            acc_mul(logabs, d);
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
                           const double *short_series, double *K, int64_t *j0, ww_logacc *lf,
                           double *sg) {
    double F[6], dsc, dz, Kn[16], Kt[16];
    section_functions(lam, series, F, &dsc, &dz);
    *j0 += clamped_count(lam, dsc);
    acc_mul(lf, dsc);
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

/* store[index of entry e] += src[width·id[e] + comp[e]]·scale[e] for each entry. Without
 * explicit vehicle modes the blocks have their static sizes, and the flat indices were
 * computed once per layout (flat0); otherwise (flat0 NULL) they follow the per-ω sizes. */
static void scatter(double *store, int64_t n, const int64_t *flat0, const int64_t *g,
                    const int64_t *a, const int64_t *b, const int64_t *same, const double *src,
                    int width, const int64_t *id, const int64_t *comp, const double *scale,
                    const int64_t *fill, const int64_t *doff, const int64_t *eoff,
                    int64_t dsize) {
    if (flat0)
        for (int64_t e = 0; e < n; e++)
            store[flat0[e]] += src[width * id[e] + comp[e]] * scale[e];
    else
        for (int64_t e = 0; e < n; e++)
            store[flat_index(g[e], a[e], b[e], same[e], fill, doff, eoff, dsize)] +=
                src[width * id[e] + comp[e]] * scale[e];
}

/* Work arrays of an evaluation, kept across calls by a caller that evaluates one trial
 * frequency at a time (the root search): allocating them per call cost ~20 % there. */
typedef struct {
    int64_t *fill, *run; char *near; double *ksec, *keff, *store, *Wall, *y, *T, *tmp;
    int *cols;
    int64_t cap_fill, cap_run, cap_nv, cap_ns, cap_keff, cap_store, cap_w, cap_y, cap_s;
} ww_work;

static void work_free(ww_work *ws) {
    free(ws->fill); free(ws->run); free(ws->near); free(ws->ksec); free(ws->keff);
    free(ws->store); free(ws->Wall); free(ws->y); free(ws->T); free(ws->tmp); free(ws->cols);
    memset(ws, 0, sizeof *ws);
}

/* Make *buf hold at least need elements of size bytes, keeping its contents (capacity in
 * *cap, doubled as needed); 0 on success. */
static int grow(void **buf, int64_t *cap, int64_t need, size_t size) {
    if (need <= *cap && *buf) return 0;
    int64_t c = *cap > 0 ? *cap : 1;
    while (c < need) c *= 2;
    void *grown = realloc(*buf, size * c);
    if (!grown) return -2;
    *buf = grown;
    *cap = c;
    return 0;
}

/* A layout's static arguments in one struct, built once per layout on the Python side
 * (counting.CountingSystem._c_arguments, class _Layout: the same fields in the same order,
 * each 8 bytes, no padding). */
typedef struct {
    int64_t ns; const double *L, *EI, *mu4; const int64_t *sec_kind;
    const double *short_series, *series;
    int64_t n_se; const int64_t *se_sec, *se_comp, *se_g, *se_a, *se_b, *se_same;
    const double *se_scale; const int64_t *se_flat0;
    int64_t nv; const double *om2, *phiphi, *ka;
    int64_t n_ve; const int64_t *ve_veh, *ve_comp, *ve_g, *ve_a, *ve_b, *ve_same;
    const double *ve_scale; const int64_t *ve_flat0;
    int64_t n_terms; const int64_t *wt_g, *wt_l; const double *wt_f; const int64_t *host;
    const double *phi_w;
    int64_t ng; const int64_t *gsize; double pole_near;
} ww_layout;

static int evaluate_ws(ww_work *ws, const ww_layout *lay, int64_t nb, const double *omegas,
                       int64_t *count, double *logf, double *signf, int64_t nrhs,
                       const double *rhs, double *x) {
    const int64_t ns = lay->ns, n_se = lay->n_se, nv = lay->nv, n_ve = lay->n_ve;
    const int64_t n_terms = lay->n_terms, ng = lay->ng;
    const double *L = lay->L, *EI = lay->EI, *mu4 = lay->mu4, *short_series = lay->short_series;
    const double *series = lay->series, *se_scale = lay->se_scale, *om2 = lay->om2;
    const double *phiphi = lay->phiphi, *ka = lay->ka, *ve_scale = lay->ve_scale, *wt_f = lay->wt_f;
    const double *phi_w = lay->phi_w, pole_near = lay->pole_near;
    const int64_t *sec_kind = lay->sec_kind, *se_sec = lay->se_sec, *se_comp = lay->se_comp;
    const int64_t *se_g = lay->se_g, *se_a = lay->se_a, *se_b = lay->se_b, *se_same = lay->se_same;
    const int64_t *se_flat0 = lay->se_flat0, *ve_veh = lay->ve_veh, *ve_comp = lay->ve_comp;
    const int64_t *ve_g = lay->ve_g, *ve_a = lay->ve_a, *ve_b = lay->ve_b, *ve_same = lay->ve_same;
    const int64_t *ve_flat0 = lay->ve_flat0, *wt_g = lay->wt_g, *wt_l = lay->wt_l;
    const int64_t *host = lay->host, *gsize = lay->gsize;
    /* Static layout (what rhs and x use) and the per-ω one, which adds the explicit vehicle
     * modes at the end of their host group. */
    if (grow((void **)&ws->fill, &ws->cap_fill, 5 * ng + 1, sizeof(int64_t))
        || grow((void **)&ws->run, &ws->cap_run, ng + 1, sizeof(int64_t))
        || grow((void **)&ws->near, &ws->cap_nv, 4 * nv + 1, 1)
        || grow((void **)&ws->ksec, &ws->cap_ns, 16 * ns + 1, sizeof(double))
        || grow((void **)&ws->keff, &ws->cap_keff, 4 * nv + 1, sizeof(double)))
        return -2;
    double *keff = ws->keff;
    int64_t *fill = ws->fill;
    char *near = ws->near;
    double *ksec = ws->ksec;
    int64_t *doff = fill + ng, *eoff = fill + 2 * ng, *coff = fill + 3 * ng, *coff0 = fill + 4 * ng;
    int64_t n_cond = 0, max_fill = 0;
    for (int64_t g = 0; g < ng; g++) { coff0[g] = n_cond; n_cond += gsize[g]; }
    double *store = ws->store, *Wall = ws->Wall, *y = ws->y;
    /* Work arrays of the Schur update, sized to the largest group met so far. */
    double *T = ws->T, *tmp = ws->tmp;
    int *cols = ws->cols;
    int rc = 0;
    for (int64_t b = 0; b < nb; b++) {
        double w = omegas[b], sq = sqrt(fabs(w)), w2 = w * w;
        int64_t j0 = 0;
        ww_logacc lf = {1.0, 0, 0};
        double sg = 1.0;
        /* Which vehicle modes are near their pole at this ω. */
        for (int64_t g = 0; g < ng; g++) fill[g] = gsize[g];
        int any_near = 0;
        for (int64_t v = 0; v < nv; v++)
            for (int k = 0; k < 4; k++) {
                double gap = om2[4 * v + k] - w2;
                near[4 * v + k] = fabs(gap) < pole_near * w2 && host[v] >= 0;
                if (near[4 * v + k]) { fill[host[v]]++; any_near = 1; }
            }
        int64_t dsize = 0, esize = 0, ncw = 0;
        max_fill = 0;
        for (int64_t g = 0; g < ng; g++) {
            doff[g] = dsize; dsize += fill[g] * fill[g];
            coff[g] = ncw; ncw += fill[g];
            if (fill[g] > max_fill) max_fill = fill[g];
        }
        for (int64_t g = 0; g + 1 < ng; g++) { eoff[g] = esize; esize += fill[g] * fill[g + 1]; }
        if (max_fill > ws->cap_s || !ws->T) {
            free(ws->T); free(ws->tmp); free(ws->cols);
            ws->cap_s = max_fill > 1 ? max_fill : 1;
            ws->T = malloc(sizeof(double) * ws->cap_s * ws->cap_s);
            ws->tmp = malloc(sizeof(double) * ws->cap_s);
            ws->cols = malloc(sizeof(int) * ws->cap_s);
            if (!ws->T || !ws->tmp || !ws->cols) { ws->cap_s = 0; rc = -2; goto done; }
            T = ws->T; tmp = ws->tmp; cols = ws->cols;
        }
        const int64_t cap_s = ws->cap_s;
        int64_t stride = dsize + esize;
        if (grow((void **)&ws->store, &ws->cap_store, stride, sizeof(double))
            || grow((void **)&ws->Wall, &ws->cap_w, dsize, sizeof(double))
            || (nrhs > 0 && grow((void **)&ws->y, &ws->cap_y, ncw * nrhs, sizeof(double)))) {
            rc = -2;
            goto done;
        }
        store = ws->store; Wall = ws->Wall; y = ws->y;

        for (int64_t i = 0; i < ns; i++)
            section_matrix(L[i] * sq * mu4[i], L[i], EI[i], sec_kind[i], series, short_series,
                           ksec + 16 * i, &j0, &lf, &sg);
        memset(store, 0, sizeof(double) * stride);
        scatter(store, n_se, any_near ? NULL : se_flat0, se_g, se_a, se_b, se_same, ksec, 16,
                se_sec, se_comp, se_scale, fill, doff, eoff, dsize);
        int64_t *run = ws->run;   /* running count of explicit modes per group */
        for (int64_t g = 0; g < ng; g++) run[g] = gsize[g];
        for (int64_t v = 0; v < nv; v++) {
            double rg[4];
            for (int k = 0; k < 4; k++) {
                double gap = om2[4 * v + k] - w2;
                if (near[4 * v + k]) { rg[k] = 0.0; continue; }   /* counted by its pivot */
                if (gap < 0) { j0++; sg = -sg; }
                if (gap == 0) { sg = 0; lf.zero = 1; gap = TINY; }
                else acc_mul(&lf, gap);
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
        scatter(store, n_ve, any_near ? NULL : ve_flat0, ve_g, ve_a, ve_b, ve_same, keff, 4,
                ve_veh, ve_comp, ve_scale, fill, doff, eoff, dsize);

        /* Block L D L^T along the deck: each group's block, less the Schur complement of the
         * groups before it, is factored as L D L^T (no pivoting; the pivots' signs are the
         * inertia). The coupling E to the previous group has few nonzero columns, so the
         * Schur term E^T S⁻¹ E is formed from solves for those columns only. */
        int64_t neg = 0;
        ww_logacc logdet = {1.0, 0, 0};
        double sdet = 1.0;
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
        logf[b] = acc_log(&lf) + acc_log(&logdet);
        signf[b] = sg * sdet;
    }
done:
    return rc;
}


/* Version of the calling convention; counting.py refuses a library with another. */
int ww_abi_version(void) { return 8; }

/* dF_k/dz (z = λ⁴) of the six stiffness functions of a plain section (section.py,
 * stiffness_derivatives): the quotient rule on the series below SMALL_LAMBDA, the closed forms
 * differentiated in λ above it. */
static void section_derivatives(double lam, const double *series, double dF[6]) {
    if (lam < SMALL_LAMBDA) {
        double z = lam * lam * lam * lam, ser[7] = {0}, dser[7] = {0};
        for (int t = N_TERMS - 1; t >= 0; t--)
            for (int k = 0; k < 7; k++) {
                dser[k] = dser[k] * z + ser[k];
                ser[k] = ser[k] * z + series[t * 7 + k];
            }
        for (int k = 0; k < 6; k++)
            dF[k] = (dser[k] * ser[6] - ser[k] * dser[6]) / (ser[6] * ser[6]);
        return;
    }
    double c = cos(lam), s = sin(lam), e = exp(-2.0 * lam);
    double t = (1.0 - e) / (1.0 + e), h = 2.0 * exp(-lam) / (1.0 + e);
    double d = h - c, dd = s - t * h, hh = h * h;
    const double num[6] = {c * t + s, s * t, s - c * t, s * h + t, 1.0 - c * h, t - s * h};
    const double dnum[6] = {c + c * hh - s * t, c * t + s * hh, c + s * t - c * hh,
                            hh + c * h - s * t * h, s * h + c * t * h, hh - c * h + s * t * h};
    const double l2 = lam * lam, l3 = l2 * lam, lp[6] = {l3, l2, lam, l3, l2, lam};
    const int pw[6] = {3, 2, 1, 3, 2, 1};
    for (int k = 0; k < 6; k++)
        dF[k] = lp[k] * (pw[k] / lam * num[k] / d + (dnum[k] * d - num[k] * dd) / (d * d))
                / (4.0 * l3);
}

/* dF/dz of every section of the layout at each ω: out is (nb, sections, 6). With a mode's end
 * values d, -m L d̃ᵀ(dKn/dz)d̃ is the section's ∫ m φ² dx (mode_shapes.deck_kinetic_energy). */
int ww_section_derivatives(const ww_layout *y, int64_t nb, const double *omegas, double *out) {
    for (int64_t b = 0; b < nb; b++) {
        double sq = sqrt(fabs(omegas[b]));
        for (int64_t i = 0; i < y->ns; i++)
            section_derivatives(y->L[i] * sq * y->mu4[i], y->series, out + (b * y->ns + i) * 6);
    }
    return 0;
}

int ww_evaluate_layout(const ww_layout *y, int64_t nb, const double *omegas, int64_t *count,
                       double *logf, double *signf, int64_t nrhs, const double *rhs,
                       double *x) {
    ww_work ws;
    memset(&ws, 0, sizeof ws);
    int rc = evaluate_ws(&ws, y, nb, omegas, count, logf, signf, nrhs, rhs, x);
    work_free(&ws);
    return rc;
}

/* ---- Roots: isolation and polish in one call (spectrum.find_roots, stages 2 and 3) -------- *
 *
 * Given count-proved brackets, every root inside them: a bracket holding several roots is
 * split on the count until each piece holds one (or it is narrower than mult_tol and holds a
 * repeated root); a one-root piece is polished by secant steps on F, safeguarded by the
 * bracket. The count decides which end every new point
 * replaces, so the bracket stays proved at every step, whatever F does: sign F = (-1)^J here,
 * both coming from the same pivots. A root is done when the bracket around it is at most
 * 2·tol wide (relative): once the secant's predicted error is far below tol, one or two points
 * placed at tol from it close the bracket, and the secant of F across that bracket is the root.
 * Evaluations one at a time: in C a trial frequency costs the same alone or in a batch. */

typedef struct { double x, lf, s; int64_t j; } ww_point;

typedef struct {
    const ww_layout *y;
    int64_t evals, fallback, non_monotone, failed, zero;
    ww_work ws;
} ww_search;

static int eval_point(ww_search *c, double x, ww_point *p) {
    p->x = x;
    c->evals++;
    return evaluate_ws(&c->ws, c->y, 1, &x, &p->j, &p->lf, &p->s, 0, NULL, NULL);
}

/* The other roots' estimates that the polish divides out (Ehrlich–Aberth): in a cluster of
 * close roots (identical vehicles, a vehicle mode next to its pole) F is strongly curved
 * between them, and a secant step on F/Π(ω − r_j) goes as far as on an isolated root. */
typedef struct { const double *r; int n; } ww_deflate;

/* G(q) / G(p) with G = F / Π (ω − r_j), from logs and signs (no overflow). */
static double f_ratio(const ww_point *p, const ww_point *q, ww_deflate d) {
    double ratio = p->s * q->s * exp(q->lf - p->lf);
    for (int i = 0; i < d.n; i++) ratio *= (p->x - d.r[i]) / (q->x - d.r[i]);
    return ratio;
}

/* Regula falsi on [a, b], each end's value scaled by exp(w) (no overflow). */
static double falsi(const ww_point *a, const ww_point *b, double wa, double wb) {
    double ref = fmax(a->lf + wa, b->lf + wb);
    double fa = a->s * exp(a->lf + wa - ref), fb = b->s * exp(b->lf + wb - ref);
    double x = b->x - fb * (b->x - a->x) / (fb - fa);
    if (!(isfinite(x) && x > a->x && x < b->x)) x = 0.5 * (a->x + b->x);
    return x;
}

/* Regula falsi on G: values scaled by exp(w) and signed by Π sign(x − r_j). */
static double falsi_signed(const ww_point *a, const ww_point *b, double wa, double wb,
                           ww_deflate d) {
    ww_point ga = *a, gb = *b;
    for (int i = 0; i < d.n; i++) {
        if (a->x < d.r[i]) ga.s = -ga.s;
        if (b->x < d.r[i]) gb.s = -gb.s;
    }
    return falsi(&ga, &gb, wa, wb);
}

/* Place p in the bracket [a, b] by its count: left of the root if J(p) = ja. */
static int take(ww_search *c, const ww_point *p, ww_point *a, ww_point *b, int64_t ja) {
    if (!(p->x > a->x && p->x < b->x)) return 0;
    if (p->j < ja || p->j > ja + 1) c->non_monotone = 1;
    if (p->j <= ja) { *a = *p; return 1; }
    *b = *p;
    return 2;
}

#define POLISH_MAX 100
#define SPLIT_MAX 8
/* Roots divided out of F on each side of a piece. Cars of one class pile dozens of body modes
 * up just below their rigid-ground frequency; undivided, such a pile 1e-4 away curves F across a
 * piece like one root of high multiplicity, and the secant crawls (8 per side: 8–12 steps per
 * root on 20 × 40 m with 100 vehicles; 64: 3–4). */
#define DEFLATE_MAX 64
/* A piece narrower than this (relative) is narrow: regula falsi on its ends, with the other
 * pieces divided out, is a better start than a warm guess (the roots of a pile move by more
 * than their gaps when the traffic moves), and its far end gives the first slope. */
#define NARROW_PIECE 1e-5
#define ESTIMATE_SWEEPS 2

/* One root in [a, b] (J(a) = ja, J(b) = ja + 1); guess inside or NaN. */
static int polish_one(ww_search *c, ww_point a, ww_point b, int64_t ja, double guess,
                      ww_deflate defl, double tol, double *root) {
    const double a0 = a.x, b0 = b.x;
    double last_step = INFINITY, prev_step = INFINITY;
    ww_point p, q;
    int have_q = 0, rc;
    double x = guess;
    const int warm = isfinite(guess) && guess > a.x && guess < b.x;
    if (!warm) {
        /* Regula falsi, kept off the ends: a root just outside the bracket (a cluster) makes
         * F small there and would pull the first point onto the end. */
        double w = b.x - a.x;
        double wa = 0.0, wb = 0.0;       /* falsi on G = F / Π (ω − r_j), as the secant */
        for (int i = 0; i < defl.n; i++)
            wa -= log(fabs(a.x - defl.r[i])), wb -= log(fabs(b.x - defl.r[i]));
        x = fmin(fmax(falsi_signed(&a, &b, wa, wb, defl), a.x + 0.05 * w), b.x - 0.05 * w);
    }
    if ((rc = eval_point(c, x, &p))) return rc;
    for (int it = 0; it < POLISH_MAX; it++) {
        if (p.s == 0.0) { *root = p.x; return 0; }                 /* F exactly zero */
        take(c, &p, &a, &b, ja);
        if (b.x - a.x <= 2.0 * tol * b.x) break;
        if (!have_q && !warm && it == 0) {
            /* From a cold start the first slope is the secant to the far end of the bracket
             * (on G, nearly linear across a one-root bracket); from a warm guess, close to
             * the root already, a point 1e-7 away gives the tangent. */
            q = p.x == a.x ? b : a;
            have_q = 1;
        }
        if (!have_q) {
            double h = 1e-7 * p.x, xq = p.x + h < b.x ? p.x + h : p.x - h;
            if ((rc = eval_point(c, xq, &q))) return rc;
            take(c, &q, &a, &b, ja);
            have_q = 1;
            if (b.x - a.x <= 2.0 * tol * b.x) break;
        }
        double r = f_ratio(&p, &q, defl);                      /* G(q) / G(p) */
        double xn = p.x - (p.x - q.x) / (1.0 - r);
        double step = fabs(xn - p.x);
        /* Brent's safeguard: a step that leaves the bracket, or is not half the one before
         * last (no superlinear progress), is replaced by bisection of the bracket. */
        int ok = isfinite(xn) && xn > a.x && xn < b.x
                 && !(step > 0.5 * prev_step && prev_step < INFINITY);
        if (!ok) {
            xn = 0.5 * (a.x + b.x);
            step = INFINITY;
        } else {
            /* Secant error ≈ |F''/2F'|·e_n·e_(n-1); |F''/2F'| is at most ~1/(distance to the
             * nearest other root), and no other root lies in the bracket the count proved. */
            double room = fmin(p.x - a0, b0 - p.x);
            double est = step * (step + fabs(q.x - p.x)) / room;
            if (est <= 0.05 * tol * xn) {
                /* Close the bracket: one point at tol beyond xn if p is already within tol
                 * on the other side, else one on each side. */
                ww_point u, v;
                const double gap = 0.95 * tol;      /* inside the 2·tol the loop tests */
                if (step <= 0.5 * tol * xn) {
                    double dir = xn > p.x ? 1.0 : -1.0;
                    if ((rc = eval_point(c, xn + dir * gap * xn, &u))) return rc;
                    take(c, &u, &a, &b, ja);
                } else {
                    if ((rc = eval_point(c, xn * (1.0 - gap), &u))) return rc;
                    if ((rc = eval_point(c, xn * (1.0 + gap), &v))) return rc;
                    take(c, &u, &a, &b, ja);
                    take(c, &v, &a, &b, ja);
                }
                if (b.x - a.x <= 2.0 * tol * b.x) break;
                /* The count put the root outside the two points (the error estimate was
                 * optimistic): go on from the narrower bracket. */
                have_q = 0;
                prev_step = last_step = INFINITY;
                if ((rc = eval_point(c, 0.5 * (a.x + b.x), &p))) return rc;
                continue;
            }
        }
        prev_step = last_step;
        last_step = step;
        q = p;
        if ((rc = eval_point(c, xn, &p))) return rc;
    }
    if (b.x - a.x > 2.0 * tol * b.x) {
        /* Out of iterations (F too noisy to converge): bisect on the count alone. */
        c->fallback++;
        while (b.x - a.x > 2.0 * tol * b.x) {
            if ((rc = eval_point(c, 0.5 * (a.x + b.x), &p))) return rc;
            if (!take(c, &p, &a, &b, ja)) break;
        }
        *root = 0.5 * (a.x + b.x);
        return 0;
    }
    /* The root lies in [a, b]; the secant of G across it is the estimate. */
    double r = f_ratio(&a, &b, defl);                          /* G(b) / G(a) < 0 */
    double xs = a.x + (b.x - a.x) / (1.0 - r);
    *root = (isfinite(xs) && xs >= a.x && xs <= b.x) ? xs : 0.5 * (a.x + b.x);
    return 0;
}

typedef struct { ww_point a, b; } ww_bracket;

/* A piece of a bracket that needs no more splitting: one root to polish (fixed = 0), or a root
 * whose value is already decided (fixed = 1: a repeated root, an end where F vanishes, ω = 0). */
typedef struct { ww_bracket br; int64_t m; int fixed; double value, guess; } ww_piece;

/* The first of the ascending guesses strictly inside (a, b), or NaN. */
static double guess_inside(const double *g, int64_t n, double a, double b) {
    int64_t lo = 0, hi = n;                     /* first index with g > a */
    while (lo < hi) {
        int64_t mid = (lo + hi) / 2;
        if (g[mid] > a) hi = mid; else lo = mid + 1;
    }
    return lo < n && g[lo] < b ? g[lo] : NAN;
}

/* Every root in the brackets (ascending, disjoint), each bracket given with its ends'
 * evaluations, and the guesses (ascending; a warm start's previous roots), each piece
 * starting from the first guess inside it (a wide piece; a narrow one starts cold);
 * brackets and pieces whose J(lo) >= j_stop are skipped. First every bracket is split until
 * each piece holds one root (or a repeated one); then the pieces are polished in ascending
 * order, each with the roots found below it and the estimates above it (see "estimates"
 * below) divided out of F, up to DEFLATE_MAX on each side. Writes each distinct root,
 * its multiplicity and the top of its bracket (ω and J there); stats = evaluations, roots
 * finished by bisection alone, whether the count ever decreased, roots beyond capacity,
 * roots at ω = 0. Returns -3 after max_evals evaluations. */
int ww_roots(const ww_layout *y, int64_t nbr, const double *lo, const double *hi,
             const int64_t *jlo, const int64_t *jhi, const double *llo, const double *slo,
             const double *lhi, const double *shi, int64_t n_guess, const double *guess,
             int64_t j_stop,
             double tol, double mult_tol, int64_t max_evals, int64_t cap, double *root,
             int64_t *mult, double *top, int64_t *jtop, int64_t *n_out, int64_t *stats) {
    ww_search c;
    memset(&c, 0, sizeof c);
    c.y = y;
    int64_t n = 0, depth_cap = 256, piece_cap = 256, n_pieces = 0;
    ww_bracket *stack = malloc(sizeof(ww_bracket) * depth_cap);
    ww_piece *piece = malloc(sizeof(ww_piece) * piece_cap);
    int rc = 0;
    if (!stack || !piece) { free(stack); free(piece); return -2; }
    /* ---- isolate ---- */
    for (int64_t k = 0; k < nbr && rc == 0; k++) {
        int64_t sp = 0;
        stack[sp++] = (ww_bracket){(ww_point){lo[k], llo[k], slo[k], jlo[k]},
                                   (ww_point){hi[k], lhi[k], shi[k], jhi[k]}};
        while (sp > 0 && rc == 0) {
            ww_bracket br = stack[--sp];
            int64_t m = br.b.j - br.a.j;
            if (m <= 0 || br.a.j >= j_stop) continue;
            if (c.evals > max_evals) { rc = -3; break; }
            /* Several roots: split, unless the piece is already narrower than mult_tol (a
             * repeated root). One root: polish, unless an end is not a usable point of F
             * (ω = 0 starts the first bracket). */
            int split = m >= 2 ? br.b.x - br.a.x > mult_tol * br.b.x
                               : br.a.x <= 0.0 || !isfinite(br.a.lf) || !isfinite(br.b.lf);
            int fixed = m >= 2;
            double value = 0.5 * (br.a.x + br.b.x);
            if (m == 1 && br.a.x <= 0.0 && br.b.x <= mult_tol * hi[k]) {
                /* The count holds a root below every ω > 0: a mode with ω² ≤ 0 (a vehicle
                 * whose stiffness is singular to round-off). Reported at 0. */
                split = 0; fixed = 1; value = 0.0;
                c.zero++;
            }
            if (m == 1 && br.a.x > 0.0 && (br.a.s == 0.0 || br.b.s == 0.0)) {
                /* An end where F is exactly zero is the root when the count steps within tol
                 * of it (a pivot vanished at the root). F is zero at a vehicle's rigid-ground
                 * frequency too, where the count need not step (two identical vehicles side
                 * by side: their difference mode sits on the pole, and the bracket's own root
                 * can be far below it): then the bracket is split on the count instead. */
                int at_a = br.a.s == 0.0;
                double x = at_a ? br.a.x * (1.0 + tol) : br.b.x * (1.0 - tol);
                ww_point p;
                int here = 1;
                if (x > br.a.x && x < br.b.x) {
                    if ((rc = eval_point(&c, x, &p))) break;
                    here = at_a ? p.j > br.a.j : p.j == br.a.j;
                }
                if (here) {
                    split = 0; fixed = 1; value = at_a ? br.a.x : br.b.x;
                } else {
                    split = 1; fixed = 0;
                }
            }
            if (split && !(value > br.a.x && value < br.b.x)) {
                /* Round-off floor: no point fits between the ends any more. */
                split = 0; fixed = 1;
                c.fallback++;
            }
            if (!split) {
                if ((rc = grow((void **)&piece, &piece_cap, n_pieces + 1, sizeof(ww_piece))))
                    break;
                piece[n_pieces++] = (ww_piece){br, m, fixed, value,
                                               guess_inside(guess, n_guess, br.a.x, br.b.x)};
                continue;
            }
            /* Split into as many equal pieces as the bracket holds roots (at most
             * SPLIT_MAX; two for a one-root bracket at ω = 0): where the roots are spread
             * out, one round isolates most of them. Pieces are pushed from the top down so
             * that the lowest comes out first. */
            int parts = m >= 2 ? (int)(m < SPLIT_MAX ? m : SPLIT_MAX) : 2;
            if ((rc = grow((void **)&stack, &depth_cap, sp + parts, sizeof(ww_bracket)))) break;
            ww_point upper = br.b;
            for (int q = parts - 1; q >= 1; q--) {
                ww_point mid;
                if ((rc = eval_point(&c, br.a.x + (br.b.x - br.a.x) * q / parts, &mid))) break;
                if (mid.j < br.a.j || mid.j > upper.j) {
                    c.non_monotone = 1;
                    mid.j = mid.j < br.a.j ? br.a.j : upper.j;
                }
                stack[sp++] = (ww_bracket){mid, upper};
                upper = mid;
            }
            if (rc) break;
            stack[sp++] = (ww_bracket){br.a, upper};
        }
    }
    /* ---- estimates of every piece's root, for the deflation lists ---- *
     * A narrow piece: regula falsi on its ends with the other pieces' estimates divided out
     * (two sweeps, no evaluation). A wide one: its guess, else its midpoint. In a pile of
     * roots a midpoint is as far off as the gaps, and a warm guess often farther. */
    double *est = malloc(sizeof(double) * (n_pieces > 0 ? n_pieces : 1));
    double near[2 * DEFLATE_MAX];
    if (!est) rc = -2;
    for (int64_t k = 0; k < n_pieces && rc == 0; k++) {
        const ww_piece *pc = &piece[k];
        est[k] = pc->fixed ? pc->value : isfinite(pc->guess) ? pc->guess
                 : 0.5 * (pc->br.a.x + pc->br.b.x);
    }
    for (int sweep = 0; sweep < ESTIMATE_SWEEPS && rc == 0; sweep++)
        for (int64_t k = 0; k < n_pieces; k++) {
            const ww_piece *pc = &piece[k];
            if (pc->fixed || pc->br.b.x - pc->br.a.x > NARROW_PIECE * pc->br.b.x
                || pc->br.a.x <= 0.0 || !isfinite(pc->br.a.lf) || !isfinite(pc->br.b.lf))
                continue;
            int nd = 0;
            for (int64_t i = k < DEFLATE_MAX ? 0 : k - DEFLATE_MAX;
                 i < n_pieces && i <= k + DEFLATE_MAX; i++)
                if (i != k) near[nd++] = est[i];
            double rho = f_ratio(&pc->br.b, &pc->br.a, (ww_deflate){near, nd});  /* G(a)/G(b) */
            double x = pc->br.b.x - (pc->br.b.x - pc->br.a.x) / (1.0 - rho);
            if (isfinite(x) && x > pc->br.a.x && x < pc->br.b.x) est[k] = x;
        }
    /* ---- polish ---- */
    for (int64_t k = 0; k < n_pieces && rc == 0; k++) {
        const ww_piece *pc = &piece[k];
        double r = pc->value;
        if (!pc->fixed) {
            int nd = 0;
            for (int64_t i = n - DEFLATE_MAX < 0 ? 0 : n - DEFLATE_MAX; i < n; i++)
                near[nd++] = root[i];
            for (int64_t i = k + 1; i < n_pieces && i <= k + DEFLATE_MAX; i++)
                near[nd++] = est[i];
            /* A narrow piece starts as a cold one (see NARROW_PIECE). */
            double start = pc->br.b.x - pc->br.a.x > NARROW_PIECE * pc->br.b.x ? pc->guess : NAN;
            rc = polish_one(&c, pc->br.a, pc->br.b, pc->br.a.j, start,
                            (ww_deflate){near, nd}, tol, &r);
            if (rc) break;
        }
        if (n < cap) {
            root[n] = r; mult[n] = pc->m; top[n] = pc->br.b.x; jtop[n] = pc->br.b.j;
            n++;
        } else {
            c.failed++;
        }
    }
    free(stack);
    free(piece);
    free(est);
    work_free(&c.ws);
    *n_out = n;
    stats[0] = c.evals; stats[1] = c.fallback; stats[2] = c.non_monotone; stats[3] = c.failed;
    stats[4] = c.zero;
    return rc;
}

/* ---- Mode shapes on a sample grid (mode_shapes.exact_modes) -------------------------------- *
 *
 * Inside a section the deflection at ω is A sin βξ + B cos βξ + C e^{−βξ} + D e^{−β(L−ξ)}
 * (bounded basis); the four coefficients follow from the end values (w1, θ1, w2, θ2) by a 4×4
 * solve with partial pivoting. Where βL < 1e-3 that basis is degenerate and the section
 * practically static: the Hermite cubic of the end values is used (error O((βL)⁴)). */
static void section_shape_coefficients(double beta, double L, const double e4[4], double c[4]) {
    double lam = beta * L, ex = exp(-lam), s = sin(lam), co = cos(lam);
    double A[4][5] = {{0, 1, 1, ex, e4[0]},
                      {1, 0, -1, ex, e4[1] / beta},
                      {s, co, ex, 1, e4[2]},
                      {co, -s, -ex, 1, e4[3] / beta}};
    for (int k = 0; k < 4; k++) {
        int piv = k;
        for (int i = k + 1; i < 4; i++) if (fabs(A[i][k]) > fabs(A[piv][k])) piv = i;
        if (piv != k)
            for (int j = 0; j < 5; j++) { double t = A[k][j]; A[k][j] = A[piv][j]; A[piv][j] = t; }
        for (int i = k + 1; i < 4; i++) {
            double f = A[i][k] / A[k][k];
            for (int j = k; j < 5; j++) A[i][j] -= f * A[k][j];
        }
    }
    for (int k = 3; k >= 0; k--) {
        double v = A[k][4];
        for (int j = k + 1; j < 4; j++) v -= A[k][j] * c[j];
        c[k] = v / A[k][k];
    }
}

/* The deflection at local coordinate x (m) of a section of length l with end values e4 and,
 * where βl ≥ 1e-3, the coefficients c of section_shape_coefficients. */
static double shape_value(double b, double l, double x, const double e4[4], const double c[4]) {
    if (b * l < 1e-3) {
        double r = x / l, r2 = r * r, r3 = r2 * r;
        return e4[0] * (1 - 3 * r2 + 2 * r3) + e4[1] * l * (r - 2 * r2 + r3)
               + e4[2] * (3 * r2 - 2 * r3) + e4[3] * l * (r3 - r2);
    }
    return c[0] * sin(b * x) + c[1] * cos(b * x) + c[2] * exp(-b * x) + c[3] * exp(-b * (l - x));
}

/* out (modes × samples): the deflection of each mode at each sample, which lies at local
 * coordinate xs[j] (m) in held section at[j]; beta (modes × held), L (held), ends (modes ×
 * held × 4: w1, θ1, w2, θ2 in m and rad). */
int ww_sample_shapes(int64_t nm, int64_t nh, const double *beta, const double *L,
                     const double *ends, int64_t nx, const int64_t *at, const double *xs,
                     double *out) {
    double *coef = malloc(sizeof(double) * (nh > 0 ? nh : 1) * 4);
    if (!coef) return -2;
    for (int64_t m = 0; m < nm; m++) {
        for (int64_t h = 0; h < nh; h++) {
            double b = beta[m * nh + h];
            if (b * L[h] >= 1e-3)
                section_shape_coefficients(b, L[h], ends + (m * nh + h) * 4, coef + 4 * h);
        }
        for (int64_t j = 0; j < nx; j++) {
            int64_t h = at[j];
            out[m * nx + j] = shape_value(beta[m * nh + h], L[h], xs[j],
                                          ends + (m * nh + h) * 4, coef + 4 * h);
        }
    }
    free(coef);
    return 0;
}

/* ---- Index maps (counting.CountingSystem: the numpy builder there is the reference) ----- *
 *
 * Everything about a layout that does not depend on ω: short sections in rigid-link unknowns
 * (runs bounded to max_run, each a tree rooted at its support or leftmost node), node groups
 * (a cut wherever each vehicle's wheels stay in one group or neighbouring ones), the local
 * numbering, the slope scales, every node's w and θ as a list of terms (node, local index,
 * factor), and the entries of every section and vehicle spread over those terms, with their
 * flat indices in the numpy layout and in the kernel's. Called twice: with ib = NULL it only
 * writes the sizes (sz), then it fills buffers sized from them (see counting.py). */
typedef struct { int64_t node, loc; double fac; } ww_term;

typedef struct {
    int64_t nn, ns, M, ng, s;
    int64_t *kind, *group, *wl, *tl, *fill, *lenW, *lenT;
    double *inv_ell;               /* 1 / slope scale of each node */
    ww_term *W, *T;                /* nn × M */
} ww_maps;

static void maps_free(ww_maps *m) {
    free(m->kind); free(m->group); free(m->wl); free(m->tl); free(m->fill); free(m->lenW);
    free(m->lenT); free(m->inv_ell); free(m->W); free(m->T);
}

static int maps_build(ww_maps *m, int64_t nn, const double *x, const int64_t *support,
                      const double *L, const double *span, int64_t nv, const int64_t *wn,
                      double short_frac, int64_t max_run) {
    int64_t ns = nn - 1;
    memset(m, 0, sizeof *m);
    m->nn = nn; m->ns = ns;
    char *shrt = calloc(ns > 0 ? ns : 1, 1), *merge = calloc(nn, 1);
    int64_t *parent = malloc(sizeof(int64_t) * nn), *reach = malloc(sizeof(int64_t) * (nn + 1));
    double *ell = malloc(sizeof(double) * nn);
    m->inv_ell = malloc(sizeof(double) * nn);
    m->kind = calloc(ns > 0 ? ns : 1, sizeof(int64_t));
    m->group = malloc(sizeof(int64_t) * nn);
    m->wl = malloc(sizeof(int64_t) * nn); m->tl = malloc(sizeof(int64_t) * nn);
    m->fill = calloc(nn, sizeof(int64_t));
    m->lenW = malloc(sizeof(int64_t) * nn); m->lenT = malloc(sizeof(int64_t) * nn);
    int rc = 0;
    if (!shrt || !merge || !parent || !reach || !ell || !m->inv_ell || !m->kind || !m->group
        || !m->wl
        || !m->tl || !m->fill || !m->lenW || !m->lenT) { rc = -2; goto out; }
    /* Short sections, runs bounded to max_run (split at the longest of the next max_run). */
    for (int64_t i = 0; i < ns; i++) shrt[i] = L[i] < short_frac * span[i];
    for (int64_t i = 0; i < ns;) {
        if (!shrt[i]) { i++; continue; }
        int64_t j = i;
        while (j + 1 < ns && shrt[j + 1]) j++;
        int64_t a = i;
        while (j - a + 1 > max_run) {
            int64_t k = a + 1;
            for (int64_t q = a + 1; q <= a + max_run; q++) if (L[q] > L[k]) k = q;
            shrt[k] = 0;
            a = k + 1;
        }
        i = j + 1;
    }
    for (int64_t k = 0; k < nn; k++) parent[k] = -1;
    for (int64_t i = 0; i < ns;) {
        if (!shrt[i]) { i++; continue; }
        int64_t j = i;
        while (j + 1 < ns && shrt[j + 1]) j++;
        int64_t lo = i, hi = j + 1, s0 = -1, s1 = -1;
        for (int64_t k = lo; k <= hi; k++)
            if (support[k]) { if (s0 < 0) s0 = k; else if (s1 < 0) s1 = k; }
        int64_t root = s0 >= 0 ? s0 : lo, stop = s1 >= 0 ? s1 : hi + 1;
        for (int64_t k = root + 1; k < stop; k++) { parent[k] = k - 1; m->kind[k - 1] = 1; }
        for (int64_t k = lo; k < root; k++) { parent[k] = k + 1; m->kind[k] = 2; }
        for (int64_t k = lo + 1; k <= hi; k++) merge[k] = 1;
        i = j + 1;
    }
    /* Groups: after a cut at p the next may come at k only beyond every wheel b of a vehicle
     * with its other wheel a < p (counting._node_groups). */
    for (int64_t k = 0; k <= nn; k++) reach[k] = -1;
    for (int64_t v = 0; v < nv; v++) {
        int64_t a = wn[2 * v] < wn[2 * v + 1] ? wn[2 * v] : wn[2 * v + 1];
        int64_t b = wn[2 * v] < wn[2 * v + 1] ? wn[2 * v + 1] : wn[2 * v];
        if (a >= 0 && a != b && b > reach[a + 1]) reach[a + 1] = b;
    }
    for (int64_t k = 1; k <= nn; k++) if (reach[k - 1] > reach[k]) reach[k] = reach[k - 1];
    int64_t last = 0, g = 0;
    m->group[0] = 0;
    for (int64_t k = 1; k < nn; k++) {
        if (!merge[k] && k > reach[last]) { g++; last = k; }
        m->group[k] = g;
    }
    m->ng = g + 1;
    /* Local numbering: w (if free), then θ, node by node within each group. */
    int64_t local = 0;
    for (int64_t k = 0; k < nn; k++) {
        if (k > 0 && m->group[k] != m->group[k - 1]) local = 0;
        int64_t free_w = !support[k];
        m->wl[k] = free_w ? local : -1;
        m->tl[k] = local + free_w;
        local += 1 + free_w;
        m->fill[m->group[k]] += 1 + free_w;
    }
    m->s = 0;
    for (int64_t q = 0; q < m->ng; q++) if (m->fill[q] > m->s) m->s = m->fill[q];
    /* Slope scales: the shorter neighbouring section, as a power of two. */
    ell[0] = L[0]; ell[nn - 1] = L[ns - 1];
    for (int64_t k = 1; k + 1 < nn; k++) ell[k] = L[k - 1] < L[k] ? L[k - 1] : L[k];
    for (int64_t k = 0; k < nn; k++) {
        ell[k] = exp2(nearbyint(log2(ell[k])));      /* round half to even, as numpy */
        m->inv_ell[k] = 1.0 / ell[k];
    }
    /* Term-list lengths: a child carries its parent's w and θ plus its own; parents of the
     * right-hand children lie to their left and of the left-hand ones to their right. */
    for (int64_t k = 0; k < nn; k++) { m->lenW[k] = m->wl[k] >= 0; m->lenT[k] = 1; }
    for (int64_t k = 0; k < nn; k++)
        if (parent[k] == k - 1 && k > 0) {
            m->lenW[k] = m->lenW[k - 1] + m->lenT[k - 1] + (m->wl[k] >= 0);
            m->lenT[k] = m->lenT[k - 1] + 1;
        }
    for (int64_t k = nn - 1; k >= 0; k--)
        if (parent[k] == k + 1) {
            m->lenW[k] = m->lenW[k + 1] + m->lenT[k + 1] + (m->wl[k] >= 0);
            m->lenT[k] = m->lenT[k + 1] + 1;
        }
    m->M = 1;
    for (int64_t k = 0; k < nn; k++)
        if (parent[k] >= 0) {
            if (m->lenW[k] > m->M) m->M = m->lenW[k];
            if (m->lenT[k] > m->M) m->M = m->lenT[k];
        }
    int64_t M = m->M;
    m->W = malloc(sizeof(ww_term) * nn * M);
    m->T = malloc(sizeof(ww_term) * nn * M);
    if (!m->W || !m->T) { rc = -2; goto out; }
    for (int64_t k = 0; k < nn; k++) {
        for (int64_t q = 0; q < M; q++) {
            m->W[k * M + q] = (ww_term){0, -1, 0.0};
            m->T[k * M + q] = (ww_term){0, -1, 0.0};
        }
        m->W[k * M] = (ww_term){k, m->wl[k], m->wl[k] >= 0 ? 1.0 : 0.0};
        m->T[k * M] = (ww_term){k, m->tl[k], m->inv_ell[k]};
    }
    for (int pass = 0; pass < 2; pass++)
        for (int64_t i = 0; i < nn; i++) {
            int64_t k = pass == 0 ? i : nn - 1 - i, p = parent[k];
            if (p < 0 || (pass == 0 ? p != k - 1 : p != k + 1)) continue;
            double e = x[k] - x[p];
            ww_term *w = m->W + k * M, *t = m->T + k * M;
            const ww_term *pw = m->W + p * M, *pt = m->T + p * M;
            int64_t n = 0;
            for (int64_t q = 0; q < m->lenW[p]; q++) w[n++] = pw[q];
            for (int64_t q = 0; q < m->lenT[p]; q++)
                w[n++] = (ww_term){pt[q].node, pt[q].loc, pt[q].fac * e};
            if (m->wl[k] >= 0) w[n++] = (ww_term){k, m->wl[k], 1.0};
            for (int64_t q = n; q < M; q++) w[q] = (ww_term){0, -1, 0.0};
            n = 0;
            for (int64_t q = 0; q < m->lenT[p]; q++) t[n++] = pt[q];
            t[n++] = (ww_term){k, m->tl[k], m->inv_ell[k]};
            for (int64_t q = n; q < M; q++) t[q] = (ww_term){0, -1, 0.0};
        }
out:
    free(shrt); free(merge); free(parent); free(reach); free(ell);
    return rc;
}

/* The valid terms of dof d of section i (w1, θ1, w2, θ2): a child end enters by its own
 * deformation unknowns only. */
static int section_dof_terms(const ww_maps *m, int64_t i, int d, ww_term *out) {
    int64_t node = d < 2 ? i : i + 1, M = m->M;
    int own = (m->kind[i] == 1 && d >= 2) || (m->kind[i] == 2 && d < 2);
    const ww_term *row = (d % 2 == 0 ? m->W : m->T) + node * M;
    int n = 0;
    if (own) {
        if (d % 2 == 0) {
            if (m->wl[node] >= 0) out[n++] = (ww_term){node, m->wl[node], 1.0};
        } else {
            out[n++] = (ww_term){node, m->tl[node], m->inv_ell[node]};
        }
        return n;
    }
    for (int64_t q = 0; q < M; q++) if (row[q].loc >= 0) out[n++] = row[q];
    return n;
}

/* The valid terms of wheel w of vehicle v: w of its node, and e·θ if the wheel is off it. */
static int wheel_terms(const ww_maps *m, int64_t node, double e, ww_term *out) {
    int n = 0;
    if (node < 0) return 0;
    for (int64_t q = 0; q < m->M; q++)
        if (m->W[node * m->M + q].loc >= 0) out[n++] = m->W[node * m->M + q];
    if (e != 0.0)
        for (int64_t q = 0; q < m->M; q++)
            if (m->T[node * m->M + q].loc >= 0) {
                ww_term t = m->T[node * m->M + q];
                t.fac *= e;
                out[n++] = t;
            }
    return n;
}

/* Entries of one (element, component): every kept pair of terms, written if e_* are given. */
typedef struct {
    int64_t *id, *comp, *g, *a, *b, *same, *flat, *flat0;
    double *scale;
} ww_entries;

static int64_t pair_terms(const ww_maps *m, const int64_t *doff, const int64_t *eoff,
                          int64_t dsize0, const ww_term *ra, int na, const ww_term *rb, int nb,
                          int64_t el, int64_t comp, ww_entries *out, int64_t n) {
    const int64_t s = m->s, d_size = m->ng * s * s;
    for (int i = 0; i < na; i++)
        for (int j = 0; j < nb; j++) {
            int64_t ga = m->group[ra[i].node], gb = m->group[rb[j].node];
            if (gb < ga) continue;
            if (out) {
                int64_t la = ra[i].loc, lb = rb[j].loc, same = ga == gb;
                out->id[n] = el; out->comp[n] = comp; out->g[n] = ga; out->a[n] = la;
                out->b[n] = lb; out->same[n] = same;
                out->flat[n] = (same ? 0 : d_size) + (ga * s + la) * s + lb;
                out->flat0[n] = same ? doff[ga] + la * m->fill[ga] + lb
                                     : dsize0 + eoff[ga] + la * m->fill[ga + 1] + lb;
                out->scale[n] = ra[i].fac * rb[j].fac;
            }
            n++;
        }
    return n;
}

/* sz: n_groups, M, block size, section entries, vehicle entries, padding, unknowns, short
 * sections. ib / fb: the integer and float outputs, laid out as counting._index_compiled
 * reads them (NULL: sizes only). */
int ww_index_maps(int64_t nn, const double *x, const int64_t *support, const double *L,
                  const double *span, int64_t nv, const int64_t *wn, const double *woff,
                  double short_frac, int64_t max_run, int64_t *sz, int64_t *ib, double *fb) {
    if (nn < 2) return -1;
    ww_maps m;
    int rc = maps_build(&m, nn, x, support, L, span, nv, wn, short_frac, max_run);
    if (rc) { maps_free(&m); return rc; }
    const int64_t ns = nn - 1, M = m.M, ng = m.ng, s = m.s;
    int64_t *doff = malloc(sizeof(int64_t) * (ng + 1)), *eoff = malloc(sizeof(int64_t) * (ng + 1));
    ww_term *ta = malloc(sizeof(ww_term) * 2 * M), *tb = malloc(sizeof(ww_term) * 2 * M);
    if (!doff || !eoff || !ta || !tb) { rc = -2; goto out; }
    int64_t dsize0 = 0, esz = 0;
    for (int64_t g = 0; g < ng; g++) { doff[g] = dsize0; dsize0 += m.fill[g] * m.fill[g]; }
    for (int64_t g = 0; g + 1 < ng; g++) { eoff[g] = esz; esz += m.fill[g] * m.fill[g + 1]; }
    int64_t n_pad = 0, n_unk = 0, n_short = 0;
    for (int64_t g = 0; g < ng; g++) { n_pad += s - m.fill[g]; n_unk += m.fill[g]; }
    for (int64_t i = 0; i < ns; i++) n_short += m.kind[i] != 0;
    /* Count, or write, the section and vehicle entries. */
    ww_entries se, ve, *pse = NULL, *pve = NULL;
    int64_t n_se = sz ? sz[3] : 0, n_ve = sz ? sz[4] : 0;
    if (ib) {
        int64_t *p = ib;
        #define TAKE(arr, n) do { (arr) = p; p += (n); } while (0)
        int64_t *kind_o, *group_o, *wl_o, *tl_o, *fill_o, *Wn, *Wl, *Tn, *Tl, *wtg, *wtl, *host,
                *pad;
        TAKE(kind_o, ns); TAKE(group_o, nn); TAKE(wl_o, nn); TAKE(tl_o, nn); TAKE(fill_o, ng);
        TAKE(Wn, nn * M); TAKE(Wl, nn * M); TAKE(Tn, nn * M); TAKE(Tl, nn * M);
        TAKE(se.id, n_se); TAKE(se.comp, n_se); TAKE(se.g, n_se); TAKE(se.a, n_se);
        TAKE(se.b, n_se); TAKE(se.same, n_se); TAKE(se.flat, n_se); TAKE(se.flat0, n_se);
        TAKE(ve.id, n_ve); TAKE(ve.comp, n_ve); TAKE(ve.g, n_ve); TAKE(ve.a, n_ve);
        TAKE(ve.b, n_ve); TAKE(ve.same, n_ve); TAKE(ve.flat, n_ve); TAKE(ve.flat0, n_ve);
        TAKE(wtg, nv * 2 * 2 * M); TAKE(wtl, nv * 2 * 2 * M); TAKE(host, nv); TAKE(pad, n_pad);
        #undef TAKE
        double *f = fb, *Wf, *Tf, *wtf;
        Wf = f; f += nn * M; Tf = f; f += nn * M;
        se.scale = f; f += n_se; ve.scale = f; f += n_ve; wtf = f;
        memcpy(kind_o, m.kind, sizeof(int64_t) * ns);
        memcpy(group_o, m.group, sizeof(int64_t) * nn);
        memcpy(wl_o, m.wl, sizeof(int64_t) * nn); memcpy(tl_o, m.tl, sizeof(int64_t) * nn);
        memcpy(fill_o, m.fill, sizeof(int64_t) * ng);
        for (int64_t q = 0; q < nn * M; q++) {
            Wn[q] = m.W[q].node; Wl[q] = m.W[q].loc; Wf[q] = m.W[q].fac;
            Tn[q] = m.T[q].node; Tl[q] = m.T[q].loc; Tf[q] = m.T[q].fac;
        }
        for (int64_t v = 0; v < nv; v++) {
            host[v] = -1;
            for (int w = 0; w < 2; w++) {
                int64_t node = wn[2 * v + w], nd = node < 0 ? 0 : node;
                double e = woff[2 * v + w];
                for (int64_t q = 0; q < 2 * M; q++) {
                    const ww_term *t = q < M ? &m.W[nd * M + q] : &m.T[nd * M + q - M];
                    int valid = node >= 0 && t->loc >= 0 && (q < M || e != 0.0);
                    int64_t at = (v * 2 + w) * 2 * M + q;
                    wtg[at] = valid ? m.group[t->node] : -1;
                    wtl[at] = valid ? t->loc : 0;
                    wtf[at] = valid ? (q < M ? t->fac : e * t->fac) : 0.0;
                    if (wtg[at] > host[v]) host[v] = wtg[at];
                }
            }
        }
        int64_t n = 0;
        for (int64_t g = 0; g < ng; g++)
            for (int64_t q = m.fill[g]; q < s; q++) pad[n++] = (g * s + q) * s + q;
        pse = &se; pve = &ve;
    }
    int64_t k_se = 0, k_ve = 0;
    for (int64_t i = 0; i < ns; i++)
        for (int c = 0; c < 16; c++) {
            int na = section_dof_terms(&m, i, c / 4, ta), nb = section_dof_terms(&m, i, c % 4, tb);
            k_se = pair_terms(&m, doff, eoff, dsize0, ta, na, tb, nb, i, c, pse, k_se);
        }
    for (int64_t v = 0; v < nv; v++)
        for (int c = 0; c < 4; c++) {
            int na = wheel_terms(&m, wn[2 * v + c / 2], woff[2 * v + c / 2], ta);
            int nb = wheel_terms(&m, wn[2 * v + c % 2], woff[2 * v + c % 2], tb);
            k_ve = pair_terms(&m, doff, eoff, dsize0, ta, na, tb, nb, v, c, pve, k_ve);
        }
    if (ib && (k_se != n_se || k_ve != n_ve)) { rc = -4; goto out; }
    sz[0] = ng; sz[1] = M; sz[2] = s; sz[3] = k_se; sz[4] = k_ve; sz[5] = n_pad; sz[6] = n_unk;
    sz[7] = n_short;
out:
    free(doff); free(eoff); free(ta); free(tb);
    maps_free(&m);
    return rc;
}

/* ---- Mode vectors at simple roots (mode_shapes.condensed_null_vectors, its common case) ---- *
 *
 * What a layout's modes need besides ww_layout, in one struct (counting.py, class _Shapes: the
 * same fields in the same order, each 8 bytes): every node's w and θ as term lists (nn × M:
 * node, local index, factor), the group of each node and each group's offset in the compact
 * unknowns, the wheels' nodes and offsets, each vehicle's rigid-ground ω² (nv × 4), shapes
 * (nv × 4 × 4) and tyre stiffnesses (nv × 2), which vehicles are decoupled (on supports only),
 * the node positions (m), the sections' masses per length (kg/m) and each vehicle's masses
 * (nv × 4: wheel 1, wheel 2, body in kg, pitch inertia in kg m²). */
typedef struct {
    int64_t nn, M; const int64_t *Wn, *Wl; const double *Wf;
    const int64_t *Tn, *Tl; const double *Tf; const int64_t *group, *goff;
    int64_t nv; const int64_t *wn; const double *woff, *lam2, *phi, *ka;
    const int64_t *decoupled; const double *node_x, *mpl, *vmass;
} ww_shapes;

/* One inverse-iteration solve per root (rhs: one random vector each), the node deflections and
 * slopes from the term lists, each vehicle's DOFs from its own equations (Y = Φ (Ω² − ω²)⁻¹
 * Φᵀ diag(k_a) w_contact; 0 for a vehicle on supports only), the whole vector normalised.
 * special[r] = 1 where the general path is needed instead: a decoupled vehicle at its own
 * frequency, or a value that is not finite; -1 or -2 where the root was an exactly singular
 * point and the solve was made at ω·(1 + 1e-13) or ω·(1 + 1e-11) (counting.SINGULAR_NUDGES,
 * in that order). out is (roots × (2 nodes +
 * 4 vehicles)). */
int ww_mode_vectors(const ww_layout *y, const ww_shapes *t, int64_t nr, const double *omegas,
                    const double *rhs, double *out, int64_t *special) {
    const int64_t nn = t->nn, M = t->M, nv = t->nv;
    int64_t n_cond = 0;
    for (int64_t g = 0; g < y->ng; g++) n_cond += y->gsize[g];
    const int64_t width = 2 * nn + 4 * nv;
    double *x = malloc(sizeof(double) * (nr * n_cond > 0 ? nr * n_cond : 1));
    int64_t *cnt = malloc(sizeof(int64_t) * (nr > 0 ? nr : 1));
    double *lf = malloc(sizeof(double) * (nr > 0 ? nr : 1));
    double *sg = malloc(sizeof(double) * (nr > 0 ? nr : 1));
    int rc = 0;
    if (!x || !cnt || !lf || !sg) { rc = -2; goto out; }
    if ((rc = ww_evaluate_layout(y, nr, omegas, cnt, lf, sg, 1, rhs, x))) goto out;
    for (int64_t r = 0; r < nr; r++) {
        double *xr = x + r * n_cond, *v = out + r * width, big, w2 = omegas[r] * omegas[r];
        special[r] = 0;
        /* A root polished onto an exactly zero pivot (F = 0 there) has no solve: solve just
         * beside it, as mode_shapes.null_vectors does (the shape moves by ~ the nudge). */
        for (int level = 0;; level++) {
            big = 0.0;
            for (int64_t i = 0; i < n_cond; i++)
                big = fabs(xr[i]) > big || isnan(xr[i]) ? fabs(xr[i]) : big;
            if (isfinite(big) && big > 0.0) { special[r] = -level; break; }
            if (level == 2) { special[r] = 1; break; }
            double wn = omegas[r] * (1.0 + (level == 0 ? 1e-13 : 1e-11));
            if ((rc = ww_evaluate_layout(y, 1, &wn, cnt, lf, sg, 1, rhs + r * n_cond, xr)))
                goto out;
        }
        if (special[r] > 0) {
            for (int64_t i = 0; i < width; i++) v[i] = NAN;
            continue;
        }
        for (int64_t i = 0; i < n_cond; i++) xr[i] /= big;   /* inverse iteration: huge */
        for (int64_t k = 0; k < nn; k++) {
            double a = 0.0, b = 0.0;
            for (int64_t q = 0; q < M; q++) {
                int64_t i = k * M + q;
                if (t->Wl[i] >= 0) a += xr[t->goff[t->group[t->Wn[i]]] + t->Wl[i]] * t->Wf[i];
                if (t->Tl[i] >= 0) b += xr[t->goff[t->group[t->Tn[i]]] + t->Tl[i]] * t->Tf[i];
            }
            v[k] = a;
            v[nn + k] = b;
        }
        for (int64_t u = 0; u < nv; u++) {
            const double *phi = t->phi + 16 * u;
            double qk[4] = {0, 0, 0, 0};
            for (int k = 0; k < 4; k++) {
                double gap = t->lam2[4 * u + k] - w2;
                if (t->decoupled[u]) {
                    if (fabs(gap) <= 1e-8 * w2) special[r] = 1;
                    continue;
                }
                for (int a = 0; a < 2; a++) {
                    int64_t n = t->wn[2 * u + a];
                    double wc = n >= 0 ? v[n] + t->woff[2 * u + a] * v[nn + n] : 0.0;
                    qk[k] += phi[4 * a + k] * t->ka[2 * u + a] * wc;
                }
                qk[k] /= gap;
            }
            for (int i = 0; i < 4; i++) {
                double yi = 0.0;
                for (int k = 0; k < 4; k++) yi += phi[4 * i + k] * qk[k];
                v[2 * nn + 4 * u + i] = yi;
            }
        }
        double norm = 0.0;
        for (int64_t i = 0; i < width; i++) norm += v[i] * v[i];
        norm = sqrt(norm);
        if (!isfinite(norm) || norm == 0.0) special[r] = 1;
        else for (int64_t i = 0; i < width; i++) v[i] /= norm;
    }
out:
    free(x); free(cnt); free(lf); free(sg);
    return rc;
}

/* ---- Modes as the solver reports them (mode_shapes.exact_modes, simple roots) ------------ *
 *
 * On top of ww_mode_vectors: each mode's deck kinetic energy ∫ m φ² dx = −Σ m L d̃ᵀ(dKn/dz)d̃
 * from its node values (mode_shapes.deck_kinetic_energy), the vehicles' Σ m Y², the deflection
 * at the deck points xs (m, ascending: each in the section that holds it, the last section for
 * the far end), and the scale that makes the largest translation (deck sample, else vehicle
 * Y_t1, Y_t2, Y_b, first of equals) +1. Out: defl (roots × nx), vdofs (roots × nv × 4, same
 * scale), fraction (roots: deck share of the kinetic energy), special as in ww_mode_vectors
 * (those roots' outputs are not written). Returns -3 if xs is not ascending. */
int ww_mode_set(const ww_layout *y, const ww_shapes *t, int64_t nr, const double *omegas,
                const double *rhs, int64_t nx, const double *xs, double *defl, double *vdofs,
                double *fraction, int64_t *special) {
    const int64_t nn = t->nn, nv = t->nv, ns = y->ns, width = 2 * nn + 4 * nv;
    for (int64_t j = 1; j < nx; j++) if (!(xs[j] >= xs[j - 1])) return -3;
    double *vec = malloc(sizeof(double) * (nr * width > 0 ? nr * width : 1));
    if (!vec) return -2;
    int rc = ww_mode_vectors(y, t, nr, omegas, rhs, vec, special);
    for (int64_t r = 0; r < nr && rc == 0; r++) {
        if (special[r] > 0) continue;
        const double *w = vec + r * width, *th = w + nn, *Y = w + 2 * nn;
        double sq = sqrt(fabs(omegas[r])), tb = 0.0, tv = 0.0, dF[6];
        for (int64_t i = 0; i < ns; i++) {
            double L = y->L[i], w1 = w[i], w2 = w[i + 1], u1 = th[i] * L, u2 = th[i + 1] * L;
            section_derivatives(L * sq * y->mu4[i], y->series, dF);
            double q = dF[0] * (w1 * w1 + w2 * w2) + dF[2] * (u1 * u1 + u2 * u2)
                       + 2.0 * (dF[1] * (w1 * u1 - w2 * u2) - dF[3] * w1 * w2
                                + dF[4] * (w1 * u2 - u1 * w2) + dF[5] * u1 * u2);
            tb -= q * t->mpl[i] * L;
        }
        for (int64_t i = 0; i < 4 * nv; i++) tv += t->vmass[i] * Y[i] * Y[i];
        fraction[r] = tb / (tb + tv);
        double *d = defl + r * nx, coef[4], e4[4];
        int64_t sec = 0, have = -1;
        for (int64_t j = 0; j < nx; j++) {
            while (sec + 1 < ns && t->node_x[sec + 1] <= xs[j]) sec++;
            double l = y->L[sec], b = fmax(sq * y->mu4[sec], 1e-300);
            if (have != sec) {
                e4[0] = w[sec]; e4[1] = th[sec]; e4[2] = w[sec + 1]; e4[3] = th[sec + 1];
                if (b * l >= 1e-3) section_shape_coefficients(b, l, e4, coef);
                have = sec;
            }
            d[j] = shape_value(b, l, xs[j] - t->node_x[sec], e4, coef);
        }
        double peak = 0.0, big = -1.0;
        for (int64_t j = 0; j < nx; j++) if (fabs(d[j]) > big) { big = fabs(d[j]); peak = d[j]; }
        for (int64_t u = 0; u < nv; u++)
            for (int k = 0; k < 3; k++)
                if (fabs(Y[4 * u + k]) > big) { big = fabs(Y[4 * u + k]); peak = Y[4 * u + k]; }
        if (peak == 0.0) peak = 1.0;
        for (int64_t j = 0; j < nx; j++) d[j] /= peak;
        for (int64_t i = 0; i < 4 * nv; i++) vdofs[r * 4 * nv + i] = Y[i] / peak;
    }
    free(vec);
    return rc;
}
