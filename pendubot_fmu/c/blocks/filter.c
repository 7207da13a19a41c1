/*
 * C twin of the measurement filter; mirrors pendubot_fmu/filters.py. The design follows the
 * operations of scipy.signal.butter (buttap, lp2lp_zpk, bilinear_zpk, zpk2sos with 'nearest'
 * pairing, specialised to a low-pass whose zeros all lie at -1) and sosfilt_zi (lfilter_zi's 2x2 solve
 * by LU with partial pivoting as NumPy's OpenBLAS dgesv does it on an x86-64 CPU with FMA), with NumPy's complex arithmetic (Smith's
 * division), so that the coefficients round like SciPy's; tests/test_cfmu.py compares them.
 */
#include "filter.h"

#include "pendubot_model.h"

typedef struct {
    double re, im;
} cplx;

static cplx c_mul(cplx a, cplx b)
{
    cplx r;
    r.re = a.re * b.re - a.im * b.im;
    r.im = a.re * b.im + a.im * b.re;
    return r;
}

/* NumPy's complex division (Smith's algorithm, umath loops) */
static cplx c_div(cplx a, cplx b)
{
    cplx r;
    double br = fabs(b.re), bi = fabs(b.im);
    if (br >= bi) {
        double rat = b.im / b.re;
        double scl = 1.0 / (b.re + b.im * rat);
        r.re = (a.re + a.im * rat) * scl;
        r.im = (a.im - a.re * rat) * scl;
    } else {
        double rat = b.re / b.im;
        double scl = 1.0 / (b.im + b.re * rat);
        r.re = (a.re * rat + a.im) * scl;
        r.im = (a.im * rat - a.re) * scl;
    }
    return r;
}

static double c_abs(cplx a)
{
    return hypot(a.re, a.im);
}

/* lfilter_zi of one section (a[0] = 1): solve [[1 + a1, -1], [a2, 1]] zi = [b1 - a1 b0, b2 - a2 b0]
 * in the steps of LAPACK's dgesv (numpy.linalg.solve): partial pivoting, the multiplier by the reciprocal
 * pivot, the forward substitution rounded as written (no fused multiply-add: OpenBLAS fuses it only in its
 * kernels for CPUs with FMA, so the bits are the kernels' without FMA, the pinned numerics of
 * tests/pinned_numerics.py), the back substitution by division. */
static void section_zi(const double *sos, double *zi)
{
    double m[2][2], rhs[2], l, u11, x0, x1;
    m[0][0] = 1.0 - -sos[4];
    m[0][1] = 0.0 - 1.0;
    m[1][0] = 0.0 - -sos[5];
    m[1][1] = 1.0 - 0.0;
    rhs[0] = sos[1] - sos[4] * sos[0];
    rhs[1] = sos[2] - sos[5] * sos[0];
    if (fabs(m[1][0]) > fabs(m[0][0])) {
        double t;
        t = m[0][0]; m[0][0] = m[1][0]; m[1][0] = t;
        t = m[0][1]; m[0][1] = m[1][1]; m[1][1] = t;
        t = rhs[0]; rhs[0] = rhs[1]; rhs[1] = t;
    }
    l = m[1][0] * (1.0 / m[0][0]);
    u11 = m[1][1] - l * m[0][1];
    x1 = (rhs[1] - l * rhs[0]) / u11;
    x0 = (rhs[0] - x1 * m[0][1]) / m[0][0];
    zi[0] = x0;
    zi[1] = x1;
}

