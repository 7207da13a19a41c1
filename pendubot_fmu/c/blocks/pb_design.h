/*
 * Shared C99 maths of the controller twins beyond pendubot_model.h and outer_design.h: the period in
 * ticks, Python's float repr for the messages, small dense linear algebra, the matrix exponential and
 * ZOH discretisation, the Riccati solvers, the remaining model terms of pendubot_fmu/model.py (eq. 2.1
 * solved for the accelerations and inverted for the arm), eq. 5.16 and the weights of
 * design.weights. Header-only (static inline), as every shared header of the twins: each block's
 * translation unit gets its own copy.
 *
 * The Python blocks design with python-control / SciPy (LAPACK); where that is a numerical
 * algorithm C cannot repeat to the bit, the functions here solve the same problem with a
 * documented deterministic algorithm (docs/c_blocks.md gives the algorithms and the measured
 * agreement). Matrices are row-major arrays of doubles.
 */
#ifndef PB_DESIGN_H
#define PB_DESIGN_H

#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "outer_design.h"
#include "pendubot_model.h"

/* Largest matrix of the internal work buffers: the n^2 x n^2 Kronecker form of a Lyapunov equation. */
#define PB_BUF 16

/* Python's repr of a float (the shortest text that reads back to it) into buf, for the messages. */
static inline const char *pb_repr(double x, char *buf, size_t len)
{
    int prec;
    if (isnan(x)) {
        snprintf(buf, len, "nan");
        return buf;
    }
    if (isinf(x)) {
        snprintf(buf, len, x > 0 ? "inf" : "-inf");
        return buf;
    }
    for (prec = 1; prec < 17; prec++) {
        snprintf(buf, len, "%.*g", prec, x);
        if (strtod(buf, NULL) == x)
            break;
    }
    snprintf(buf, len, "%.*g", prec, x);
    if (strpbrk(buf, ".en") == NULL && strlen(buf) + 2 < len)
        strcat(buf, ".0");
    return buf;
}

/* blocks.ticks_of: seconds as a whole number of 5 ms ticks (positive, or >= 0 with allow_zero) into *ticks.
 * Returns 0, or -1 with the message naming field. */
static inline int pb_ticks_of(double seconds, const char *field, int allow_zero, long long *ticks, char *msg, size_t msg_len)
{
    char text[32];
    double t = seconds / PB_BASE_STEP, n;
    if (!isfinite(seconds)) {
        snprintf(msg, msg_len, "%s: must be a finite number of seconds (got %s)", field, pb_repr(seconds, text, 32));
        return -1;
    }
    if (!isfinite(t)) {
        snprintf(msg, msg_len, "%s: is too large to count in 5 ms ticks (got %s s)", field, pb_repr(seconds, text, 32));
        return -1;
    }
    n = pb_round(t);
    if (n < (allow_zero ? 0.0 : 1.0) || fabs(n * PB_BASE_STEP - seconds) > 1e-9 || n > 9.0e15) {
        snprintf(msg, msg_len, "%s: must be a %s integer multiple of 5 ms (got %s s)", field,
                 allow_zero ? "non-negative" : "positive", pb_repr(seconds, text, 32));
        return -1;
    }
    *ticks = (long long)n;
    return 0;
}

/* c = a b with a (n x m) and b (m x p); c may not alias a or b. */
static inline void pb_matmul(int n, int m, int p, const double *a, const double *b, double *c)
{
    int i, j, k;
    for (i = 0; i < n; i++) {
        for (j = 0; j < p; j++) {
            double acc = 0.0;
            for (k = 0; k < m; k++)
                acc += a[i * m + k] * b[k * p + j];
            c[i * p + j] = acc;
        }
    }
}

/* x = a^-1 b for a (n x n), b (n x m) by Gaussian elimination with partial pivoting.
 * Returns 0, or -1 when a pivot is zero or not finite. a and b are not changed. */
