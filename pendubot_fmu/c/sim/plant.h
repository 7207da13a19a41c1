/*
 * The Pendubot plant of the report (eq. 2.1, Tables 2.1 and 5.1) in C99 for the
 * simulated HAL: the same integrator as pendubot_fmu/plant/plant.py (classical RK4
 * sub-steps with arm stiction decided at the start of each sub-step), written with
 * the same operations in the same order so that both agree to rounding.
 *
 * State order [phi, phid, psi, psid] (rad, rad/s), 0 upright; torque on the arm
 * b * u with u the motor voltage.
 */
#ifndef PLANT_H
#define PLANT_H

#include <stdint.h>

typedef struct {
    double J1, J2, J, g1, g2, b; /* Table 2.1 (kg m^2, N m, N m/V) */
    double b1, c1, c2;           /* Table 5.1 arm friction, pendulum Coulomb friction */
    int substeps;                /* RK4 sub-steps per 5 ms step */
} eq21_params;

typedef struct {
    double phi, phid, psi, psid;
} eq21_state;

/* The defaults of the Python plant block (Tables 2.1 and 5.1, c2 = 0, 2 sub-steps; plant_defaults.h). */
void eq21_default_params(eq21_params *p);

/* Set one parameter or initial state by name (phi0 phid0 psi0 psid0 or a eq21_params field).
 * Returns 0, or -1 for an unknown name or a value out of its range. */
int eq21_set(eq21_params *p, eq21_state *x0, const char *name, double value);

/* Advance the state by one step of length dt (s) with the voltage u (V) held and the
 * disturbance torque tau_d (N m) on the pendulum coordinate. */
void eq21_step(const eq21_params *p, eq21_state *x, double u, double tau_d, double dt);

/* The same with the arm torque (N m) given instead of the voltage: b * u plus any disturbance torque on
 * the arm coordinate (the C twin of the plant block, pendubot_fmu/c/blocks/plant.c, uses it). */
void eq21_step_torque(const eq21_params *p, eq21_state *x, double torque, double tau_d, double dt);

/* Wrapped encoder count of an angle: nearest count of 2^bits per turn, in
 * [-2^(bits-1), 2^(bits-1) - 1] (pendubot_fmu/plant/encoder.py angle_to_counts). */
int32_t plant_angle_to_counts(double angle, int bits);

/* GetA (arm, 0 straight down) and GetB (pendulum relative to the arm, 0 aligned). */
void plant_encoder_counts(const eq21_state *x, int bits, int32_t *get_a, int32_t *get_b);

#endif