int filter_setup(const filter_params *p, filter_state *s, double *y, char *msg, size_t msg_len)
{
    long long n_ticks = (long long)floor(p->period / PB_BASE_STEP + 0.5);
    double period = (double)n_ticks * PB_BASE_STEP;
    double f_cut = p->f_cut > 0.0 ? p->f_cut : 5.0 / (2.0 * PB_PI * p->eps);
    double nyquist = 0.5 / period;
    double fs = 1.0 / period, wn, warped, k, scale;
    cplx poles[8], prod = {1.0, 0.0};
    int used[8] = {0};
    int n = p->order, i, si, zeros_at_minus_one, zero_at_origin;
    if (f_cut >= nyquist) {
        snprintf(msg, msg_len, "f_cut: must be in (0, %g) Hz for a %g s period (got %g)", nyquist, period, f_cut);
        return -1;
    }
    /* buttap, lp2lp_zpk and bilinear_zpk */
    wn = 2.0 * f_cut / fs;
    warped = 2.0 * 2.0 * tan(PB_PI * wn / 2.0);
    for (i = 0; i < n; i++) {
        double m = (double)(-n + 1 + 2 * i);
        double scl = 1.0 / (double)(2 * n);
        double theta = PB_PI * m * scl;     /* NumPy: (1j * pi * m) / (2 n), Smith's division */
        cplx e, pa, num, den;
        e.re = -cos(theta);
        e.im = -sin(theta);
        pa.re = warped * e.re - 0.0 * e.im;
        pa.im = warped * e.im + 0.0 * e.re;
        num.re = 4.0 + pa.re;
        num.im = pa.im;
        den.re = 4.0 - pa.re;
        den.im = -pa.im;
        poles[i] = c_div(num, den);
        prod = c_mul(prod, den);
    }
    {
        cplx one = {1.0, 0.0};
        k = pow(warped, (double)n) * c_div(one, prod).re;
    }
    /* zpk2sos, pairing 'nearest': the poles closest to the unit circle go last; the zeros are all at -1,
     * plus one at the origin (with a pole there) for an odd order. */
    s->n_sections = (n + 1) / 2;
    zeros_at_minus_one = n;
    zero_at_origin = n % 2;
    for (si = s->n_sections - 1; si >= 0; si--) {
        int best = -1, j;
        double *sec = s->sos[si];
        /* the remaining pole (upper half-plane or real) closest to the unit circle */
        for (j = 0; j < n; j++) {
            if (used[j] || poles[j].im < 0.0)
                continue;
            if (best < 0 || fabs(1.0 - c_abs(poles[j])) < fabs(1.0 - c_abs(poles[best])))
                best = j;
        }
        used[best] = 1;
        if (poles[best].im > 0.0) {
            cplx p1 = poles[best];
            double z1, z2;
            for (j = 0; j < n; j++)
                if (!used[j] && poles[j].re == p1.re && poles[j].im == -p1.im) {
                    used[j] = 1;
                    break;
                }
            /* nearest zero: -1 or the origin; then the nearest real one left */
            if (zero_at_origin && (zeros_at_minus_one == 0 || hypot(p1.re, p1.im) < hypot(p1.re + 1.0, p1.im))) {
                z1 = 0.0;
                zero_at_origin = 0;
            } else {
                z1 = -1.0;
                zeros_at_minus_one--;
            }
            if (zero_at_origin && (zeros_at_minus_one == 0 || hypot(p1.re, p1.im) < hypot(p1.re + 1.0, p1.im))) {
                z2 = 0.0;
                zero_at_origin = 0;
            } else {
                z2 = -1.0;
                zeros_at_minus_one--;
            }
            sec[0] = 1.0;
            sec[1] = -z2 + -z1;
            sec[2] = z1 * z2;
            sec[3] = 1.0;
            sec[4] = -p1.re + -p1.re;
            sec[5] = p1.re * p1.re + p1.im * p1.im;
        } else {
            /* the real pole (odd order), paired with the pole at the origin and its two nearest zeros */
            double r = poles[best].re, z1, z2;
            if (zero_at_origin && (zeros_at_minus_one == 0 || fabs(r) < fabs(r + 1.0))) {
                z1 = 0.0;
                zero_at_origin = 0;
            } else {
                z1 = -1.0;
                zeros_at_minus_one--;
            }
            if (zero_at_origin && (zeros_at_minus_one == 0 || fabs(r) < fabs(r + 1.0))) {
                z2 = 0.0;
                zero_at_origin = 0;
            } else {
                z2 = -1.0;
                zeros_at_minus_one--;
            }
            sec[0] = 1.0;
            sec[1] = -z2 + -z1;
            sec[2] = z1 * z2;
            sec[3] = 1.0;
            sec[4] = -0.0 + -r;
            sec[5] = 0.0;
        }
    }
    for (i = 0; i < 3; i++)
        s->sos[0][i] *= k;
    /* sosfilt_zi */
    scale = 1.0;
    for (si = 0; si < s->n_sections; si++) {
        const double *sec = s->sos[si];
        double zi[2];
        section_zi(sec, zi);
        s->zi_unit[si][0] = scale * zi[0];
        s->zi_unit[si][1] = scale * zi[1];
        scale *= (sec[0] + sec[1] + sec[2]) / (sec[3] + sec[4] + sec[5]);
    }
    s->started = 0;
    for (i = 0; i < 4; i++)
        y[i] = 0.0;
    return 0;
}

static double sos_filter(filter_state *s, int channel, double x)
{
    int si;
    for (si = 0; si < s->n_sections; si++) {
        const double *c = s->sos[si];
        double *z = s->z[channel][si];
        double y = c[0] * x + z[0];
        z[0] = c[1] * x - c[4] * y + z[1];
        z[1] = c[2] * x - c[5] * y;
        x = y;
    }
    return x;
}

void filter_step(const filter_params *p, filter_state *s, long long tick, const double *u, double *y)
{
    double period = (double)(long long)floor(p->period / PB_BASE_STEP + 0.5) * PB_BASE_STEP;
    int i, si;
    (void)tick;
    if (!s->started) {
        for (i = 0; i < 2; i++) {
            s->raw[i] = u[i];
            s->prev[i] = u[i];
            for (si = 0; si < s->n_sections; si++) {
                s->z[i][si][0] = s->zi_unit[si][0] * u[i];
                s->z[i][si][1] = s->zi_unit[si][1] * u[i];
            }
        }
        s->started = 1;
    }
    for (i = 0; i < 2; i++) {
        double x = u[i] + PB_TWO_PI * pb_round((s->raw[i] - u[i]) / PB_TWO_PI);
        double yf;
        s->raw[i] = x;
        yf = p->bypass ? x : sos_filter(s, i, x);
        y[2 * i] = pb_wrap(yf, 0);
        y[2 * i + 1] = (yf - s->prev[i]) / period;
        s->prev[i] = yf;
    }
}