static inline int pb_solve(int n, int m, const double *a, const double *b, double *x)
{
    double lu[PB_BUF * PB_BUF], rhs[PB_BUF * PB_BUF];
    int i, j, k;
    memcpy(lu, a, sizeof(double) * (size_t)(n * n));
    memcpy(rhs, b, sizeof(double) * (size_t)(n * m));
    for (k = 0; k < n; k++) {
        int piv = k;
        for (i = k + 1; i < n; i++)
            if (fabs(lu[i * n + k]) > fabs(lu[piv * n + k]))
                piv = i;
        if (!(lu[piv * n + k] != 0.0) || !isfinite(lu[piv * n + k]))
            return -1;
        if (piv != k) {
            for (j = 0; j < n; j++) {
                double t = lu[k * n + j];
                lu[k * n + j] = lu[piv * n + j];
                lu[piv * n + j] = t;
            }
            for (j = 0; j < m; j++) {
                double t = rhs[k * m + j];
                rhs[k * m + j] = rhs[piv * m + j];
                rhs[piv * m + j] = t;
            }
        }
        for (i = k + 1; i < n; i++) {
            double f = lu[i * n + k] / lu[k * n + k];
            for (j = k; j < n; j++)
                lu[i * n + j] -= f * lu[k * n + j];
            for (j = 0; j < m; j++)
                rhs[i * m + j] -= f * rhs[k * m + j];
        }
    }
    for (i = n - 1; i >= 0; i--) {
        for (j = 0; j < m; j++) {
            double acc = rhs[i * m + j];
            for (k = i + 1; k < n; k++)
                acc -= lu[i * n + k] * x[k * m + j];
            x[i * m + j] = acc / lu[i * n + i];
        }
    }
    return 0;
}

/* The 1-norm (largest column sum) of a (n x n). */
static inline double pb_norm1(int n, const double *a)
{
    double best = 0.0;
    int i, j;
    for (j = 0; j < n; j++) {
        double col = 0.0;
        for (i = 0; i < n; i++)
            col += fabs(a[i * n + j]);
        if (col > best)
            best = col;
    }
    return best;
}

/* e = expm(a) for a (n x n): scaling and squaring of the degree-13 Pade approximant (Higham 2005, the
 * algorithm of scipy.linalg.expm). */
static inline void pb_expm(int n, const double *a, double *e)
{
    static const double b[14] = {64764752532480000.0, 32382376266240000.0, 7771770303897600.0,
                                 1187353796428800.0, 129060195264000.0, 10559470521600.0, 670442572800.0,
                                 33522128640.0, 1323241920.0, 40840800.0, 960960.0, 16380.0, 182.0, 1.0};
    const double theta13 = 5.371920351148152;
    double s[PB_BUF * PB_BUF] = {0.0}, a2[PB_BUF * PB_BUF], a4[PB_BUF * PB_BUF], a6[PB_BUF * PB_BUF];
    double t1[PB_BUF * PB_BUF], t2[PB_BUF * PB_BUF], u[PB_BUF * PB_BUF], v[PB_BUF * PB_BUF];
    double num[PB_BUF * PB_BUF], den[PB_BUF * PB_BUF];
    double scale = 1.0, nrm = pb_norm1(n, a);
    int squarings = 0, i, k, nn = n * n;
    if (nrm > theta13) {
        squarings = (int)ceil(log2(nrm / theta13));
        scale = ldexp(1.0, -squarings);
    }
    for (i = 0; i < nn; i++)
        s[i] = a[i] * scale;
    pb_matmul(n, n, n, s, s, a2);
    pb_matmul(n, n, n, a2, a2, a4);
    pb_matmul(n, n, n, a4, a2, a6);
    for (i = 0; i < nn; i++)
        t1[i] = b[13] * a6[i] + b[11] * a4[i] + b[9] * a2[i];
    pb_matmul(n, n, n, a6, t1, t2);
    for (i = 0; i < nn; i++)
        t2[i] += b[7] * a6[i] + b[5] * a4[i] + b[3] * a2[i] + (i % (n + 1) == 0 ? b[1] : 0.0);
    pb_matmul(n, n, n, s, t2, u);
    for (i = 0; i < nn; i++)
        t1[i] = b[12] * a6[i] + b[10] * a4[i] + b[8] * a2[i];
    pb_matmul(n, n, n, a6, t1, v);
    for (i = 0; i < nn; i++) {
        v[i] += b[6] * a6[i] + b[4] * a4[i] + b[2] * a2[i] + (i % (n + 1) == 0 ? b[0] : 0.0);
        num[i] = v[i] + u[i];
        den[i] = v[i] - u[i];
    }
    pb_solve(n, n, den, num, e);
    for (k = 0; k < squarings; k++) {
        pb_matmul(n, n, n, e, e, t1);
        memcpy(e, t1, sizeof(double) * (size_t)nn);
    }
}

