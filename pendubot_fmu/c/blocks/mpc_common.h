/* The shared part of the C twins of MPC-1 and MPC-2 (pendubot_fmu/controllers/mpc.py: MPCBase, LinearMPC,
 * LinearPredictor, quasi_newton): the codes both parameter structs use, the state, and the implementation,
 * header-only (static inline) for mpc1.c and mpc2.c. Design route: docs/c_blocks.md. */
#ifndef PB_MPC_COMMON_H
#define PB_MPC_COMMON_H

#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <string.h>

#include "pb_design.h"
#include "pendubot_model.h"

/* The codes of the String parameters both blocks declare (mpc1.h and mpc2.h name them per block). */
#define MPC_TERMINAL_RICCATI 0
#define MPC_TERMINAL_EXPLICIT 1
#define MPC_INTEGRATOR_EULER 0
#define MPC_INTEGRATOR_RK4 1
#define MPC_SOLVER_QUASI_NEWTON 0
#define MPC_SOLVER_EXACT 1

/* mpc.MAX_PREDICTION_STEPS and mpc.LINEAR_ITERATIONS_PER_TICK */
#define MPC_MAX_PREDICTION_STEPS 2000
#define MPC_LINEAR_ITERATIONS_PER_TICK 500

/* The state of both: the design first (P, Hg, Fg, the prediction step), then the warm start. */
typedef struct {
    double P[4];            /* terminal weight */
    double H[4], F[4];      /* gradient map g = H lambda + F eta0 (n_lambda x n_lambda, n_lambda x 2) */
    double phi[4], gamma[2];/* one prediction step eta+ = phi eta + gamma lambda */
    double ff;              /* feed-forward gain on yref */
    double lam[2];          /* the previous solution (warm start) */
    double applied;         /* lambda applied in the current period */
    int n_lambda, sub_steps;
} mpc_state;

/* The parameters both blocks share (MPC-1: n_lambda = 1, gradient 'full'). */
struct mpc_conf {
    double J1, J2, J, g1, g2, b;
    int candidate;
    double q11, q12, q22, r;
    int explicit_terminal;
    double p11, p12, p22, horizon, h_pred;
    int rk4, exact, max_iter;
    double tol;
    int delay;
    double alpha, lambda_max, ffgain, eps;
    int report, n_lambda;
    double period;
};

#define MPC_CONF_FROM(c, p, n, report_gradient)                                                                   \
    do {                                                                                                     \
        (c).J1 = (p)->J1; (c).J2 = (p)->J2; (c).J = (p)->J; (c).g1 = (p)->g1; (c).g2 = (p)->g2;              \
        (c).b = (p)->b; (c).candidate = (p)->candidate; (c).q11 = (p)->q11; (c).q12 = (p)->q12;              \
        (c).q22 = (p)->q22; (c).r = (p)->r; (c).explicit_terminal = (p)->terminal == MPC_TERMINAL_EXPLICIT; \
        (c).p11 = (p)->p11; (c).p12 = (p)->p12; (c).p22 = (p)->p22; (c).horizon = (p)->horizon;            \
        (c).h_pred = (p)->h_pred; (c).rk4 = (p)->integrator == MPC_INTEGRATOR_RK4;                          \
        (c).exact = (p)->solver == MPC_SOLVER_EXACT; (c).max_iter = (p)->max_iter; (c).tol = (p)->tol;      \
        (c).delay = (p)->delay; (c).alpha = (p)->alpha; (c).lambda_max = (p)->lambda_max;                    \
        (c).ffgain = (p)->ffgain; (c).eps = (p)->eps; (c).report = (report_gradient); (c).n_lambda = (n);    \
        (c).period = (p)->period;                                                                            \
    } while (0)

