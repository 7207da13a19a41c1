/*
 * Shared C99 helpers of the C twins of the blocks: the base tick, Python's float semantics that
 * the blocks need (sign, the float modulo, min/max, x ** 2) and the model equations of
 * pendubot_fmu/model.py, written with the same operations in the same order so that C (compiled
 * without fused multiply-add) rounds exactly like Python. Every function is static inline: each
 * block's translation unit gets its own copy and no symbol clashes between blocks.
 */
#ifndef PENDUBOT_MODEL_H
#define PENDUBOT_MODEL_H

#include <math.h>
#include <stddef.h>
#include <stdio.h>

/* pendubot_fmu.blocks.BASE_STEP and TICKS_PER_SECOND: time is tick * PB_BASE_STEP. */
#define PB_BASE_STEP 0.005
#define PB_TICKS_PER_SECOND 200
#define PB_PI 3.14159265358979323846
#define PB_TWO_PI (2.0 * PB_PI)

/* model.sign: 1.0, -1.0, or 0.0 at zero. */
static inline double pb_sign(double v)
{
    return v > 0.0 ? 1.0 : (v < 0.0 ? -1.0 : 0.0);
}

/* Python's min(a, b) and max(a, b) on floats: the first argument unless the second is smaller / larger. */
static inline double pb_min(double a, double b)
{
    return b < a ? b : a;
}

static inline double pb_max(double a, double b)
{
    return b > a ? b : a;
}

/* Python's float x ** 2: libm's pow (a volatile exponent keeps the compiler from turning it into x * x). */
static inline double pb_pow2(double x)
{
    volatile double two = 2.0;
    return pow(x, two);
}

/* Python's float a % b (CPython float_rem): the sign of b. */
static inline double pb_pymod(double a, double b)
{
    double mod = fmod(a, b);
    if (mod != 0.0) {
        if ((b < 0.0) != (mod < 0.0))
            mod += b;
    } else {
        mod = copysign(0.0, b);
    }
    return mod;
}

/* Python's round(x) of a float (CPython's float round: half to even), as a double. */
static inline double pb_round(double x)
{
    double rounded = round(x);
    if (fabs(x - rounded) == 0.5)
        rounded = 2.0 * round(x / 2.0);
    return rounded;
}

/* model.wrap: an angle wrapped to [-pi, pi); from_down: measured from the downward direction. */
static inline double pb_wrap(double angle, int from_down)
{
    return pb_pymod(from_down ? angle : angle + PB_PI, PB_TWO_PI) - PB_PI;
}

/* model.clamp_voltage: clamped to [-u_max, u_max]; NaN gives 0 V. */
static inline double pb_clamp_voltage(double volts, double u_max)
{
    if (volts != volts)
        return 0.0;
    return pb_min(pb_max(volts, -u_max), u_max);
}

/* model.arm_friction: b1 psid + c1 sign(psid) (eq. 2.1, compensated by eq. 2.2). */
static inline double pb_arm_friction(double b1, double c1, double psid)
{
    return b1 * psid + c1 * pb_sign(psid);
}

/* model.PendubotParameters.check: 0 when the mass matrix is positive definite, else -1 with the message. */
static inline int pb_check_mass_matrix(double J1, double J2, double J, char *msg, size_t msg_len)
{
    if (J1 * J2 - pb_pow2(J) <= 0.0) {
        snprintf(msg, msg_len, "J: mass matrix not positive definite: J1*J2 - J^2 = %g <= 0", J1 * J2 - pb_pow2(J));
        return -1;
    }
    return 0;
}

/* model.lie_terms: L_f^2 h, L_g L_f h and cos(psi - phi) of y = phi (eq. 3.1). */
static inline void pb_lie_terms(double J1, double J2, double J, double g1, double g2, double phi, double phid,
                                double psi, double psid, double *lf2h, double *lglfh, double *cos_d)
{
    double d = psi - phi;
    double c = cos(d);
    double s = sin(d);
    double a = J1 * J2 - pb_pow2(J * c);
    double alpha = (-g2 * sin(phi) - J * s * psid * psid) / a;
    double beta = (g1 * sin(psi) - J * s * phid * phid) / a;
    *lf2h = -J1 * alpha - J * c * beta;
    *lglfh = -J * c / a;
    *cos_d = c;
}

/* model.internal_states: eta1 = J sin(psi - phi), eta2 = J psid cos(psi - phi) [+ J2 phid] (eq. 3.3). */
static inline void pb_internal_states(double J, double J2, double phi, double phid, double psi, double psid,
                                      int momentum, double *eta1, double *eta2)
{
    double d = psi - phi;
    double e2 = J * psid * cos(d);
    if (momentum)
        e2 += J2 * phid;
    *eta1 = J * sin(d);
    *eta2 = e2;
}

#endif