/* Zero-order-hold discretisation of x' = A x + B u (n states, one input) over h (s): the blocks of
 * expm([[A, B], [0, 0]] h), as scipy.signal.cont2discrete(method="zoh") does. */
static inline void pb_c2d_zoh(int n, const double *A, const double *B, double h, double *Ad, double *Bd)
{
    double m[PB_BUF * PB_BUF] = {0.0}, em[PB_BUF * PB_BUF];
    int i, j, w = n + 1;
    for (i = 0; i < n; i++) {
        for (j = 0; j < n; j++)
            m[i * w + j] = A[i * n + j] * h;
        m[i * w + n] = B[i] * h;
    }
    pb_expm(w, m, em);
    for (i = 0; i < n; i++) {
        for (j = 0; j < n; j++)
            Ad[i * n + j] = em[i * w + j];
        Bd[i] = em[i * w + n];
    }
}

/* t = a' for a (n x n). */
static inline void pb_transpose(int n, const double *a, double *t)
{
    int i, j;
    for (i = 0; i < n; i++)
        for (j = 0; j < n; j++)
            t[j * n + i] = a[i * n + j];
}

/* a = I (n x n). */
static inline void pb_identity(int n, double *a)
{
    int i;
    for (i = 0; i < n * n; i++)
        a[i] = i % (n + 1) == 0 ? 1.0 : 0.0;
}

/* inv = a^-1 and log |det a| by Gaussian elimination with partial pivoting; 0 or -1 (singular). */
static inline int pb_invert(int n, const double *a, double *inv, double *log_abs_det)
{
    double lu[PB_BUF * PB_BUF], eye[PB_BUF * PB_BUF];
    int i, j, k;
    memcpy(lu, a, sizeof(double) * (size_t)(n * n));
    *log_abs_det = 0.0;
    for (k = 0; k < n; k++) {               /* the determinant from the same elimination */
        int piv = k;
        for (i = k + 1; i < n; i++)
            if (fabs(lu[i * n + k]) > fabs(lu[piv * n + k]))
                piv = i;
        if (!(lu[piv * n + k] != 0.0) || !isfinite(lu[piv * n + k]))
            return -1;
        for (j = 0; j < n && piv != k; j++) {
            double t = lu[k * n + j];
            lu[k * n + j] = lu[piv * n + j];
            lu[piv * n + j] = t;
        }
        *log_abs_det += log(fabs(lu[k * n + k]));
        for (i = k + 1; i < n; i++) {
            double f = lu[i * n + k] / lu[k * n + k];
            for (j = k; j < n; j++)
                lu[i * n + j] -= f * lu[k * n + j];
        }
    }
    pb_identity(n, eye);
    return pb_solve(n, n, a, eye, inv);
}

/* The stabilising X of a Riccati equation from its 2n x 2n matrix Z whose stable eigenvalues (left
 * half-plane) belong to the invariant subspace [I; X]: the matrix sign function W = sign(Z) by the
 * Newton iteration Z <- (Z / c + c Z^-1) / 2 with determinant scaling c = |det Z|^(1/2n), then the
 * subspace null(W + I), i.e. [W12; W22 + I] X = -[W11 + I; W21] in the least-squares sense (normal
 * equations). Roberts 1980; Byers 1987. Returns -1 when Z has eigenvalues on (or too near) the
 * imaginary axis: no stabilising solution. */
