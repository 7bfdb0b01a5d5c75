/* The twin's Newmark step loop, compiled: the same arithmetic as vbi.py's steps_numpy.
 *
 * A step: activate vehicles entering the road (static on the ground), assemble the deck's
 * Nb x Nb effective matrix (modal diagonal + damage + each vehicle's 2x2 Schur complement
 * spread through the Hermite shapes at its wheels), Cholesky-solve for q, recover every
 * vehicle from its own 4x4, update velocities and accelerations, write the sensor outputs and
 * the energy. No allocation: `work` is sized by the caller (vbi.py, CompiledSteps).
 * Plain C99, no Python headers; loaded with ctypes. Returns 0, or k > 0 when the Cholesky
 * factorisation failed at pivot k (a stiffness went negative).
 */
#include <math.h>
#include <stdint.h>
#include <string.h>

#define VBI_ABI 1
/* Woodbury is used while the wheels on the deck are few: 2 x vehicles <= WOODBURY_MAX. */
#define WOODBURY_MAX 32
#define WOODBURY_WORK (WOODBURY_MAX * WOODBURY_MAX + 2 * WOODBURY_MAX)

typedef struct {
    int64_t abi, nb, nv, nz, nk, nn, nr, n;
    double dt, road_x0, road_dx;
    const double *lam, *cq, *G, *node_x, *phw, *pht, *Ps;
    const double *x0, *v, *wb;
    const int64_t *lane, *n_on, *n_off;
    const double *kt, *Kv, *My, *Cy, *Fg, *Ainv, *S, *BA, *B, *Ksinv, *road;
    double *q, *qd, *qdd, *y, *yd, *ydd, *work;
} vbi_system;

int64_t vbi_abi_version(void) { return VBI_ABI; }

/* phi_k(x) of every mode; zero off the deck (rigid ground). */
static void shape(const vbi_system *s, double x, double *out) {
    const int64_t nb = s->nb, nn = s->nn;
    const double *nx = s->node_x;
    if (x < 0.0 || x > nx[nn - 1]) { memset(out, 0, sizeof(double) * nb); return; }
    int64_t lo = 0, hi = nn - 1;           /* last node with nx <= x, clipped to nn-2 */
    while (hi - lo > 1) { int64_t mid = (lo + hi) / 2; if (nx[mid] <= x) lo = mid; else hi = mid; }
    int64_t e = lo > nn - 2 ? nn - 2 : lo;
    double L = nx[e + 1] - nx[e], r = (x - nx[e]) / L, r2 = r * r, r3 = r2 * r;
    double n1 = 1 - 3 * r2 + 2 * r3, n2 = L * (r - 2 * r2 + r3), n3 = 3 * r2 - 2 * r3,
           n4 = L * (r3 - r2);
    const double *w0 = s->phw + e * nb, *t0 = s->pht + e * nb, *w1 = w0 + nb, *t1 = t0 + nb;
    for (int64_t k = 0; k < nb; k++) out[k] = n1 * w0[k] + n2 * t0[k] + n3 * w1[k] + n4 * t1[k];
}

static double rough(const vbi_system *s, int64_t lane, double x) {
    double u = (x - s->road_x0) / s->road_dx;
    if (!(u >= 0.0) || u > (double)(s->nr - 1)) return 0.0;
    int64_t i = (int64_t)floor(u);
    if (i > s->nr - 2) i = s->nr - 2;
    double f = u - (double)i;
    const double *p = s->road + lane * s->nr;
    return p[i] * (1 - f) + p[i + 1] * f;
}

static void wheels(const vbi_system *s, int64_t v, double t, double *phi1, double *phi2,
                   double *r) {
    double x1 = s->x0[v] + s->v[v] * t, x2 = x1 + s->wb[v];
    shape(s, x1, phi1);
    shape(s, x2, phi2);
    r[0] = rough(s, s->lane[v], x1);
    r[1] = rough(s, s->lane[v], x2);
}

static double dot(const double *a, const double *b, int64_t n) {
    double acc = 0.0;
    for (int64_t i = 0; i < n; i++) acc += a[i] * b[i];
    return acc;
}

