/* C twin of the nonlinear MPC; mirrors pendubot_fmu/controllers/{mpc,gauss_newton,prediction,quasi_newton}.py
 * operation by operation (the same expressions in the same order, so that Python's float arithmetic and this
 * code round alike). What Python computes with NumPy's BLAS / LAPACK (the 2 x 2 products and solves of the
 * real-time iteration, the norms) is written out as in mpc_common.h; docs/c_blocks.md gives the agreement. */
#include "nlmpc.h"

/* The block's codes are the shared ones of mpc_common.h (a negative array size fails the build otherwise). */
typedef char nlmpc_codes_are_shared[NLMPC_TERMINAL_EXPLICIT == MPC_TERMINAL_EXPLICIT && NLMPC_INTEGRATOR_RK4 == MPC_INTEGRATOR_RK4
                                    ? 1 : -1];

/* gauss_newton.gauss_newton_pass without the cost: gradient g, Gauss-Newton Hessian H (H00, H01, H11) and, with
 * xs, G = d g / d x0 (row-major), from (x1, x2) with the lambda pieces lam. */
static void nlmpc_pass(const nlmpc_params *p, const nlmpc_state *s, double x1, double x2, const double lam[2], int xs,
                       double g[2], double H[3], double G[4])
{
    const double h = p->h_pred, J = p->J, g2 = p->g2, cos_min = p->cos_min, R = s->R;
    const double q11 = s->Q[0], q12 = s->Q[1], q22 = s->Q[3], p11 = s->P[0], p12 = s->P[1], p22 = s->P[3];
    const int euler = p->integrator == NLMPC_INTEGRATOR_EULER;
    const double hh = 0.5 * h, h6 = h / 6.0;
    double s10 = 0.0, s20 = 0.0, s11 = 0.0, s21 = 0.0, t1 = 1.0, t2 = 0.0;
    double g0 = 0.0, g1 = 0.0, H00 = 0.0, H01 = 0.0, H11 = 0.0, G00 = 0.0, G01 = 0.0, G10 = 0.0, G11 = 0.0;
    double w1, w2, u1 = 0.0, u2 = 0.0, v1 = 0.0, v2 = 0.0;
    int piece, k;
    for (piece = 0; piece < 2; piece++) {
        const double lp = lam[piece], y = asin(lp), r = 1.0 / sqrt(1.0 - lp * lp), f2 = g2 * lp, hl = h * R * lp,
                     hR = h * R;
        for (k = 0; k < s->half_steps; k++) {
            double d, c, a, b, k1, m11, m12, m1l;
            d = x1 - y;
            c = cos(d);
            if (-cos_min < c && c < cos_min) {
                c = copysign(cos_min, c);
                a = 0.0;
            } else {
                a = x2 * sin(d) / (J * c * c);
            }
            b = 1.0 / (J * c);
            k1 = x2 * b;
            if (euler) {
                x1 += h * k1;
                m11 = 1.0 + h * a;
                m12 = h * b;
                m1l = -h * a * r;
            } else {
                const double kx = a, kv = b, kl = -a * r;
                double X2, k2, k2x, k2v, k2l, k3, k3x, k3v, k3l, k4, k4x, k4v, k4l;
                X2 = x2 + hh * f2;
                d = x1 + hh * k1 - y;
                c = cos(d);
                if (-cos_min < c && c < cos_min) {
                    c = copysign(cos_min, c);
                    a = 0.0;
                } else {
                    a = X2 * sin(d) / (J * c * c);
                }
                b = 1.0 / (J * c);
                k2 = X2 * b;
                k2x = a * (1.0 + hh * kx);
                k2v = a * hh * kv + b;
                k2l = a * (hh * kl - r) + b * hh * g2;
                d = x1 + hh * k2 - y;
                c = cos(d);
                if (-cos_min < c && c < cos_min) {
                    c = copysign(cos_min, c);
                    a = 0.0;
                } else {
                    a = X2 * sin(d) / (J * c * c);
                }
                b = 1.0 / (J * c);
                k3 = X2 * b;
                k3x = a * (1.0 + hh * k2x);
                k3v = a * hh * k2v + b;
                k3l = a * (hh * k2l - r) + b * hh * g2;
                X2 = x2 + h * f2;
                d = x1 + h * k3 - y;
                c = cos(d);
                if (-cos_min < c && c < cos_min) {
                    c = copysign(cos_min, c);
                    a = 0.0;
                } else {
                    a = X2 * sin(d) / (J * c * c);
                }
                b = 1.0 / (J * c);
                k4 = X2 * b;
                k4x = a * (1.0 + h * k3x);
                k4v = a * h * k3v + b;
                k4l = a * (h * k3l - r) + b * h * g2;
                x1 += h6 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
                m11 = 1.0 + h6 * (kx + 2.0 * k2x + 2.0 * k3x + k4x);
                m12 = h6 * (kv + 2.0 * k2v + 2.0 * k3v + k4v);
                m1l = h6 * (kl + 2.0 * k2l + 2.0 * k3l + k4l);
            }
            x2 += h * f2;
            w1 = q11 * x1 + q12 * x2;
            w2 = q12 * x1 + q22 * x2;
            if (piece == 0) {
                s10 = m11 * s10 + m12 * s20 + m1l;
                s20 += h * g2;
                g0 += h * (w1 * s10 + w2 * s20) + hl;
                u1 = q11 * s10 + q12 * s20;
                u2 = q12 * s10 + q22 * s20;
                H00 += h * (s10 * u1 + s20 * u2) + hR;
            } else {
                s10 = m11 * s10 + m12 * s20;
                s11 = m11 * s11 + m12 * s21 + m1l;
                s21 += h * g2;
                g0 += h * (w1 * s10 + w2 * s20);
                g1 += h * (w1 * s11 + w2 * s21) + hl;
                u1 = q11 * s10 + q12 * s20;
                u2 = q12 * s10 + q22 * s20;
                v1 = q11 * s11 + q12 * s21;
                v2 = q12 * s11 + q22 * s21;
                H00 += h * (s10 * u1 + s20 * u2);
                H01 += h * (s11 * u1 + s21 * u2);
                H11 += h * (s11 * v1 + s21 * v2) + hR;
            }
            if (xs) {
                t1 = m11 * t1;
                t2 = m11 * t2 + m12;
                G00 += h * (u1 * t1);
                G01 += h * (u1 * t2 + u2);
                if (piece) {
                    G10 += h * (v1 * t1);
                    G11 += h * (v1 * t2 + v2);
                }
            }
        }
    }
    w1 = p11 * x1 + p12 * x2;
    w2 = p12 * x1 + p22 * x2;
    g0 += w1 * s10 + w2 * s20;
    g1 += w1 * s11 + w2 * s21;
    u1 = p11 * s10 + p12 * s20;
    u2 = p12 * s10 + p22 * s20;
    v1 = p11 * s11 + p12 * s21;
    v2 = p12 * s11 + p22 * s21;
    H00 += s10 * u1 + s20 * u2;
    H01 += s11 * u1 + s21 * u2;
    H11 += s11 * v1 + s21 * v2;
    g[0] = g0;
    g[1] = g1;
    H[0] = H00;
    H[1] = H01;
    H[2] = H11;
    if (xs) {
        G[0] = G00 + u1 * t1;
        G[1] = G01 + (u1 * t2 + u2);
        G[2] = G10 + v1 * t1;
        G[3] = G11 + (v1 * t2 + v2);
    }
}