static inline int pb_sign_subspace(int n, double *Z, double *X)
{
    double inv[PB_BUF * PB_BUF], M[PB_BUF * PB_BUF], rhs[PB_BUF * PB_BUF], MtM[PB_BUF * PB_BUF];
    double Mtr[PB_BUF * PB_BUF];
    int m = 2 * n, mm = 4 * n * n, it, i, j, k, scaled = 1;
    for (it = 0; it < 100; it++) {
        double logdet, c = 1.0, change = 0.0, size = 0.0;
        if (pb_invert(m, Z, inv, &logdet))
            return -1;
        if (scaled)
            c = exp(logdet / m);
        for (i = 0; i < mm; i++) {
            double z = 0.5 * (Z[i] / c + c * inv[i]);
            change += fabs(z - Z[i]);
            size += fabs(z);
            Z[i] = z;
            if (!isfinite(z))
                return -1;
        }
        if (change <= 1e-2 * size)
            scaled = 0;                     /* near convergence: plain Newton, quadratic */
        if (change <= 1e-14 * size)
            break;
    }
    if (it == 100)
        return -1;
    for (i = 0; i < m; i++) {              /* M = [W12; W22 + I] (2n x n), rhs = -[W11 + I; W21] */
        for (j = 0; j < n; j++) {
            M[i * n + j] = Z[i * m + n + j] + (i == n + j ? 1.0 : 0.0);
            rhs[i * n + j] = -(Z[i * m + j] + (i == j ? 1.0 : 0.0));
        }
    }
    for (i = 0; i < n; i++) {
        for (j = 0; j < n; j++) {
            double a = 0.0, b = 0.0;
            for (k = 0; k < m; k++) {
                a += M[k * n + i] * M[k * n + j];
                b += M[k * n + i] * rhs[k * n + j];
            }
            MtM[i * n + j] = a;
            Mtr[i * n + j] = b;
        }
    }
    if (pb_solve(n, n, MtM, Mtr, X))
        return -1;
    for (i = 0; i < n; i++)
        for (j = 0; j < n; j++)
            if (!isfinite(X[i * n + j]))
                return -1;
    return 0;
}

/* Newton refinement of a Riccati solution (Kleinman 1968 for continuous, Hewer 1971 for discrete time):
 * with the gain K of X and Ac = A - B K, solve the Lyapunov equation Ac' X + X Ac + Q + K' R K = 0
 * (discrete: the Stein equation X = Ac' X Ac + Q + K' R K) for the next X, by its Kronecker form.
 * Each step halves the number of wrong digits at worst; a few from the sign-function start. */
static inline int pb_gain(int n, int discrete, const double *A, const double *B, double R, const double *X, double *K)
{
    double xb[PB_BUF], xa[PB_BUF * PB_BUF], den = R;
    int i, j;
    if (!discrete) {
        for (j = 0; j < n; j++) {
            double acc = 0.0;
            for (i = 0; i < n; i++)
                acc += B[i] * X[i * n + j];
            K[j] = acc / R;
        }
        return 0;
    }
    pb_matmul(n, n, 1, X, B, xb);
    pb_matmul(n, n, n, X, A, xa);
    for (i = 0; i < n; i++)
        den += B[i] * xb[i];
    for (j = 0; j < n; j++) {
        double acc = 0.0;
        for (i = 0; i < n; i++)
            acc += B[i] * xa[i * n + j];
        K[j] = acc / den;
    }
    return 0;
}

