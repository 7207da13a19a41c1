/* Shared maths of the controller twins; see pb_design.h and docs/c_blocks.md. */
#include "pb_design.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "pendubot_model.h"

/* Largest matrix of the internal work buffers (the expm of the 5 x 5 ZOH block, n + n of a solve). */
#define PB_BUF 8

int pb_ticks_of(double seconds, const char *field, int allow_zero, long long *ticks, char *msg, size_t msg_len)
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

const char *pb_repr(double x, char *buf, size_t len)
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

void pb_matmul(int n, int m, int p, const double *a, const double *b, double *c)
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

int pb_solve(int n, int m, const double *a, const double *b, double *x)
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

static double norm1(int n, const double *a)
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

void pb_expm(int n, const double *a, double *e)
{
    static const double b[14] = {64764752532480000.0, 32382376266240000.0, 7771770303897600.0,
                                 1187353796428800.0, 129060195264000.0, 10559470521600.0, 670442572800.0,
                                 33522128640.0, 1323241920.0, 40840800.0, 960960.0, 16380.0, 182.0, 1.0};
    const double theta13 = 5.371920351148152;
    double s[PB_BUF * PB_BUF] = {0.0}, a2[PB_BUF * PB_BUF], a4[PB_BUF * PB_BUF], a6[PB_BUF * PB_BUF];
    double t1[PB_BUF * PB_BUF], t2[PB_BUF * PB_BUF], u[PB_BUF * PB_BUF], v[PB_BUF * PB_BUF];
    double num[PB_BUF * PB_BUF], den[PB_BUF * PB_BUF];
    double scale = 1.0, nrm = norm1(n, a);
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

void pb_c2d_zoh(int n, const double *A, const double *B, double h, double *Ad, double *Bd)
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

static void transpose(int n, const double *a, double *t)
{
    int i, j;
    for (i = 0; i < n; i++)
        for (j = 0; j < n; j++)
            t[j * n + i] = a[i * n + j];
}

/* The doubling iteration: A_{k+1} = A_k W^-1 A_k, G_{k+1} = G_k + A_k W^-1 G_k A_k',
 * H_{k+1} = H_k + A_k' H_k W^-1 A_k with W = I + G_k H_k; H_k converges to the stabilising X
 * quadratically while A_k vanishes (Chu, Fan, Lin, Wang 2004; Chu, Fan, Lin 2005). */
static int doubling(int n, double *Ak, double *Gk, double *Hk, double *X)
{
    double W[PB_BUF * PB_BUF], WA[PB_BUF * PB_BUF], WG[PB_BUF * PB_BUF], At[PB_BUF * PB_BUF];
    double t[PB_BUF * PB_BUF], An[PB_BUF * PB_BUF], Gn[PB_BUF * PB_BUF], Hn[PB_BUF * PB_BUF];
    int it, i, nn = n * n;
    for (it = 0; it < 200; it++) {
        double change = 0.0, size = 0.0;
        pb_matmul(n, n, n, Gk, Hk, W);
        for (i = 0; i < n; i++)
            W[i * n + i] += 1.0;
        if (pb_solve(n, n, W, Ak, WA) || pb_solve(n, n, W, Gk, WG))
            return -1;
        transpose(n, Ak, At);
        pb_matmul(n, n, n, Ak, WA, An);
        pb_matmul(n, n, n, Ak, WG, t);
        pb_matmul(n, n, n, t, At, Gn);
        pb_matmul(n, n, n, Hk, WA, t);
        pb_matmul(n, n, n, At, t, Hn);
        for (i = 0; i < nn; i++) {
            Gn[i] += Gk[i];
            Hn[i] += Hk[i];
            change += fabs(Hn[i] - Hk[i]);
            size += fabs(Hn[i]);
            if (!isfinite(Hn[i]) || !isfinite(Gn[i]) || !isfinite(An[i]))
                return -1;
        }
        memcpy(Ak, An, sizeof(double) * (size_t)nn);
        memcpy(Gk, Gn, sizeof(double) * (size_t)nn);
        memcpy(Hk, Hn, sizeof(double) * (size_t)nn);
        if (change <= 1e-15 * size && norm1(n, Ak) < 1e-6)
            break;
    }
    if (it == 200)
        return -1;
    /* symmetric by construction up to rounding: return the symmetric part */
    for (i = 0; i < nn; i++) {
        int r = i / n, c = i % n;
        X[i] = 0.5 * (Hk[r * n + c] + Hk[c * n + r]);
    }
    return 0;
}

int pb_dare(int n, const double *A, const double *B, const double *Q, double R, double *X, double *K)
{
    double Ak[PB_BUF * PB_BUF], Gk[PB_BUF * PB_BUF], Hk[PB_BUF * PB_BUF], xb[PB_BUF], xa[PB_BUF * PB_BUF];
    double den;
    int i, j;
    memcpy(Ak, A, sizeof(double) * (size_t)(n * n));
    memcpy(Hk, Q, sizeof(double) * (size_t)(n * n));
    for (i = 0; i < n; i++)
        for (j = 0; j < n; j++)
            Gk[i * n + j] = B[i] * B[j] / R;
    if (doubling(n, Ak, Gk, Hk, X))
        return -1;
    pb_matmul(n, n, 1, X, B, xb);          /* X B */
    pb_matmul(n, n, n, X, A, xa);          /* X A */
    den = R;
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

int pb_care(int n, const double *A, const double *B, const double *Q, double R, double *X, double *K)
{
    double Ag[PB_BUF * PB_BUF], Agt[PB_BUF * PB_BUF], G[PB_BUF * PB_BUF], AiG[PB_BUF * PB_BUF];
    double AtiQ[PB_BUF * PB_BUF], W[PB_BUF * PB_BUF], V[PB_BUF * PB_BUF], Wt[PB_BUF * PB_BUF];
    double eye[PB_BUF * PB_BUF] = {0.0}, Vi[PB_BUF * PB_BUF], QAi[PB_BUF * PB_BUF], Ai[PB_BUF * PB_BUF];
    double Ak[PB_BUF * PB_BUF], Gk[PB_BUF * PB_BUF], Hk[PB_BUF * PB_BUF], t[PB_BUF * PB_BUF];
    double gamma = 1.0 + norm1(n, A);
    int i, j, nn = n * n;
    for (i = 0; i < n; i++) {
        eye[i * n + i] = 1.0;
        for (j = 0; j < n; j++)
            G[i * n + j] = B[i] * B[j] / R;
    }
    /* Cayley transform with gamma > 0 (SDA-1): A_g = A - gamma I, W = A_g' + Q A_g^-1 G,
     * V = A_g + G A_g'^-1 Q; A_0 = I + 2 gamma V^-1, G_0 = 2 gamma A_g^-1 G W^-1, H_0 = 2 gamma W^-1 Q A_g^-1. */
    memcpy(Ag, A, sizeof(double) * (size_t)nn);
    for (i = 0; i < n; i++)
        Ag[i * n + i] -= gamma;
    transpose(n, Ag, Agt);
    if (pb_solve(n, n, Ag, G, AiG) || pb_solve(n, n, Agt, Q, AtiQ) || pb_solve(n, n, Ag, eye, Ai))
        return -1;
    pb_matmul(n, n, n, Q, AiG, W);
    pb_matmul(n, n, n, G, AtiQ, V);
    for (i = 0; i < nn; i++) {
        W[i] += Agt[i];
        V[i] += Ag[i];
    }
    if (pb_solve(n, n, V, eye, Vi))
        return -1;
    for (i = 0; i < nn; i++)
        Ak[i] = eye[i] + 2.0 * gamma * Vi[i];
    /* G_0 = 2 gamma (A_g^-1 G) W^-1: solve W' Y = (A_g^-1 G)' and transpose */
    transpose(n, W, Wt);
    transpose(n, AiG, t);
    if (pb_solve(n, n, Wt, t, Gk))
        return -1;
    transpose(n, Gk, t);
    for (i = 0; i < nn; i++)
        Gk[i] = 2.0 * gamma * t[i];
    pb_matmul(n, n, n, Q, Ai, QAi);
    if (pb_solve(n, n, W, QAi, Hk))
        return -1;
    for (i = 0; i < nn; i++)
        Hk[i] *= 2.0 * gamma;
    if (doubling(n, Ak, Gk, Hk, X))
        return -1;
    for (j = 0; j < n; j++) {
        double acc = 0.0;
        for (i = 0; i < n; i++)
            acc += B[i] * X[i * n + j];
        K[j] = acc / R;
    }
    return 0;
}

void pb_accelerations(double J1, double J2, double J, double g1, double g2, double phi, double phid, double psi,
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

double pb_arm_torque(double J1, double J2, double J, double g1, double g2, double phi, double phid, double psi,
                     double psid, double psi_dd)
{
    double d = psi - phi;
    double jc = J * cos(d), js = J * sin(d);
    double r_arm = g1 * sin(psi) - js * phid * phid;
    double r_pend = g2 * sin(phi) + js * psid * psid;
    double phi_dd = (r_pend - jc * psi_dd) / J2;
    return J1 * psi_dd + jc * phi_dd - r_arm;
}

double pb_ffgain(double eps, double h_sub)
{
    double r = h_sub / eps;
    return 1.0 / (1.0 - (1.0 + r) * exp(-r));
}

double pb_candidate_q(int number)
{
    static const double q[10] = {-1.0, 0.5, 1.0, 2.0, 5.0, 10.0, 25.0, 50.0, 75.0, 100.0};
    return number >= 1 && number <= 9 ? q[number] : -1.0;
}

int pb_weights(int candidate, double q11, double q12, double q22, double r, double Q[4], double *R, char *msg,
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

/* The internal dynamics (3.4): A = [[0, 1], [0, 0]], B = [0, g2]; ZOH at h_sub when h_sub > 0. */
static void internal_model(double g2, double h_sub, double A[4], double B[2])
{
    const double Ac[4] = {0.0, 1.0, 0.0, 0.0};
    const double Bc[2] = {0.0, g2};
    if (h_sub > 0.0) {
        pb_c2d_zoh(2, Ac, Bc, h_sub, A, B);
    } else {
        memcpy(A, Ac, sizeof Ac);
        memcpy(B, Bc, sizeof Bc);
    }
}

int pb_outer_lqr(const double Q[4], double R, double g2, double h_sub, double K[2], char *msg, size_t msg_len)
{
    double A[4], B[2], X[4];
    int status;
    internal_model(g2, h_sub, A, B);
    status = h_sub > 0.0 ? pb_dare(2, A, B, Q, R, X, K) : pb_care(2, A, B, Q, R, X, K);
    if (status) {
        snprintf(msg, msg_len, "Q: LQR design failed: no stabilising Riccati solution (Q = [[%g, %g], [%g, %g]])",
                 Q[0], Q[1], Q[2], Q[3]);
        return -1;
    }
    return 0;
}

int pb_outer_place(double p1, double p2, double g2, double h_sub, double K[2], char *msg, size_t msg_len)
{
    if (p1 >= 0.0 || p2 >= 0.0) {
        snprintf(msg, msg_len, "poles: must be in the open left half-plane (got [%.17g, %.17g])", p1, p2);
        return -1;
    }
    if (h_sub > 0.0) {
        /* det(zI - Ad + Bd K) = (z - z1)(z - z2) with Ad = [[1, h], [0, 1]], Bd = [g2 h^2/2, g2 h] */
        double z1 = exp(p1 * h_sub), z2 = exp(p2 * h_sub);
        double b1 = 0.5 * g2 * h_sub * h_sub, b2 = g2 * h_sub;
        K[0] = (1.0 - z1) * (1.0 - z2) / (b2 * h_sub);
        K[1] = (2.0 - z1 - z2 - b1 * K[0]) / b2;
    } else {
        /* det(sI - A + B K) = s^2 + g2 K2 s + g2 K1 = (s - p1)(s - p2) */
        K[0] = p1 * p2 / g2;
        K[1] = -(p1 + p2) / g2;
    }
    return 0;
}
