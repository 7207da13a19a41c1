/* The NLC outer law (report eqs. 3.3, 3.8), shared by the FMI 2.0 and FMI 3.0 example FMUs. */
#ifndef NLC_LAW_H
#define NLC_LAW_H

#include <math.h>

/* eta1 = J sin(psi - phi), eta2 = J psid cos(psi - phi) + J2 phid,
 * lam = sat(-K1 eta1 - K2 eta2, lambda_max); returns yref = asin(lam) and stores lam. */
static inline double nlc_law(double phi, double phid, double psi, double psid, double K1, double K2, double J,
                             double J2, double lambda_max, double *lam) {
    double d = psi - phi;
    double eta1 = J * sin(d);
    double eta2 = J * psid * cos(d) + J2 * phid;
    double l = -K1 * eta1 - K2 * eta2;
    if (l > lambda_max) l = lambda_max;
    if (l < -lambda_max) l = -lambda_max;
    *lam = l;
    return asin(l);
}

#endif