/* gauss_newton.box_qp: the minimiser of 1/2 d'H d + q'd over lo <= d <= hi (the unconstrained step, or the best
 * of the four edges' clipped stationary points). */
static void nlmpc_box_qp(const double H[3], const double q[2], const double step[2], const double lo[2], const double hi[2],
                         double d[2])
{
    const double h00 = H[0], h01 = H[1], h11 = H[2], q0 = q[0], q1 = q[1];
    double best0 = 0.0, best1 = 0.0, best_value = INFINITY;
    int i;
    if (lo[0] <= step[0] && step[0] <= hi[0] && lo[1] <= step[1] && step[1] <= hi[1]) {
        d[0] = step[0];
        d[1] = step[1];
        return;
    }
    for (i = 0; i < 2; i++) {
        const double d0 = i ? hi[0] : lo[0];
        const double d1 = pb_min(pb_max(-(q1 + h01 * d0) / h11, lo[1]), hi[1]);
        const double value = 0.5 * (h00 * d0 * d0 + 2.0 * h01 * d0 * d1 + h11 * d1 * d1) + q0 * d0 + q1 * d1;
        if (value < best_value) {
            best0 = d0;
            best1 = d1;
            best_value = value;
        }
    }
    for (i = 0; i < 2; i++) {
        const double d1 = i ? hi[1] : lo[1];
        const double d0 = pb_min(pb_max(-(q0 + h01 * d1) / h00, lo[0]), hi[0]);
        const double value = 0.5 * (h00 * d0 * d0 + 2.0 * h01 * d0 * d1 + h11 * d1 * d1) + q0 * d0 + q1 * d1;
        if (value < best_value) {
            best0 = d0;
            best1 = d1;
            best_value = value;
        }
    }
    d[0] = best0;
    d[1] = best1;
}