/* mpc.step_matrices: Euler, or the fourth-order Taylor polynomials of the ZOH map (2 states, 1 input). */
static inline void mpc_step_matrices(const double A[4], const double B[2], double h, int rk4, double phi[4], double gamma[2])
{
    static const double eye[4] = {1.0, 0.0, 0.0, 1.0};
    double ha[4], ha2[4], ha3[4], ha4[4], poly[4];
    int i;
    for (i = 0; i < 4; i++)
        ha[i] = h * A[i];
    if (!rk4) {
        for (i = 0; i < 4; i++)
            phi[i] = eye[i] + ha[i];
        gamma[0] = h * B[0];
        gamma[1] = h * B[1];
        return;
    }
    pb_matmul(2, 2, 2, ha, ha, ha2);
    pb_matmul(2, 2, 2, ha2, ha, ha3);
    pb_matmul(2, 2, 2, ha3, ha, ha4);
    for (i = 0; i < 4; i++) {
        phi[i] = eye[i] + ha[i] + ha2[i] / 2 + ha3[i] / 6 + ha4[i] / 24;
        poly[i] = eye[i] + ha[i] / 2 + ha2[i] / 6 + ha3[i] / 24;
    }
    pb_matmul(2, 2, 1, poly, B, gamma);
    gamma[0] *= h;
    gamma[1] *= h;
}

/* A length-2 dot product a0 b0 + a1 b1, rounded as written (two products, one sum, no fused multiply-add):
 * the design's products in NumPy are BLAS calls whose rounding depends on the CPU's kernel, so the twin fixes
 * its own. These are the bits of OpenBLAS's kernels without FMA (the pinned numerics of
 * tests/pinned_numerics.py, on every x86-64 CPU); docs/c_blocks.md gives the agreement elsewhere. */
static inline double mpc_dot2(double a0, double b0, double a1, double b1)
{
    return a0 * b0 + a1 * b1;
}

/* v' W w for 2-vectors as NumPy evaluates (v @ W) @ w. */
static inline double mpc_quad(const double v[2], const double W[4], const double w[2])
{
    double vw0 = mpc_dot2(v[0], W[0], v[1], W[2]), vw1 = mpc_dot2(v[0], W[1], v[1], W[3]);
    return mpc_dot2(vw0, w[0], vw1, w[1]);
}

/* LinearPredictor: the quadratic form H, F (_quadratic_form) and, for the report's structure, the
 * gradient map of _report_gradient_map, in one pass over the prediction steps. Column j of L is the
 * sensitivity to lambda piece j, M the sensitivity to eta0 (2 x 2). */