/* Solve A x = b in place (b <- x) for a small dense A (row-major n x n), partial pivoting. */
static int lu_solve(double *A, double *b, int64_t n) {
    for (int64_t j = 0; j < n; j++) {
        int64_t p = j;
        for (int64_t i = j + 1; i < n; i++) if (fabs(A[i * n + j]) > fabs(A[p * n + j])) p = i;
        if (A[p * n + j] == 0.0) return -1;
        if (p != j) {
            for (int64_t k = 0; k < n; k++) {
                double t = A[j * n + k]; A[j * n + k] = A[p * n + k]; A[p * n + k] = t;
            }
            double t = b[j]; b[j] = b[p]; b[p] = t;
        }
        for (int64_t i = j + 1; i < n; i++) {
            const double f = A[i * n + j] / A[j * n + j];
            if (f == 0.0) continue;
            for (int64_t k = j; k < n; k++) A[i * n + k] -= f * A[j * n + k];
            b[i] -= f * b[j];
        }
    }
    for (int64_t j = n - 1; j >= 0; j--) {
        double acc = b[j];
        for (int64_t k = j + 1; k < n; k++) acc -= A[j * n + k] * b[k];
        b[j] = acc / A[j * n + j];
    }
    return 0;
}

int vbi_steps(vbi_system *s, int64_t m, const double *Q, const double *scale, const double *dmg,
              double *acc, double *defl, double *energy) {
    const int64_t nb = s->nb, nv = s->nv, nz = s->nz, nk = s->nk;
    const double dt = s->dt, a0 = 4.0 / (dt * dt), a1 = 2.0 / dt, a4 = 4.0 / dt;
    const int64_t nv1 = nv > 0 ? nv : 1;
    double *D = s->work, *rhs = D + (nb * nb > WOODBURY_WORK ? nb * nb : WOODBURY_WORK),
           *q1 = rhs + nb, *kq = q1 + nb, *phis = kq + nb, *rvs = phis + 2 * nb * nv1,
           *rr = rvs + 4 * nv1;
    int64_t *act = (int64_t *)(rr + 2 * nv1);
    for (int64_t i = 0; i < m; i++) {
        const int64_t n = s->n;
        const double t1 = (double)(n + 1) * dt;
        if (n > 0) {
            for (int64_t v = 0; v < nv; v++) {
                if (s->n_on[v] != n) continue;
                double r[2], rv[4];
                wheels(s, v, (double)n * dt, phis, phis + nb, r);
                const double *B = s->B + 8 * v, *Ks = s->Ksinv + 16 * v;
                for (int a = 0; a < 4; a++)
                    rv[a] = s->Fg[4 * v + a] - (B[a] * r[0] + B[4 + a] * r[1]);
                for (int a = 0; a < 4; a++) {
                    s->y[4 * v + a] = dot(Ks + 4 * a, rv, 4);
                    s->yd[4 * v + a] = 0.0;
                    s->ydd[4 * v + a] = 0.0;
                }
            }
        }
        /* Deck stiffness s(t)(Omega^2 - sum d G): diagonal unless a damage stretch is active. */
        const double sc = scale[i];
        int damaged = 0;
        for (int64_t z = 0; z < nz; z++) damaged |= dmg[i * nz + z] != 0.0;
        for (int64_t k = 0; k < nb; k++)
            rhs[k] = Q[i * nb + k] + a0 * s->q[k] + a4 * s->qd[k] + s->qdd[k]
                     + s->cq[k] * (a1 * s->q[k] + s->qd[k]);
        int64_t na = 0;
        for (int64_t v = 0; v < nv; v++) {
            if (!(s->n_on[v] <= n && n + 1 < s->n_off[v])) continue;
            double *p1 = phis + 2 * nb * na, *p2 = p1 + nb, *rv = rvs + 4 * na, *r = rr + 2 * na;
            wheels(s, v, t1, p1, p2, r);
            const double *y = s->y + 4 * v, *yd = s->yd + 4 * v, *ydd = s->ydd + 4 * v;
            const double *C = s->Cy + 16 * v, *B = s->B + 8 * v, *My = s->My + 4 * v;
            double cv[4];
            for (int a = 0; a < 4; a++) cv[a] = a1 * y[a] + yd[a];
            for (int a = 0; a < 4; a++)
                rv[a] = s->Fg[4 * v + a] + My[a] * (a0 * y[a] + a4 * yd[a] + ydd[a])
                        + dot(C + 4 * a, cv, 4) - (B[a] * r[0] + B[4 + a] * r[1]);
            const double *BA = s->BA + 8 * v, *kt = s->kt + 2 * v;
            const double f1 = kt[0] * r[0] + dot(BA, rv, 4), f2 = kt[1] * r[1] + dot(BA + 4, rv, 4);
            for (int64_t k = 0; k < nb; k++) rhs[k] -= p1[k] * f1 + p2[k] * f2;
            act[na] = v;
            na++;
        }
        const int64_t mw = 2 * na;
        if (!damaged && mw <= WOODBURY_MAX && 2 * mw <= nb) {
            /* D = Delta + U S U^T with Delta diagonal and U = [phi(x_wheel)]: Woodbury.
             * u = U^T q solves (I + W S) u = U^T Delta^-1 rhs, W = U^T Delta^-1 U;
             * then q = Delta^-1 (rhs - U S u). */
            double *dinv = kq, *W = D, *g = D + WOODBURY_MAX * WOODBURY_MAX,
                   *Su = g + WOODBURY_MAX;
            for (int64_t k = 0; k < nb; k++) {
                dinv[k] = 1.0 / (sc * s->lam[k] + a0 + a1 * s->cq[k]);
                q1[k] = rhs[k] * dinv[k];
            }
            for (int64_t a = 0; a < mw; a++) {
                const double *ua = phis + nb * a;
                g[a] = dot(ua, q1, nb);
                for (int64_t b = 0; b <= a; b++) {
                    const double *ub = phis + nb * b;
                    double acc_ab = 0.0;
                    for (int64_t k = 0; k < nb; k++) acc_ab += ua[k] * dinv[k] * ub[k];
                    W[a * mw + b] = W[b * mw + a] = acc_ab;
                }
            }
            /* M = I + W S (S block diagonal, 2x2 per vehicle), overwriting W row by row. */
            double Mx[WOODBURY_MAX * WOODBURY_MAX];
            for (int64_t a = 0; a < mw; a++)
                for (int64_t b = 0; b < mw; b++) {
                    const int64_t vb = b / 2, jb = b % 2;
                    const double *S = s->S + 4 * act[vb];
                    Mx[a * mw + b] = (a == b) + W[a * mw + 2 * vb] * S[jb]
                                     + W[a * mw + 2 * vb + 1] * S[2 + jb];
                }
            if (lu_solve(Mx, g, mw) != 0) return -1;
            for (int64_t v = 0; v < na; v++) {
                const double *S = s->S + 4 * act[v];
                Su[2 * v] = S[0] * g[2 * v] + S[1] * g[2 * v + 1];
                Su[2 * v + 1] = S[2] * g[2 * v] + S[3] * g[2 * v + 1];
            }
            for (int64_t k = 0; k < nb; k++) {
                double acc_k = rhs[k];
                for (int64_t a = 0; a < mw; a++) acc_k -= phis[nb * a + k] * Su[a];
                q1[k] = acc_k * dinv[k];
            }
        } else {
            memset(D, 0, sizeof(double) * nb * nb);
            for (int64_t k = 0; k < nb; k++) D[k * nb + k] = sc * s->lam[k] + a0 + a1 * s->cq[k];
            for (int64_t z = 0; z < nz; z++) {
                const double d = dmg[i * nz + z];
                if (d == 0.0) continue;
                const double *G = s->G + z * nb * nb;
                for (int64_t k = 0; k < nb * nb; k++) D[k] -= sc * d * G[k];
            }
            for (int64_t v = 0; v < na; v++) {
                const double *p1 = phis + 2 * nb * v, *p2 = p1 + nb, *S = s->S + 4 * act[v];
                for (int64_t k = 0; k < nb; k++) {
                    const double u = S[0] * p1[k] + S[1] * p2[k], w = S[2] * p1[k] + S[3] * p2[k];
                    double *row = D + k * nb;
                    for (int64_t l = 0; l < nb; l++) row[l] += u * p1[l] + w * p2[l];
                }
            }
            /* Cholesky D = L L^T in place (lower triangle), then solve. */
            for (int64_t j = 0; j < nb; j++) {
                double *Lj = D + j * nb;
                double d = Lj[j] - dot(Lj, Lj, j);
                if (!(d > 0.0)) return (int)(j + 1);
                d = sqrt(d);
                Lj[j] = d;
                for (int64_t k = j + 1; k < nb; k++) {
                    double *Lk = D + k * nb;
                    Lk[j] = (Lk[j] - dot(Lk, Lj, j)) / d;
                }
            }
            for (int64_t k = 0; k < nb; k++)
                q1[k] = (rhs[k] - dot(D + k * nb, q1, k)) / D[k * nb + k];
            for (int64_t k = nb - 1; k >= 0; k--) {
                double acc_k = q1[k];
                for (int64_t l = k + 1; l < nb; l++) acc_k -= D[l * nb + k] * q1[l];
                q1[k] = acc_k / D[k * nb + k];
            }
        }
        /* Vehicles: y1 = A^-1 (rv - K_yw w), then Newmark updates. */
        double e_veh = 0.0;
        for (int64_t ia = 0; ia < na; ia++) {
            const int64_t v = act[ia];
            const double *p1 = phis + 2 * nb * ia, *p2 = p1 + nb, *rv = rvs + 4 * ia,
                         *r = rr + 2 * ia;
            const double *B = s->B + 8 * v, *Ai = s->Ainv + 16 * v;
            const double w1 = dot(p1, q1, nb), w2 = dot(p2, q1, nb);
            double b[4], y1[4];
            for (int a = 0; a < 4; a++) b[a] = rv[a] - (B[a] * w1 + B[4 + a] * w2);
            for (int a = 0; a < 4; a++) y1[a] = dot(Ai + 4 * a, b, 4);
            double *y = s->y + 4 * v, *yd = s->yd + 4 * v, *ydd = s->ydd + 4 * v;
            for (int a = 0; a < 4; a++) {
                const double dy = y1[a] - y[a];
                ydd[a] = a0 * dy - a4 * yd[a] - ydd[a];
                yd[a] = a1 * dy - yd[a];
                y[a] = y1[a];
            }
            double z[6] = {w1 + r[0], w2 + r[1], y[0], y[1], y[2], y[3]};
            const double *Kv = s->Kv + 36 * v, *My = s->My + 4 * v;
            for (int a = 0; a < 6; a++) e_veh += 0.5 * z[a] * dot(Kv + 6 * a, z, 6);
            for (int a = 0; a < 4; a++) e_veh += 0.5 * My[a] * yd[a] * yd[a] - s->Fg[4 * v + a] * y[a];
        }
        for (int64_t k = 0; k < nb; k++) {
            const double dq = q1[k] - s->q[k];
            s->qdd[k] = a0 * dq - a4 * s->qd[k] - s->qdd[k];
            s->qd[k] = a1 * dq - s->qd[k];
            s->q[k] = q1[k];
        }
        /* Strain energy needs s(Omega^2 - sum d G) q. */
        for (int64_t k = 0; k < nb; k++) kq[k] = sc * s->lam[k] * s->q[k];
        for (int64_t z = 0; z < nz; z++) {
            const double d = dmg[i * nz + z];
            if (d == 0.0) continue;
            const double *G = s->G + z * nb * nb;
            for (int64_t k = 0; k < nb; k++) kq[k] -= sc * d * dot(G + k * nb, s->q, nb);
        }
        s->n = n + 1;
        for (int64_t j = 0; j < nk; j++) {
            acc[i * nk + j] = dot(s->Ps + j * nb, s->qdd, nb);
            defl[i * nk + j] = dot(s->Ps + j * nb, s->q, nb);
        }
        energy[i] = 0.5 * dot(s->qd, s->qd, nb) + 0.5 * dot(s->q, kq, nb) + e_veh;
    }
    return 0;
}