/* gauss_newton.projected_norm: the norm of g without the components that push lam out of |lam| <= lmax (numpy's
 * norm, sqrt of the dot product, rounded as written). */
static double nlmpc_projected_norm(const double g[2], const double lam[2], double lmax)
{
    double acc = 0.0;
    int i;
    for (i = 0; i < 2; i++)
        if (!((lam[i] >= lmax && g[i] < 0.0) || (lam[i] <= -lmax && g[i] > 0.0)))
            acc += g[i] * g[i];
    return sqrt(acc);
}

/* NonlinearPredictor.predict: n_steps prediction steps and one of rest seconds (when rest != 0) with lam held. */
static void nlmpc_predict(const nlmpc_params *p, double x[2], double lam, int n_steps, double rest)
{
    const double J = p->J, cos_min = p->cos_min, y = asin(lam), f2 = p->g2 * lam;
    const int euler = p->integrator == NLMPC_INTEGRATOR_EULER;
    double x1 = x[0], x2 = x[1];
    int i;
    for (i = 0; i < n_steps + (rest != 0.0); i++) {
        const double h = i < n_steps ? p->h_pred : rest;
        if (euler) {
            double c = cos(x1 - y);
            if (fabs(c) < cos_min)
                c = copysign(cos_min, c);
            x1 = x1 + h * (x2 / (J * c));
            x2 = x2 + h * f2;
        } else {
            const double hh = 0.5 * h;
            double c, k1, k2, k3, k4;
            c = cos(x1 - y);
            if (fabs(c) < cos_min)
                c = copysign(cos_min, c);
            k1 = x2 / (J * c);
            c = cos(x1 + hh * k1 - y);
            if (fabs(c) < cos_min)
                c = copysign(cos_min, c);
            k2 = (x2 + hh * f2) / (J * c);
            c = cos(x1 + hh * k2 - y);
            if (fabs(c) < cos_min)
                c = copysign(cos_min, c);
            k3 = (x2 + hh * f2) / (J * c);
            c = cos(x1 + h * k3 - y);
            if (fabs(c) < cos_min)
                c = copysign(cos_min, c);
            k4 = (x2 + h * f2) / (J * c);
            x1 += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
            x2 += h / 6.0 * (f2 + 2.0 * f2 + 2.0 * f2 + f2);
        }
    }
    x[0] = x1;
    x[1] = x2;
}

/* The columns X = H^-1 [b0 b1 b2] (b row-major 2 x 3) in the steps of LAPACK's dgesv with several right-hand
 * sides, as OpenBLAS runs it (numpy.linalg.solve of RealTimeIteration.prepare): the factorisation of
 * mpc_solve2, then the triangular solves of dtrsm, which multiply by the reciprocal of each pivot. */
static void nlmpc_solve_columns(const double H[3], const double b[6], double x[6])
{
    double a11 = H[0], a12 = H[1], a21 = H[1], a22 = H[2], l, u22;
    int j, swap = fabs(a21) > fabs(a11);
    if (swap) {
        double t;
        t = a11; a11 = a21; a21 = t;
        t = a12; a12 = a22; a22 = t;
    }
    l = a21 * (1.0 / a11);
    u22 = a22 - l * a12;
    for (j = 0; j < 3; j++) {
        const double b1 = swap ? b[3 + j] : b[j], b2 = swap ? b[j] : b[3 + j];
        const double x2 = (b2 - l * b1) * (1.0 / u22);
        x[j] = (b1 - a12 * x2) * (1.0 / a11);
        x[3 + j] = x2;
    }
}