static inline void mpc_predictor(const struct mpc_conf *c, const double Q[4], double R, mpc_state *s, long long n_steps)
{
    const int n = c->n_lambda;
    double M[4] = {1.0, 0.0, 0.0, 1.0}, Mn[4];
    double L[2][2] = {{0.0, 0.0}, {0.0, 0.0}};      /* L[j] = column j (2 entries) */
    double H[4] = {0.0}, F[4] = {0.0}, Hg[4] = {0.0}, Fg[4] = {0.0};
    const double h = c->h_pred;
    long long k;
    int i, j, piece = 0;
    for (k = 0; k < n_steps; k++) {
        double Mc0[2], Mc1[2];
        piece = (int)(k * n / n_steps);
        for (i = 0; i < 2; i++)
            for (j = 0; j < 2; j++)
                Mn[i * 2 + j] = mpc_dot2(s->phi[i * 2], M[j], s->phi[i * 2 + 1], M[2 + j]);
        memcpy(M, Mn, sizeof M);
        for (j = 0; j < n; j++) {     /* phi @ L: a matrix-vector product for one piece */
            double l0 = mpc_dot2(s->phi[0], L[j][0], s->phi[1], L[j][1]);
            double l1 = mpc_dot2(s->phi[2], L[j][0], s->phi[3], L[j][1]);
            L[j][0] = l0;
            L[j][1] = l1;
        }
        L[piece][0] += s->gamma[0];
        L[piece][1] += s->gamma[1];
        Mc0[0] = M[0];
        Mc0[1] = M[2];
        Mc1[0] = M[1];
        Mc1[1] = M[3];
        for (i = 0; i < n; i++) {
            for (j = 0; j < n; j++)
                H[i * n + j] += h * mpc_quad(L[i], Q, L[j]);
            F[i * 2 + 0] += h * mpc_quad(L[i], Q, Mc0);
            F[i * 2 + 1] += h * mpc_quad(L[i], Q, Mc1);
        }
        H[piece * n + piece] += h * R;
        if (c->report) {
            for (j = 0; j < n; j++)
                Hg[piece * n + j] += h * mpc_quad(L[piece], Q, L[j]);
            Hg[piece * n + piece] += h * R;
            Fg[piece * 2 + 0] += h * mpc_quad(L[piece], Q, Mc0);
            Fg[piece * 2 + 1] += h * mpc_quad(L[piece], Q, Mc1);
        }
        if (k == n_steps - 1) {
            for (i = 0; i < n; i++) {
                for (j = 0; j < n; j++)
                    H[i * n + j] += mpc_quad(L[i], s->P, L[j]);
                F[i * 2 + 0] += mpc_quad(L[i], s->P, Mc0);
                F[i * 2 + 1] += mpc_quad(L[i], s->P, Mc1);
            }
            if (c->report) {
                for (j = 0; j < n; j++)
                    Hg[piece * n + j] += mpc_quad(L[piece], s->P, L[j]);
                Fg[piece * 2 + 0] += mpc_quad(L[piece], s->P, Mc0);
                Fg[piece * 2 + 1] += mpc_quad(L[piece], s->P, Mc1);
            }
        }
    }
    memcpy(s->H, c->report ? Hg : H, sizeof H);
    memcpy(s->F, c->report ? Fg : F, sizeof F);
}

/* MPCBase.setup's checks of the period, the mass matrix and the prediction grid: the period in ticks, h_sub,
 * the horizon and the prediction steps of one period (step 0 with delay = 1). Returns 0, or -1 with one line
 * naming the parameter. */
static inline int mpc_check_prediction(const struct mpc_conf *c, long long *n_ticks, double *h_sub_out, double *horizon_out,
                                       int *sub_steps_out, char *msg, size_t msg_len)
{
    const int n = c->n_lambda;
    double horizon, h_sub, steps, sub_steps;
    if (pb_ticks_of(c->period, "period", 0, n_ticks, msg, msg_len))
        return -1;
    if (pb_check_mass_matrix(c->J1, c->J2, c->J, msg, msg_len))
        return -1;
    h_sub = (double)*n_ticks * PB_BASE_STEP;
    horizon = c->horizon > 0.0 ? c->horizon : n * h_sub;
    if (horizon < n * h_sub - 1e-12) {
        snprintf(msg, msg_len, "horizon: must be >= n_lambda * h_sub = %d * %g s (eq. 5.12; got %g s)", n, h_sub,
                 horizon);
        return -1;
    }
    steps = horizon / c->h_pred;
    if (steps > MPC_MAX_PREDICTION_STEPS + 1e-9) {
        snprintf(msg, msg_len, "h_pred: horizon / h_pred = %g s / %g s = %.6g prediction steps, at most %d allowed",
                 horizon, c->h_pred, steps, MPC_MAX_PREDICTION_STEPS);
        return -1;
    }
    if (fabs(steps - pb_round(steps)) > 1e-9 || (long long)pb_round(steps) % n) {
        snprintf(msg, msg_len, "h_pred: the horizon %g s must be a whole number of %d x h_pred = %g s", horizon, n,
                 n * c->h_pred);
        return -1;
    }
    sub_steps = h_sub / c->h_pred;
    if (c->delay && fabs(sub_steps - pb_round(sub_steps)) > 1e-9) {
        snprintf(msg, msg_len, "h_pred: with delay = 1 the period %g s must be a whole number of h_pred = %g s "
                 "(step-0 prediction)", h_sub, c->h_pred);
        return -1;
    }
    *h_sub_out = h_sub;
    *horizon_out = horizon;
    *sub_steps_out = (int)pb_round(sub_steps);
    return 0;
}

