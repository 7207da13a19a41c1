/*
 * Outer-loop gain designs of pendubot_fmu/controllers/design.py for the C twins, on the same design
 * model, the reduced internal dynamics (3.4): the double integrator eta1' = eta2, eta2' = g2 lambda,
 * continuous or zero-order-hold discretised at h (A = [[1, h], [0, 1]], B = [g2 h^2 / 2, g2 h]).
 * Python designs with python-control (LAPACK); C has no LAPACK, so these are the closed-form
 * solutions of the same problems (pole placement; the continuous Riccati equation) and the
 * structured doubling algorithm for the discrete Riccati equation. They agree with python-control
 * to a few units in the last place, not bit for bit (docs/fmus.md, "C twins").
 */
#ifndef PB_OUTER_DESIGN_H
#define PB_OUTER_DESIGN_H

#include <math.h>
#include <stdio.h>

/* Table 5.6: candidate -> q (Q = q I, R = 1). */
static inline double pb_candidate_q(int candidate)
{
    static const double q[10] = {0.0, 0.5, 1.0, 2.0, 5.0, 10.0, 25.0, 50.0, 75.0, 100.0};
    return candidate >= 1 && candidate <= 9 ? q[candidate] : -1.0;
}

/* design.place_design: gains K placing the poles p1, p2 (rad/s, < 0) of the model (h = 0: continuous). */
static inline int pb_place(double p1, double p2, double g2, double h, double *K1, double *K2, char *msg,
                           size_t msg_len)
{
    if (!(p1 < 0.0) || !(p2 < 0.0)) {
        snprintf(msg, msg_len, "poles: must be in the open left half-plane (got [%g, %g])", p1, p2);
        return -1;
    }
    if (h == 0.0) {
        *K1 = p1 * p2 / g2;
        *K2 = -(p1 + p2) / g2;
    } else {
        double z1 = exp(p1 * h), z2 = exp(p2 * h);
        double b1 = g2 * h * h / 2.0, b2 = g2 * h;
        *K1 = (1.0 - z1) * (1.0 - z2) / (g2 * h * h);
        *K2 = (2.0 - z1 - z2 - b1 * *K1) / b2;
    }
    return 0;
}

/* 2x2 helpers of the doubling algorithm (row-major [a b; c d]). */
static inline void pb_mul2(const double *x, const double *y, double *out)
{
    double r[4];
    r[0] = x[0] * y[0] + x[1] * y[2];
    r[1] = x[0] * y[1] + x[1] * y[3];
    r[2] = x[2] * y[0] + x[3] * y[2];
    r[3] = x[2] * y[1] + x[3] * y[3];
    out[0] = r[0]; out[1] = r[1]; out[2] = r[2]; out[3] = r[3];
}

static inline int pb_inv2(const double *x, double *out)
{
    double det = x[0] * x[3] - x[1] * x[2];
    double r[4];
    if (det == 0.0 || !isfinite(det))
        return -1;
    r[0] = x[3] / det; r[1] = -x[1] / det; r[2] = -x[2] / det; r[3] = x[0] / det;
    out[0] = r[0]; out[1] = r[1]; out[2] = r[2]; out[3] = r[3];
    return 0;
}

/* design.check_weights and design.lqr_design: LQR gains for Q = [[q11, q12], [q12, q22]], R = r
 * (h = 0: continuous Riccati equation, closed form; else the discrete one by structured doubling). */