/* RealTimeIteration.prepare: linearise at (x0_bar, lam_bar), then H^-1 g and H^-1 G. */
static void nlmpc_prepare(const nlmpc_params *p, nlmpc_state *s, const double x0_bar[2], const double lam_bar[2])
{
    double rhs[6], sol[6];
    int i;
    s->x0_bar[0] = x0_bar[0];
    s->x0_bar[1] = x0_bar[1];
    s->lam_bar[0] = lam_bar[0];
    s->lam_bar[1] = lam_bar[1];
    nlmpc_pass(p, s, s->x0_bar[0], s->x0_bar[1], s->lam_bar, 1, s->g, s->H, s->G);
    for (i = 0; i < 2; i++) { /* column_stack([g, G]) */
        rhs[3 * i] = s->g[i];
        rhs[3 * i + 1] = s->G[2 * i];
        rhs[3 * i + 2] = s->G[2 * i + 1];
    }
    nlmpc_solve_columns(s->H, rhs, sol);
    for (i = 0; i < 2; i++) {
        s->d0[i] = sol[3 * i];
        s->K[2 * i] = sol[3 * i + 1];
        s->K[2 * i + 1] = sol[3 * i + 2];
    }
}

/* RealTimeIteration.solve: the prepared feedback step, then full Gauss-Newton steps while the budget and the
 * projected gradient allow. Returns the steps taken; the solution in s->lam. */
static int nlmpc_rti_solve(const nlmpc_params *p, nlmpc_state *s, const double x0[2], double *gnorm_out)
{
    const double lmax = p->lambda_max;
    double dx[2], q[2], step[2], lo[2], hi[2], d[2], lam[2], gnorm;
    int steps = 1, i;
    /* feedback */
    dx[0] = x0[0] - s->x0_bar[0];
    dx[1] = x0[1] - s->x0_bar[1];
    for (i = 0; i < 2; i++) {
        q[i] = s->g[i] + mpc_dot2(s->G[2 * i], dx[0], s->G[2 * i + 1], dx[1]);
        step[i] = -(s->d0[i] + mpc_dot2(s->K[2 * i], dx[0], s->K[2 * i + 1], dx[1]));
        lo[i] = -lmax - s->lam_bar[i];
        hi[i] = lmax - s->lam_bar[i];
    }
    nlmpc_box_qp(s->H, q, step, lo, hi, d);
    lam[0] = s->lam_bar[0] + d[0];
    lam[1] = s->lam_bar[1] + d[1];
    gnorm = nlmpc_projected_norm(q, s->lam_bar, lmax);
    while (steps < p->newton_steps && gnorm > p->tol) {
        double g[2], H[3], full[4];
        nlmpc_pass(p, s, x0[0], x0[1], lam, 0, g, H, NULL);
        gnorm = nlmpc_projected_norm(g, lam, lmax);
        if (gnorm <= p->tol)
            break;
        full[0] = H[0];
        full[1] = H[1];
        full[2] = H[1];
        full[3] = H[2];
        mpc_solve2(full, g, step); /* -numpy.linalg.solve(H, g) */
        for (i = 0; i < 2; i++) {
            lo[i] = -lmax - lam[i];
            hi[i] = lmax - lam[i];
        }
        nlmpc_box_qp(H, g, step, lo, hi, d);
        lam[0] = lam[0] + d[0];
        lam[1] = lam[1] + d[1];
        steps++;
    }
    s->x0[0] = x0[0];
    s->x0[1] = x0[1];
    s->lam[0] = lam[0];
    s->lam[1] = lam[1];
    *gnorm_out = gnorm;
    return steps;
}

/* RealTimeIteration.prepare_next: shift the last solution by one period, predict the next start state, linearise. */
static void nlmpc_prepare_next(const nlmpc_params *p, nlmpc_state *s)
{
    const double sh = s->shift;
    double shifted[2], x[2];
    shifted[0] = (1.0 - sh) * s->lam[0] + sh * s->lam[1];
    shifted[1] = s->lam[1];
    x[0] = s->x0[0];
    x[1] = s->x0[1];
    nlmpc_predict(p, x, s->lam[0], s->ahead_steps, s->ahead_rest);
    nlmpc_prepare(p, s, x, shifted);
}