/* MPCBase.terminal_weight: the explicit p11, p12, p22 (positive semi-definite) or the continuous Riccati
 * solution of (A, B, Q, R) (eq. 3.10). Returns 0, or -1 with one line naming P or Q. */
static inline int mpc_terminal_weight(const struct mpc_conf *c, const double A[4], const double B[2], const double Q[4], double R,
                                      double P[4], char *msg, size_t msg_len)
{
    double K[2];
    char t1[32], t2[32];
    if (c->explicit_terminal) {
        double mid = 0.5 * (c->p11 + c->p22), rad = hypot(0.5 * (c->p11 - c->p22), c->p12);
        if (mid - rad < -1e-12) {
            snprintf(msg, msg_len, "P: must be positive semi-definite (eigenvalues [%s, %s])",
                     pb_repr(mid - rad, t1, 32), pb_repr(mid + rad, t2, 32));
            return -1;
        }
        P[0] = c->p11;
        P[1] = c->p12;
        P[2] = c->p12;
        P[3] = c->p22;
    } else if (pb_care(2, A, B, Q, R, P, K)) {
        snprintf(msg, msg_len, "Q: no stabilising solution of the continuous ARE (eq. 3.10)");
        return -1;
    }
    return 0;
}

static inline int mpc_setup(const struct mpc_conf *c, mpc_state *s, double *y, char *msg, size_t msg_len)
{
    const int n = c->n_lambda;
    const double A[4] = {0.0, 1.0, 0.0, 0.0};
    double B[2], Q[4], R, horizon, h_sub;
    long long n_ticks, allowed;
    int i;
    memset(s, 0, sizeof *s);
    if (mpc_check_prediction(c, &n_ticks, &h_sub, &horizon, &s->sub_steps, msg, msg_len))
        return -1;
    if (pb_weights(c->candidate, c->q11, c->q12, c->q22, c->r, Q, &R, msg, msg_len))
        return -1;
    B[0] = 0.0;
    B[1] = c->g2;
    if (mpc_terminal_weight(c, A, B, Q, R, s->P, msg, msg_len))
        return -1;
    s->ff = c->ffgain > 0.0 ? c->ffgain : pb_ffgain(c->eps, h_sub);
    s->n_lambda = n;
    mpc_step_matrices(A, B, c->h_pred, c->rk4, s->phi, s->gamma);
    mpc_predictor(c, Q, R, s, (long long)pb_round(horizon / c->h_pred));
    allowed = MPC_LINEAR_ITERATIONS_PER_TICK * n_ticks;
    if (c->max_iter > allowed) {
        snprintf(msg, msg_len, "max_iter: must be <= %lld for a %g s period (%d per 5 ms; got %d)", allowed, h_sub,
                 MPC_LINEAR_ITERATIONS_PER_TICK, c->max_iter);
        return -1;
    }
    for (i = 0; i < 6; i++)
        y[i] = 0.0;
    return 0;
}

/* mpc._quasi_newton_1d on g(l) = h11 l + f1, J(l) = l (0.5 h11 l + f1). */
static inline double mpc_quasi_newton_1d(double h11, double f1, double lam, double alpha, int max_iter, double tol, int *iters,
                              double *gnorm)
{
    double hinv = 1.0, g = h11 * lam + f1, f = lam * (0.5 * h11 * lam + f1);
    int it = 0;
    while (it < max_iter && fabs(g) > tol) {
        double step, trial, g_new, gamma, v, den, f_trial = 0.0;
        int tries;
        it++;
        step = -alpha * hinv * g;
        for (tries = 0; tries < 20; tries++) {
            double x = lam + step;
            f_trial = x * (0.5 * h11 * x + f1);
            if (f_trial <= f)
                break;
            step *= 0.5;
        }
        if (tries == 20)
            break;
        trial = lam + step;
        g_new = h11 * trial + f1;
        gamma = g_new - g;
        v = step - hinv * gamma;
        den = v * gamma;
        if (fabs(den) > 1e-14 * fabs(v) * fabs(gamma) + 1e-300)
            hinv += v * v / den;
        lam = trial;
        g = g_new;
        f = f_trial;
    }
    *iters = it;
    *gnorm = fabs(g);
    return lam;
}

