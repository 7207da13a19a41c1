/* C twin of MPC-2; mirrors pendubot_fmu/controllers/mpc.py operation by operation (mpc_common.h). */
#include "mpc2.h"

/* The block's codes are the shared ones of mpc_common.h (a negative array size fails the build otherwise). */
typedef char mpc2_codes_are_shared[MPC2_TERMINAL_EXPLICIT == MPC_TERMINAL_EXPLICIT && MPC2_INTEGRATOR_RK4 == MPC_INTEGRATOR_RK4
                                    && MPC2_SOLVER_EXACT == MPC_SOLVER_EXACT ? 1 : -1];

int mpc2_setup(const mpc2_params *p, mpc2_state *s, double *y, char *msg, size_t msg_len)
{
    struct mpc_conf c;
    MPC_CONF_FROM(c, p, 2, p->gradient == MPC2_GRADIENT_REPORT);
    return mpc_setup(&c, s, y, msg, msg_len);
}

void mpc2_step(const mpc2_params *p, mpc2_state *s, long long tick, const double *u, double *y)
{
    struct mpc_conf c;
    (void)tick;
    MPC_CONF_FROM(c, p, 2, p->gradient == MPC2_GRADIENT_REPORT);
    mpc_step(&c, s, u, y);
}