static inline int pb_lqr(double q11, double q12, double q22, double r, double g2, double h, double *K1, double *K2,
                         char *msg, size_t msg_len)
{
    double tr = q11 + q22;
    double eig_min = 0.5 * tr - sqrt(0.25 * (q11 - q22) * (q11 - q22) + q12 * q12);
    if (eig_min < -1e-12) {
        snprintf(msg, msg_len, "Q: must be positive semi-definite (eigenvalues [%g, %g])", eig_min, tr - eig_min);
        return -1;
    }
    if (!(r > 0.0)) {
        snprintf(msg, msg_len, "R: must be > 0 (got %g)", r);
        return -1;
    }
    if (!(q11 > 0.0)) {
        snprintf(msg, msg_len, "Q: LQR design failed: Q[0,0] = %g leaves eta1 undetectable", q11);
        return -1;
    }
    if (h == 0.0) {
        double p2 = sqrt(q11 * r) / g2;
        double p3 = sqrt(r * (2.0 * p2 + q22)) / g2;
        *K1 = g2 * p2 / r;
        *K2 = g2 * p3 / r;
    } else {
        double b1 = g2 * h * h / 2.0, b2 = g2 * h;
        double A[4] = {1.0, h, 0.0, 1.0};
        double G[4] = {b1 * b1 / r, b1 * b2 / r, b1 * b2 / r, b2 * b2 / r};
        double H[4] = {q11, q12, q12, q22};
        double pb1, pb2, s;
        int k, i;
        for (k = 0; k < 64; k++) {
            double W[4], Wi[4], T[4], At[4], An[4], Gn[4], Hn[4], change;
            pb_mul2(G, H, W);
            W[0] += 1.0;
            W[3] += 1.0;
            if (pb_inv2(W, Wi)) {
                snprintf(msg, msg_len, "Q: LQR design failed: the discrete Riccati iteration is singular");
                return -1;
            }
            At[0] = A[0]; At[1] = A[2]; At[2] = A[1]; At[3] = A[3];
            pb_mul2(A, Wi, T);           /* A (I + G H)^-1 */
            pb_mul2(T, A, An);
            pb_mul2(T, G, Gn);
            pb_mul2(Gn, At, Gn);
            pb_mul2(At, H, Hn);
            pb_mul2(Hn, Wi, Hn);
            pb_mul2(Hn, A, Hn);
            change = fabs(Hn[0]) + fabs(Hn[1]) + fabs(Hn[3]);
            for (i = 0; i < 4; i++) {
                A[i] = An[i];
                G[i] += Gn[i];
                H[i] += Hn[i];
            }
            if (change <= 1e-17 * (fabs(H[0]) + fabs(H[1]) + fabs(H[3])))
                break;
        }
        /* K = (r + B' P B)^-1 B' P A with P = H */
        pb1 = H[0] * b1 + H[1] * b2;
        pb2 = H[2] * b1 + H[3] * b2;
        s = r + b1 * pb1 + b2 * pb2;
        *K1 = pb1 / s;
        *K2 = (pb1 * h + pb2) / s;
    }
    if (!isfinite(*K1) || !isfinite(*K2)) {
        snprintf(msg, msg_len, "Q: LQR design failed: gains not finite");
        return -1;
    }
    return 0;
}

/* StateFeedbackOuter.setup: the gains of a block's parameters (lqr: 1 for 'lqr', else 'place';
 * discretization 0 auto, 1 continuous, 2 discrete), designed at the block's period. */
static inline int pb_outer_gains(int lqr, double pole1, double pole2, int candidate, double q11, double q12,
                                 double q22, double r, int discretization, double g2, double period, double *K1,
                                 double *K2, char *msg, size_t msg_len)
{
    long long n_ticks = (long long)floor(period / 0.005 + 0.5);
    int discrete = discretization == 2 || (discretization == 0 && n_ticks > 1);
    double h = discrete ? (double)n_ticks * 0.005 : 0.0;
    if (!lqr)
        return pb_place(pole1, pole2, g2, h, K1, K2, msg, msg_len);
    if (candidate != 0) {
        double q = pb_candidate_q(candidate);
        if (q < 0.0) {
            snprintf(msg, msg_len, "candidate: must be one of 1..9 of Table 5.6 (got %d)", candidate);
            return -1;
        }
        return pb_lqr(q, 0.0, q, 1.0, g2, h, K1, K2, msg, msg_len);
    }
    return pb_lqr(q11, q12, q22, r, g2, h, K1, K2, msg, msg_len);
}

#endif