/* LinearMPC.solve's grad and cost for two pieces, summed as Python's sum() does (from 0). */
static inline void mpc_grad2(const double H[4], const double f[2], const double lam[2], double g[2])
{
    int i;
    for (i = 0; i < 2; i++) {
        double acc = 0.0;
        acc += H[i * 2 + 0] * lam[0];
        acc += H[i * 2 + 1] * lam[1];
        g[i] = acc + f[i];
    }
}

static inline double mpc_cost2(const double H[4], const double f[2], const double lam[2])
{
    double total = 0.0;
    int i;
    for (i = 0; i < 2; i++) {
        double acc = 0.0;
        acc += H[i * 2 + 0] * lam[0];
        acc += H[i * 2 + 1] * lam[1];
        total += lam[i] * (0.5 * acc + f[i]);
    }
    return total;
}

static inline double mpc_norm2(const double v[2])
{
    double acc = 0.0;
    acc += v[0] * v[0];
    acc += v[1] * v[1];
    return sqrt(acc);
}

/* The quasi-Newton search direction d = -Hinv g (row-major 2 x 2; the products in NumPy's order). */
static inline void mpc_sr1_direction(const double Hinv[4], const double g[2], double d[2])
{
    int i;
    for (i = 0; i < 2; i++) {
        double acc = 0.0;
        acc += Hinv[i * 2 + 0] * g[0];
        acc += Hinv[i * 2 + 1] * g[1];
        d[i] = -acc;
    }
}

/* The SR1 update of the inverse Hessian approximation Hinv (row-major 2 x 2) for the step lam -> trial and the
 * gradient change g -> g_new (quasi_newton.py; skipped when the denominator is negligible). */
static inline void mpc_sr1_update(double Hinv[4], const double lam[2], const double trial[2], const double g[2], const double g_new[2])
{
    double delta[2], gamma[2], v[2], den;
    int i, j;
    for (i = 0; i < 2; i++) {
        delta[i] = trial[i] - lam[i];
        gamma[i] = g_new[i] - g[i];
    }
    for (i = 0; i < 2; i++) {
        double acc = 0.0;
        acc += Hinv[i * 2 + 0] * gamma[0];
        acc += Hinv[i * 2 + 1] * gamma[1];
        v[i] = delta[i] - acc;
    }
    den = 0.0;
    den += v[0] * gamma[0];
    den += v[1] * gamma[1];
    if (fabs(den) > 1e-14 * (mpc_norm2(v) * mpc_norm2(gamma) + 1e-300))
        for (i = 0; i < 2; i++)
            for (j = 0; j < 2; j++)
                Hinv[i * 2 + j] += v[i] * v[j] / den;
}

/* mpc.quasi_newton for two unknowns without projection (max_step infinite); with_cost = 0 takes the fixed
 * step alpha s without the cost check (the report's gradient). */
static inline void mpc_quasi_newton_2d(const double H[4], const double f[2], double lam[2], double alpha, int max_iter,
                            double tol, int with_cost, int *iters, double *gnorm_out)
{
    double Hinv[4] = {1.0, 0.0, 0.0, 1.0}, g[2], fval, gnorm;
    int it = 0;
    mpc_grad2(H, f, lam, g);
    fval = with_cost ? mpc_cost2(H, f, lam) : 0.0;
    gnorm = mpc_norm2(g);
    while (it < max_iter && gnorm > tol) {
        double s[2], trial[2], g_new[2], a, s_norm, f_trial = fval;
        int tries;
        it++;
        mpc_sr1_direction(Hinv, g, s);
        s_norm = mpc_norm2(s);
        a = alpha * s_norm <= INFINITY ? alpha : INFINITY / s_norm;
        for (tries = 0; tries < 20; tries++) {
            trial[0] = lam[0] + a * s[0];
            trial[1] = lam[1] + a * s[1];
            f_trial = with_cost ? mpc_cost2(H, f, trial) : fval;
            if (f_trial <= fval)
                break;
            a *= 0.5;
        }
        if (tries == 20)
            break;
        mpc_grad2(H, f, trial, g_new);
        mpc_sr1_update(Hinv, lam, trial, g, g_new);
        lam[0] = trial[0];
        lam[1] = trial[1];
        g[0] = g_new[0];
        g[1] = g_new[1];
        fval = f_trial;
        gnorm = mpc_norm2(g);
    }
    *iters = it;
    *gnorm_out = gnorm;
}