/* NonlinearPredictor.rhs: (f1, f2, df1/dx1, df1/dx2, df1/dlam, df2/dlam) of A.10. */
static void nlmpc_rhs(const nlmpc_params *p, double x1, double x2, double lam, double out[6])
{
    const double J = p->J, y = asin(lam), d = x1 - y;
    double c = cos(d), df1_dx1;
    if (fabs(c) < p->cos_min) {
        c = copysign(p->cos_min, c);
        df1_dx1 = 0.0;
    } else {
        df1_dx1 = x2 * sin(d) / (J * c * c);
    }
    out[0] = x2 / (J * c);
    out[1] = p->g2 * lam;
    out[2] = df1_dx1;
    out[3] = 1.0 / (J * c);
    out[4] = -df1_dx1 / sqrt(1.0 - lam * lam);
    out[5] = p->g2;
}

/* NonlinearPredictor.rk4's stage: the derivative dT of the sensitivities T (2 x 2, T[i][j] = d x_i / d lambda_j). */
static void nlmpc_stage_sens(const double f[6], double T[2][2], int piece, double dT[2][2])
{
    int j;
    for (j = 0; j < 2; j++) {
        dT[0][j] = f[2] * T[0][j] + f[3] * T[1][j] + (j == piece ? f[4] : 0.0);
        dT[1][j] = j == piece ? f[5] : 0.0;
    }
}

/* NonlinearPredictor.rk4's add: T + a dT. */
static void nlmpc_add(double T[2][2], double dT[2][2], double a, double out[2][2])
{
    int i, j;
    for (i = 0; i < 2; i++)
        for (j = 0; j < 2; j++)
            out[i][j] = T[i][j] + a * dT[i][j];
}

/* NonlinearPredictor.simulate: the cost (sens = 0) or the gradient (sens = 1) of lam from (e1, e2). */
static double nlmpc_simulate(const nlmpc_params *p, const nlmpc_state *s, double e1, double e2, const double lam[2], int sens,
                             double grad[2])
{
    const double h = p->h_pred, R = s->R;
    const double q11 = s->Q[0], q12 = s->Q[1], q22 = s->Q[3], p11 = s->P[0], p12 = s->P[1], p22 = s->P[3];
    const int euler = p->integrator == NLMPC_INTEGRATOR_EULER;
    double x1 = e1, x2 = e2, S[2][2] = {{0.0, 0.0}, {0.0, 0.0}}, cost = 0.0;
    int k, j, i;
    grad[0] = 0.0;
    grad[1] = 0.0;
    for (k = 0; k < 2 * s->half_steps; k++) {
        const int piece = k < s->half_steps ? 0 : 1;
        const double lp = lam[piece];
        double f[6];
        if (euler) {
            nlmpc_rhs(p, x1, x2, lp, f);
            if (sens) {
                double Sn[2][2];
                for (j = 0; j < 2; j++) {
                    Sn[0][j] = S[0][j] + h * (f[2] * S[0][j] + f[3] * S[1][j] + (j == piece ? f[4] : 0.0));
                    Sn[1][j] = S[1][j] + h * (j == piece ? f[5] : 0.0);
                }
                memcpy(S, Sn, sizeof S);
            }
            x1 = x1 + h * f[0];
            x2 = x2 + h * f[1];
        } else {
            const double hh = 0.5 * h;
            double f2s[6], f3s[6], f4s[6], dT1[2][2], dT2[2][2], dT3[2][2], dT4[2][2], T[2][2];
            nlmpc_rhs(p, x1, x2, lp, f);
            if (sens) {
                nlmpc_stage_sens(f, S, piece, dT1);
                nlmpc_add(S, dT1, hh, T);
            }
            nlmpc_rhs(p, x1 + hh * f[0], x2 + hh * f[1], lp, f2s);
            if (sens) {
                nlmpc_stage_sens(f2s, T, piece, dT2);
                nlmpc_add(S, dT2, hh, T);
            }
            nlmpc_rhs(p, x1 + hh * f2s[0], x2 + hh * f2s[1], lp, f3s);
            if (sens) {
                nlmpc_stage_sens(f3s, T, piece, dT3);
                nlmpc_add(S, dT3, h, T);
            }
            nlmpc_rhs(p, x1 + h * f3s[0], x2 + h * f3s[1], lp, f4s);
            x1 += h / 6.0 * (f[0] + 2.0 * f2s[0] + 2.0 * f3s[0] + f4s[0]);
            x2 += h / 6.0 * (f[1] + 2.0 * f2s[1] + 2.0 * f3s[1] + f4s[1]);
            if (sens) {
                nlmpc_stage_sens(f4s, T, piece, dT4);
                for (i = 0; i < 2; i++)
                    for (j = 0; j < 2; j++)
                        S[i][j] = S[i][j] + h / 6.0 * (dT1[i][j] + 2.0 * dT2[i][j] + 2.0 * dT3[i][j] + dT4[i][j]);
            }
        }
        cost += 0.5 * h * (q11 * x1 * x1 + 2.0 * q12 * x1 * x2 + q22 * x2 * x2 + R * lp * lp);
        if (sens) {
            for (j = 0; j < 2; j++)
                grad[j] += h * ((q11 * x1 + q12 * x2) * S[0][j] + (q12 * x1 + q22 * x2) * S[1][j]);
            grad[piece] += h * R * lp;
        }
    }
    cost += 0.5 * (p11 * x1 * x1 + 2.0 * p12 * x1 * x2 + p22 * x2 * x2);
    if (sens)
        for (j = 0; j < 2; j++)
            grad[j] += (p11 * x1 + p12 * x2) * S[0][j] + (p12 * x1 + p22 * x2) * S[1][j];
    return cost;
}