static inline int pb_newton(int n, int discrete, const double *A, const double *B, const double *Q, double R, double *X,
                  double *K)
{
    double L[PB_BUF * PB_BUF * 4], Ac[PB_BUF * PB_BUF], rhs[PB_BUF * 2], next[PB_BUF * 2];
    int step, i, j, k, l, nn = n * n;
    for (step = 0; step < 8; step++) {
        double change = 0.0, size = 0.0;
        pb_gain(n, discrete, A, B, R, X, K);
        for (i = 0; i < n; i++)
            for (j = 0; j < n; j++)
                Ac[i * n + j] = A[i * n + j] - B[i] * K[j];
        /* L vec(X) = rhs with vec(X)[i n + j] = X[i][j] */
        for (i = 0; i < n; i++) {
            for (j = 0; j < n; j++) {
                int row = i * n + j;
                rhs[row] = Q[row] + K[i] * R * K[j];
                for (k = 0; k < n; k++) {
                    for (l = 0; l < n; l++) {
                        double coef;
                        if (discrete)
                            coef = (k == i && l == j ? 1.0 : 0.0) - Ac[k * n + i] * Ac[l * n + j];
                        else
                            coef = -((l == j ? Ac[k * n + i] : 0.0) + (k == i ? Ac[l * n + j] : 0.0));
                        L[row * nn + k * n + l] = coef;
                    }
                }
            }
        }
        if (pb_solve(nn, 1, L, rhs, next))
            return -1;
        for (i = 0; i < nn; i++) {
            int r = i / n, c = i % n;
            double x = 0.5 * (next[r * n + c] + next[c * n + r]);
            change += fabs(x - X[i]);
            size += fabs(x);
            if (!isfinite(x))
                return -1;
            X[i] = x;
        }
        if (change <= 4e-16 * size)
            break;
    }
    pb_gain(n, discrete, A, B, R, X, K);
    return 0;
}

/* The 2n x 2n matrix of the sign method: the Hamiltonian [[A, -G], [-Q, -A']] (G = B R^-1 B') or, for the
 * discrete ARE, the Cayley transform (S - I)(S + I)^-1 of the symplectic S = [[A + G A^-T Q, -G A^-T],
 * [-A^-T Q, A^-T]] (|lambda| < 1 maps to the left half-plane). */
static inline int pb_riccati(int n, int discrete, const double *A, const double *B, const double *Q, double R, double *X,
                   double *K)
{
    double Z[PB_BUF * PB_BUF], G[PB_BUF * PB_BUF];
    int i, j, m = 2 * n;
    for (i = 0; i < n; i++)
        for (j = 0; j < n; j++)
            G[i * n + j] = B[i] * B[j] / R;
    if (!discrete) {
        for (i = 0; i < n; i++) {
            for (j = 0; j < n; j++) {
                Z[i * m + j] = A[i * n + j];
                Z[i * m + n + j] = -G[i * n + j];
                Z[(n + i) * m + j] = -Q[i * n + j];
                Z[(n + i) * m + n + j] = -A[j * n + i];
            }
        }
    } else {
        double At[PB_BUF * PB_BUF] = {0.0}, Ait[PB_BUF * PB_BUF], GAit[PB_BUF * PB_BUF], t[PB_BUF * PB_BUF], logdet;
        double S[PB_BUF * PB_BUF], Sm[PB_BUF * PB_BUF], Sp[PB_BUF * PB_BUF], Spi[PB_BUF * PB_BUF];
        pb_transpose(n, A, At);
        if (pb_invert(n, At, Ait, &logdet))
            return -1;
        pb_matmul(n, n, n, G, Ait, GAit);
        pb_matmul(n, n, n, GAit, Q, t);
        for (i = 0; i < n; i++) {
            for (j = 0; j < n; j++) {
                S[i * m + j] = A[i * n + j] + t[i * n + j];
                S[i * m + n + j] = -GAit[i * n + j];
                S[(n + i) * m + n + j] = Ait[i * n + j];
            }
        }
        pb_matmul(n, n, n, Ait, Q, t);
        for (i = 0; i < n; i++)
            for (j = 0; j < n; j++)
                S[(n + i) * m + j] = -t[i * n + j];
        for (i = 0; i < m * m; i++) {
            Sm[i] = S[i] - (i % (m + 1) == 0 ? 1.0 : 0.0);
            Sp[i] = S[i] + (i % (m + 1) == 0 ? 1.0 : 0.0);
        }
        if (pb_invert(m, Sp, Spi, &logdet))
            return -1;
        pb_matmul(m, m, m, Sm, Spi, Z);
    }
    if (pb_sign_subspace(n, Z, X) || pb_newton(n, discrete, A, B, Q, R, X, K))
        return -1;
    return 0;
}

