/*
 * Shared C99 maths of the controller twins beyond pendubot_model.h: small dense linear algebra,
 * the matrix exponential, the Riccati solvers, the remaining model terms of pendubot_fmu/model.py
 * (eq. 2.1 solved for the accelerations and inverted for the arm, the pendulum energy) and the
 * outer-loop designs of pendubot_fmu/controllers/design.py.
 *
 * The Python blocks design with python-control / SciPy (LAPACK); where that is a numerical
 * algorithm C cannot repeat to the bit, the functions here solve the same problem with a
 * documented deterministic algorithm (docs/c_blocks.md gives the algorithms and the measured
 * agreement). Matrices are row-major arrays of doubles, at most PB_NMAX x PB_NMAX.
 */
#ifndef PB_DESIGN_H
#define PB_DESIGN_H

#include <stddef.h>

#define PB_NMAX 4

/* blocks.ticks_of: seconds as a whole number of 5 ms ticks (positive, or >= 0 with allow_zero) into *ticks.
 * Returns 0, or -1 with the message naming field. */
int pb_ticks_of(double seconds, const char *field, int allow_zero, long long *ticks, char *msg, size_t msg_len);

/* Python's repr of a float (the shortest text that reads back to it) into buf, for the messages. */
const char *pb_repr(double x, char *buf, size_t len);

/* c = a b with a (n x m) and b (m x p); c may not alias a or b. */
void pb_matmul(int n, int m, int p, const double *a, const double *b, double *c);

/* x = a^-1 b for a (n x n), b (n x m) by Gaussian elimination with partial pivoting.
 * Returns 0, or -1 when a pivot is zero or not finite. a and b are not changed. */
int pb_solve(int n, int m, const double *a, const double *b, double *x);

/* e = expm(a) for a (n x n), n <= PB_NMAX + 1: scaling and squaring of the degree-13 Pade approximant
 * (Higham 2005, the algorithm of scipy.linalg.expm). */
void pb_expm(int n, const double *a, double *e);

/* Zero-order-hold discretisation of x' = A x + B u (n states, one input) over h (s): the blocks of
 * expm([[A, B], [0, 0]] h), as scipy.signal.cont2discrete(method="zoh") does. */
void pb_c2d_zoh(int n, const double *A, const double *B, double h, double *Ad, double *Bd);

/* Stabilising solution X of the discrete ARE X = A'XA - A'XB (R + B'XB)^-1 B'XA + Q (one input, R > 0)
 * by the structure-preserving doubling algorithm, and the gain K = (R + B'XB)^-1 B'XA.
 * Returns 0, or -1 when the iteration does not converge (no stabilising solution). */
int pb_dare(int n, const double *A, const double *B, const double *Q, double R, double *X, double *K);

/* Stabilising solution X of the continuous ARE A'X + XA - X B R^-1 B' X + Q = 0 (one input) by the
 * doubling algorithm after a Cayley transform (SDA-1), and K = R^-1 B'X. Returns 0 or -1. */
int pb_care(int n, const double *A, const double *B, const double *Q, double R, double *X, double *K);

/* Eq. 2.1 solved for (phi_dd, psi_dd) without friction (model.dynamics(p) with b1 = c2 = 0). */
void pb_accelerations(double J1, double J2, double J, double g1, double g2, double phi, double phid, double psi,
                      double psid, double arm_torque, double pend_torque, double *phi_dd, double *psi_dd);

/* model.arm_torque: eq. 2.1 inverted for the arm (N m besides friction giving psi_dd). */
double pb_arm_torque(double J1, double J2, double J, double g1, double g2, double phi, double phid, double psi,
                     double psid, double psi_dd);

/* design.ffgain: the feed-forward gain of eq. 5.16. */
double pb_ffgain(double eps, double h_sub);

/* Table 5.6: q of candidate 1..9 (Q = q I, R = 1), or -1.0 for another number. */
double pb_candidate_q(int number);

/* The outer-loop weights of design.weights: candidate (1-9) or, with candidate = 0, q11, q12, q22, r.
 * Returns 0, or -1 with the message naming candidate, Q or R. */
int pb_weights(int candidate, double q11, double q12, double q22, double r, double Q[4], double *R, char *msg,
               size_t msg_len);

/* design.lqr_design on the internal dynamics (3.4): continuous (h_sub = 0) or on the ZOH model at h_sub.
 * Returns 0, or -1 with the message naming Q. */
int pb_outer_lqr(const double Q[4], double R, double g2, double h_sub, double K[2], char *msg, size_t msg_len);

/* design.place_design on the internal dynamics: continuous poles p1, p2 (rad/s), placed at exp(p h_sub)
 * when h_sub > 0. Returns 0, or -1 with the message naming poles. */
int pb_outer_place(double p1, double p2, double g2, double h_sub, double K[2], char *msg, size_t msg_len);

#endif