/* lam = -H^-1 rhs for 2 x 2 H in the steps of LAPACK's dgesv (numpy.linalg.solve): partial pivoting, the
 * multiplier by the reciprocal pivot, the substitutions rounded as written. */
static inline void mpc_solve2(const double H[4], const double rhs[2], double lam[2])
{
    double a11 = H[0], a12 = H[1], a21 = H[2], a22 = H[3], b1 = rhs[0], b2 = rhs[1], l, u22, x2;
    if (fabs(a21) > fabs(a11)) {
        double t;
        t = a11; a11 = a21; a21 = t;
        t = a12; a12 = a22; a22 = t;
        t = b1; b1 = b2; b2 = t;
    }
    l = a21 * (1.0 / a11);
    u22 = a22 - l * a12;
    x2 = (b2 - l * b1) / u22;
    lam[0] = -((b1 - a12 * x2) / a11);
    lam[1] = -x2;
}

static inline void mpc_step(const struct mpc_conf *c, mpc_state *s, const double *u, double *y)
{
    const int n = s->n_lambda;
    double eta1, eta2, e1, e2, applied, gnorm, f[2] = {0.0, 0.0};
    int iters, i;
    pb_internal_states(c->J, c->J2, u[0], u[1], u[2], u[3], 1, &eta1, &eta2);
    e1 = eta1;
    e2 = eta2;
    if (c->delay) {
        /* LinearPredictor.predict: sub_steps prediction steps with the applied lambda held */
        for (i = 0; i < s->sub_steps; i++) {
            double n1 = s->phi[0] * e1 + s->phi[1] * e2 + s->gamma[0] * s->applied;
            double n2 = s->phi[2] * e1 + s->phi[3] * e2 + s->gamma[1] * s->applied;
            e1 = n1;
            e2 = n2;
        }
    }
    if (c->exact) {
        /* LinearPredictor.exact: -Hg^-1 (Fg eta0) */
        double rhs[2] = {0.0, 0.0};
        for (i = 0; i < n; i++)
            rhs[i] = mpc_dot2(s->F[i * 2 + 0], e1, s->F[i * 2 + 1], e2);
        if (n == 1)
            s->lam[0] = -(rhs[0] / s->H[0]);
        else
            mpc_solve2(s->H, rhs, s->lam);
        iters = 0;
        gnorm = 0.0;
    } else {
        for (i = 0; i < n; i++)
            f[i] = s->F[i * 2 + 0] * e1 + s->F[i * 2 + 1] * e2;
        if (n == 1)
            s->lam[0] = mpc_quasi_newton_1d(s->H[0], f[0], s->lam[0], c->alpha, c->max_iter, c->tol, &iters, &gnorm);
        else
            mpc_quasi_newton_2d(s->H, f, s->lam, c->alpha, c->max_iter, c->tol, !c->report, &iters, &gnorm);
    }
    applied = pb_min(pb_max(s->lam[0], -c->lambda_max), c->lambda_max);
    s->applied = applied;
    y[0] = s->ff * asin(applied);
    y[1] = applied;
    y[2] = eta1;
    y[3] = eta2;
    y[4] = (double)iters;
    y[5] = gnorm;
}

#endif