/* quasi_newton.quasi_newton for two unknowns with the projection onto |lambda| <= lambda_max and
 * max_step = 2 lambda_max (NonlinearMPC.solve); the solution in lam. Returns the iterations. */
static int nlmpc_quasi_newton(const nlmpc_params *p, const nlmpc_state *s, double e1, double e2, double lam[2], double *gnorm_out)
{
    const double lmax = p->lambda_max, max_step = 2.0 * lmax, alpha = p->alpha;
    double Hinv[4] = {1.0, 0.0, 0.0, 1.0}, g[2], fval, gnorm;
    int it = 0, i;
    double unused[2];
    nlmpc_simulate(p, s, e1, e2, lam, 1, g);
    fval = nlmpc_simulate(p, s, e1, e2, lam, 0, unused);
    gnorm = mpc_norm2(g);
    while (it < p->max_iter && gnorm > p->tol) {
        double sdir[2], trial[2], g_new[2], a, s_norm, f_trial = fval;
        int tries;
        it++;
        mpc_sr1_direction(Hinv, g, sdir);
        s_norm = mpc_norm2(sdir);
        a = alpha * s_norm <= max_step ? alpha : max_step / s_norm;
        for (tries = 0; tries < 20; tries++) {
            for (i = 0; i < 2; i++)
                trial[i] = pb_min(pb_max(lam[i] + a * sdir[i], -lmax), lmax);
            f_trial = nlmpc_simulate(p, s, e1, e2, trial, 0, unused);
            if (f_trial <= fval)
                break;
            a *= 0.5;
        }
        if (tries == 20)
            break;
        nlmpc_simulate(p, s, e1, e2, trial, 1, g_new);
        mpc_sr1_update(Hinv, lam, trial, g, g_new);
        lam[0] = trial[0];
        lam[1] = trial[1];
        g[0] = g_new[0];
        g[1] = g_new[1];
        fval = f_trial;
        gnorm = mpc_norm2(g);
    }
    *gnorm_out = gnorm;
    return it;
}

