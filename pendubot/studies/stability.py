"""Local stability of the continuous cascade about the upright (report 5.3, eq. 5.3).

The closed loop is assembled from the project's own blocks (no second implementation of
any law): the plant equations :func:`pendubot_fmu.model.accelerations` without friction,
the inner loop's IOFL torque (:meth:`pendubot_fmu.controllers.InnerLoop.torque` with the
linear law of eq. 5.1) and the outer loop's ``yref`` from :class:`NLCOuter` at the 5 ms
base step (continuous design). The Jacobian at ``x = 0`` by central differences gives the
eigenvalues; their largest real part says whether the cascade is locally stable.
"""

from __future__ import annotations

import numpy as np

from pendubot_fmu.controllers import InnerLoop, NLCOuter
from pendubot_fmu.model import PendubotParameters, accelerations


def closed_loop_field(outer: NLCOuter, inner: InnerLoop):
    """``f(x) -> x'`` of the continuous cascade (frictionless plant, exact IOFL)."""
    model = PendubotParameters()

    def f(x: np.ndarray) -> np.ndarray:
        phi, phid, psi, psid = (float(v) for v in x)
        yref = outer.step(0, outer.n_ticks, [phi, phid, psi, psid])[0]
        v = -inner.k_phi * (phi - yref) - inner.k_phid * phid
        tau, _ = inner.torque(phi, phid, psi, psid, v)
        phi_dd, psi_dd = accelerations(model, phi, phid, psi, psid, tau)
        return np.array([phid, phi_dd, psid, psi_dd])

    return f


def cascade_eigenvalues(candidate: int, eps: float, drop_phid: bool, step: float = 1e-7) -> np.ndarray:
    """Eigenvalues (1/s) of the linearised cascade: NLC with Table 5.6 candidate ``candidate``.

    Parameters
    ----------
    candidate : int
        Table 5.6 candidate (LQR gains, continuous design).
    eps : float
        Inner-loop parameter (s), poles at ``-1/eps``.
    drop_phid : bool
        Eq. 5.3 as implemented (``eta2`` without ``J2 phid``).
    step : float
        Central-difference step (rad, rad/s).

    Returns
    -------
    numpy.ndarray, shape (4,)
    """
    outer = NLCOuter(gain_design="lqr", candidate=candidate, drop_phid=drop_phid)
    inner = InnerLoop(eps=eps, friction_compensation=False)
    f = closed_loop_field(outer, inner)
    A = np.zeros((4, 4))
    for i in range(4):
        e = np.zeros(4)
        e[i] = step
        A[:, i] = (f(e) - f(-e)) / (2.0 * step)
    return np.linalg.eigvals(A)


def stability_table(candidates=range(1, 10), eps_values=(0.05, 0.1)) -> list[dict]:
    """Largest real part of the cascade's eigenvalues with and without the ``J2 phid`` term."""
    rows = []
    for eps in eps_values:
        for c in candidates:
            full = cascade_eigenvalues(c, eps, False)
            drop = cascade_eigenvalues(c, eps, True)
            rows.append(
                {
                    "eps": eps,
                    "candidate": c,
                    "max_re_full": float(full.real.max()),
                    "max_re_drop": float(drop.real.max()),
                    "drop_oscillation_hz": float(abs(drop[np.argmax(drop.real)].imag) / (2 * np.pi)),
                }
            )
    return rows