/* Stabilising solution X of the discrete ARE X = A'XA - A'XB (R + B'XB)^-1 B'XA + Q (one input, R > 0)
 * and the gain K = (R + B'XB)^-1 B'XA. Returns 0, or -1 when there is no stabilising solution. */
static inline int pb_dare(int n, const double *A, const double *B, const double *Q, double R, double *X, double *K)
{
    return pb_riccati(n, 1, A, B, Q, R, X, K);
}

/* Stabilising solution X of the continuous ARE A'X + XA - X B R^-1 B' X + Q = 0 (one input) and
 * K = R^-1 B'X. Returns 0, or -1 when there is no stabilising solution. */
static inline int pb_care(int n, const double *A, const double *B, const double *Q, double R, double *X, double *K)
{
    return pb_riccati(n, 0, A, B, Q, R, X, K);
}

/* Eq. 2.1 solved for (phi_dd, psi_dd) without friction: model.dynamics(p) with b1 = c2 = 0. */
static inline void pb_accelerations(double J1, double J2, double J, double g1, double g2, double phi, double phid, double psi,
                      double psid, double arm_torque, double pend_torque, double *phi_dd, double *psi_dd)
{
    double d = psi - phi;
    double jc = J * cos(d);
    double js = J * sin(d);
    double r_arm = arm_torque - 0.0 * psid + g1 * sin(psi) - js * phid * phid;
    double r_pend = pend_torque + g2 * sin(phi) + js * psid * psid;
    double a = J1 * J2 - jc * jc;
    *phi_dd = (J1 * r_pend - jc * r_arm) / a;
    *psi_dd = (J2 * r_arm - jc * r_pend) / a;
}

/* model.arm_torque: eq. 2.1 inverted for the arm (N m besides friction giving psi_dd). */
static inline double pb_arm_torque(double J1, double J2, double J, double g1, double g2, double phi, double phid, double psi,
                     double psid, double psi_dd)
{
    double d = psi - phi;
    double jc = J * cos(d), js = J * sin(d);
    double r_arm = g1 * sin(psi) - js * phid * phid;
    double r_pend = g2 * sin(phi) + js * psid * psid;
    double phi_dd = (r_pend - jc * psi_dd) / J2;
    return J1 * psi_dd + jc * phi_dd - r_arm;
}

/* design.ffgain: the feed-forward gain of eq. 5.16. */
static inline double pb_ffgain(double eps, double h_sub)
{
    double r = h_sub / eps;
    return 1.0 / (1.0 - (1.0 + r) * exp(-r));
}

/* design.weights: Q (2 x 2) and R of Table 5.6 candidate 1-9 or, with candidate = 0, of q11, q12, q22, r
 * (design.check_weights). Returns 0, or -1 with the message naming candidate, Q or R. */
static inline int pb_weights(int candidate, double q11, double q12, double q22, double r, double Q[4], double *R, char *msg,
               size_t msg_len)
{
    if (candidate != 0) {
        double q = pb_candidate_q(candidate);
        if (q < 0.0) {
            snprintf(msg, msg_len, "candidate: must be one of 1..9 of Table 5.6 (got %d)", candidate);
            return -1;
        }
        Q[0] = q;
        Q[1] = 0.0;
        Q[2] = 0.0;
        Q[3] = q;
        *R = 1.0;
        return 0;
    } else {
        double mid = 0.5 * (q11 + q22), rad = hypot(0.5 * (q11 - q22), q12);
        if (mid - rad < -1e-12) {
            snprintf(msg, msg_len, "Q: must be positive semi-definite (eigenvalues [%.17g, %.17g])", mid - rad,
                     mid + rad);
            return -1;
        }
        if (!(r > 0.0)) {
            snprintf(msg, msg_len, "R: must be > 0 (got %.17g)", r);
            return -1;
        }
        Q[0] = q11;
        Q[1] = q12;
        Q[2] = q12;
        Q[3] = q22;
        *R = r;
        return 0;
    }
}

#endif