int nlmpc_setup(const nlmpc_params *p, nlmpc_state *s, double *y, char *msg, size_t msg_len)
{
    struct mpc_conf c;
    double A[4], B[2], Qlin[4], h_sub, horizon, shift, rest, work, allowed;
    const double zero[2] = {0.0, 0.0};
    long long n_ticks, n_steps, steps;
    int i, rti = p->solver == NLMPC_SOLVER_RTI;
    MPC_CONF_FROM(c, p, 2, 0);
    memset(s, 0, sizeof *s);
    if (mpc_check_prediction(&c, &n_ticks, &h_sub, &horizon, &s->sub_steps, msg, msg_len))
        return -1;
    if (pb_weights(p->candidate, p->q11, p->q12, p->q22, p->r, Qlin, &s->R, msg, msg_len))
        return -1;
    /* NonlinearMPC.weights (A.12): diag(J^2, 1) @ Q; one of the two products of each entry is an exact zero, so
     * NumPy's kernels round it as this does, with or without fused multiply-add */
    for (i = 0; i < 2; i++) {
        s->Q[i] = mpc_dot2(p->J * p->J, Qlin[i], 0.0, Qlin[2 + i]);
        s->Q[2 + i] = mpc_dot2(0.0, Qlin[i], 1.0, Qlin[2 + i]);
    }
    /* NonlinearMPC.design_model: the linearisation A.11 */
    A[0] = 0.0;
    A[1] = 1.0 / p->J;
    A[2] = 0.0;
    A[3] = 0.0;
    B[0] = 0.0;
    B[1] = p->g2;
    if (mpc_terminal_weight(&c, A, B, s->Q, s->R, s->P, msg, msg_len))
        return -1;
    s->ff = p->ffgain > 0.0 ? p->ffgain : pb_ffgain(p->eps, h_sub);
    n_steps = (long long)pb_round(horizon / p->h_pred);
    s->half_steps = (int)(n_steps / 2);
    if (rti) {
        shift = h_sub / (horizon / 2);
        s->shift = pb_min(shift, 1.0);
        s->ahead_steps = (int)floor(h_sub / p->h_pred + 1e-9);
        rest = h_sub - s->ahead_steps * p->h_pred;
        s->ahead_rest = rest > 1e-9 * p->h_pred ? rest : 0.0;
        nlmpc_prepare(p, s, zero, zero);
        steps = n_steps + NLMPC_NEWTON_PASS_OVERHEAD;
        work = (double)p->newton_steps * (double)steps;
        allowed = NLMPC_NEWTON_WORK_PER_SECOND * h_sub;
        if (work > allowed + 1e-9) {
            snprintf(msg, msg_len, "newton_steps: newton_steps * (horizon / h_pred + %d) = %d * %lld = %lld must be <= %g "
                     "for a %g s period (%d per second)", NLMPC_NEWTON_PASS_OVERHEAD, p->newton_steps, steps,
                     (long long)p->newton_steps * steps, allowed, h_sub, NLMPC_NEWTON_WORK_PER_SECOND);
            return -1;
        }
    } else {
        steps = n_steps;
        work = (double)p->max_iter * (double)steps;
        allowed = NLMPC_WORK_PER_SECOND * h_sub;
        if (work > allowed + 1e-9) {
            snprintf(msg, msg_len, "max_iter: max_iter * horizon / h_pred = %d * %lld = %lld must be <= %g for a %g s "
                     "period (%d per second)", p->max_iter, steps, (long long)p->max_iter * steps, allowed, h_sub,
                     NLMPC_WORK_PER_SECOND);
            return -1;
        }
    }
    for (i = 0; i < 6; i++)
        y[i] = 0.0;
    return 0;
}

void nlmpc_step(const nlmpc_params *p, nlmpc_state *s, long long tick, const double *u, double *y)
{
    const double lmax = p->lambda_max;
    double eta1, eta2, x[2], gnorm, applied;
    int iters;
    (void)tick;
    pb_internal_states(p->J, p->J2, u[0], u[1], u[2], u[3], 1, &eta1, &eta2);
    eta1 = u[2]; /* NonlinearMPC.states: (psi, eta2) */
    x[0] = eta1;
    x[1] = eta2;
    if (p->delay)
        nlmpc_predict(p, x, s->applied, s->sub_steps, 0.0);
    if (p->solver == NLMPC_SOLVER_RTI) {
        iters = nlmpc_rti_solve(p, s, x, &gnorm);
    } else {
        double start[2];
        start[0] = pb_min(pb_max(s->lam[0], -lmax), lmax);
        start[1] = pb_min(pb_max(s->lam[1], -lmax), lmax);
        iters = nlmpc_quasi_newton(p, s, x[0], x[1], start, &gnorm);
        s->lam[0] = start[0];
        s->lam[1] = start[1];
    }
    applied = pb_min(pb_max(s->lam[0], -lmax), lmax);
    s->applied = applied;
    y[0] = s->ff * asin(applied);
    y[1] = applied;
    y[2] = eta1;
    y[3] = eta2;
    y[4] = (double)iters;
    y[5] = gnorm;
    if (p->solver == NLMPC_SOLVER_RTI)
        nlmpc_prepare_next(p, s);
}
