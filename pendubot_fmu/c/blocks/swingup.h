/* The shared part of the swing-up twins (pendubot_fmu.controllers.swingup.SwingUpBase): energy error,
 * arm reference and pumping term. */
#ifndef PB_SWINGUP_H
#define PB_SWINGUP_H

/* What a swing-up remembers: the energy target and whether the arm reference went up. */
typedef struct {
    double target;
    int arm_up;
} swingup_state;

/* SwingUpBase.terms: energy (J), psi_ref (rad) and the pumping term (rad/s^2), updating arm_up. */
void swingup_terms(swingup_state *s, double J2, double J, double g2, double margin, double k_energy,
                   double pump_max, double spin_psid, double phi, double phid, double psi, double psid,
                   double *energy, double *psi_ref, double *pump);

#endif
