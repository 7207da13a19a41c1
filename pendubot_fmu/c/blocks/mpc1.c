/* C twin of MPC-1; mirrors pendubot_fmu/controllers/mpc.py operation by operation (mpc_common.h). */
#include "mpc1.h"

/* The block's codes are the shared ones of mpc_common.h (a negative array size fails the build otherwise). */
typedef char mpc1_codes_are_shared[MPC1_TERMINAL_EXPLICIT == MPC_TERMINAL_EXPLICIT && MPC1_INTEGRATOR_RK4 == MPC_INTEGRATOR_RK4
                                    && MPC1_SOLVER_EXACT == MPC_SOLVER_EXACT ? 1 : -1];

int mpc1_setup(const mpc1_params *p, mpc1_state *s, double *y, char *msg, size_t msg_len)
{
    struct mpc_conf c;
    MPC_CONF_FROM(c, p, 1, 0);
    return mpc_setup(&c, s, y, msg, msg_len);
}

void mpc1_step(const mpc1_params *p, mpc1_state *s, long long tick, const double *u, double *y)
{
    struct mpc_conf c;
    (void)tick;
    MPC_CONF_FROM(c, p, 1, 0);
    mpc_step(&c, s, u, y);
}
